"""Figures of a population study (matplotlib, Agg, no display; SI inside, mm on the axes).

* :func:`accommodation_curves_figure` — accommodation as each bound group grows (and all
  bounds together), with the target line.
* :func:`pareto_figure` — the accommodation / added-travel Pareto front, the current device
  and the recommended redesign marked.
* :func:`cor_cloud_figure` — the population's shoulder CORs in the sagittal, frontal and
  transverse planes of the torso frame (a row per side), coloured by accommodation, with
  the KCF range box (current, and redesigned) and the current box grown by the tolerance.
* :func:`write_study_figures` — the three for a :class:`~exodesign.redesign.study.Study`.

Figures are ``matplotlib.figure.Figure`` objects built without ``pyplot``: nothing opens a
window and no global state changes; saving renders with Agg.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from scipy.spatial import ConvexHull, QhullError

from exodesign.redesign.accommodation import Accommodator
from exodesign.redesign.explore import GrowthCurves, ParetoFront
from exodesign.redesign.optimise import RangeDesign
from exodesign.redesign.ranges import Ranges
from exodesign.redesign.study import Study
from exodesign.typing import FloatArray
from exodesign.viz.figures.paper import save_figure

#: (horizontal, vertical) torso coordinates and the name of each plane.
PLANES = (((0, 1), "sagittal"), ((2, 1), "frontal"), ((2, 0), "transverse"))
AXIS_LABELS = ("anterior X (mm)", "superior Y (mm)", "right Z (mm)")
SIDE_NAMES = ("right", "left")
IN, OUT = "#1b9e77", "#d95f02"
CURRENT, REDESIGN = "#333333", "#7570b3"


def accommodation_curves_figure(curves: GrowthCurves, target: float | None = None) -> Figure:
    """Accommodation (%) against the extension (mm) of each bound group, one line each."""
    fig = Figure(figsize=(7.5, 4.8))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ext = curves.extension * 1e3
    for name, frac in zip(curves.names, curves.fraction, strict=True):
        last = name == curves.names[-1]
        ax.step(ext, frac * 100, where="post", label=name, color="black" if last else None,
                linewidth=2.2 if last else 1.5)
    if target is not None:
        ax.axhline(target * 100, color="grey", linestyle="--", linewidth=1,
                   label=f"target {target * 100:g} %")
    ax.set_xlabel("extension of the bound(s) (mm)")
    ax.set_ylabel("accommodated (% of subjects)")
    ax.set_title("Accommodation as ranges grow (one bound group at a time)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def pareto_figure(front: ParetoFront, design: RangeDesign | None = None) -> Figure:
    """The Pareto front: accommodation (%) against the (weighted) added travel (mm)."""
    fig = Figure(figsize=(6.5, 4.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    travel = front.travel * 1e3
    frac = front.fraction * 100
    ax.step(travel, frac, where="post", color=REDESIGN, linewidth=1, alpha=0.6)
    ax.plot(travel, frac, "o", color=REDESIGN, label="least-travel designs")
    ax.plot([0.0], [frac[0]], "s", color=CURRENT, markersize=8, label="current ranges")
    if design is not None:
        ax.plot([design.cost * 1e3], [design.fraction * 100], "*", color=OUT, markersize=15,
                label=f"recommended (target {design.target * 100:g} %)")
    ax.axhline(front.max_fraction * 100, color="grey", linestyle=":", linewidth=1,
               label="most any ranges reach")
    ax.set_xlabel("added travel (mm)")
    ax.set_ylabel("accommodated (% of subjects)")
    ax.set_title("Accommodation against added travel (Pareto front)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def reachable_outline(acc: Accommodator, ranges: Ranges, side: int, plane: tuple[int, int],
                      grow: float = 0.0) -> FloatArray:
    """The KCF origins ``side`` reaches within ``ranges``, projected on ``plane`` (m).

    The convex hull of the box corners mapped through ``o0 + A q`` (exact for any affine
    device), optionally grown by ``grow`` (the tolerance disc). Returns (k, 2) vertices.
    """
    corners = np.array(list(itertools.product(*zip(ranges.lower, ranges.upper, strict=True))))
    pts = acc.kcf.origin(corners)[:, side][:, list(plane)]
    if grow > 0:
        ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
        disc = grow * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        pts = (pts[:, None, :] + disc[None]).reshape(-1, 2)
    try:
        hull = ConvexHull(pts)
        return pts[hull.vertices]
    except QhullError:                         # a degenerate (flat) box: its extreme points
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return np.array([lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]])


def cor_cloud_figure(acc: Accommodator, current: Ranges, redesign: Ranges | None = None,
                     accommodated: npt.ArrayLike | None = None,
                     max_points: int = 20000) -> Figure:
    """The COR cloud in three planes with each side's range box (current, redesigned).

    Args:
        acc: the population against the device.
        current: the device's ranges.
        redesign: redesigned ranges (dashed), if any.
        accommodated: (m,) per-subject flags colouring the points (default: by ``current``).
        max_points: plot at most this many subjects (an evenly spaced subset).
    """
    ok = (acc.evaluate(current).accommodated if accommodated is None
          else np.asarray(accommodated, dtype=bool))
    keep = np.unique(np.linspace(0, acc.n - 1, min(acc.n, max_points)).astype(int))
    cor = acc.subjects.cor[keep] * 1e3
    pres = acc.subjects.present[keep]
    listed = [s for s in range(len(SIDE_NAMES)) if acc.present[:, s].any()]  # one-arm: one row
    fig = Figure(figsize=(14, 4.5 * len(listed)))
    FigureCanvasAgg(fig)
    for row, s in enumerate(listed):
        side = SIDE_NAMES[s]
        for k, (plane, name) in enumerate(PLANES):
            ax = fig.add_subplot(len(listed), 3, 3 * row + k + 1)
            for flag, colour, label in ((False, OUT, "not accommodated"),
                                        (True, IN, "accommodated")):
                pts = cor[(ok[keep] == flag) & pres[:, s], s]
                ax.scatter(pts[:, plane[0]], pts[:, plane[1]], s=3, color=colour, alpha=0.4,
                           linewidths=0, label=f"{label} ({int((ok == flag).sum())} subjects)",
                           rasterized=True)
            for ranges, colour, style, label in ((current, CURRENT, "-", "current range box"),
                                                 (redesign, REDESIGN, "--",
                                                  "redesigned range box")):
                if ranges is not None:
                    poly = reachable_outline(acc, ranges, s, plane) * 1e3
                    ax.add_patch(Polygon(poly, closed=True, fill=False, edgecolor=colour,
                                         linestyle=style, linewidth=1.6, label=label))
            grown = reachable_outline(acc, current, s, plane, acc.tolerance) * 1e3
            ax.add_patch(Polygon(grown, closed=True, fill=False, edgecolor=CURRENT,
                                 linestyle=":", linewidth=1,
                                 label=f"current box + {acc.tolerance * 1e3:g} mm"))
            ax.set_xlabel(AXIS_LABELS[plane[0]])
            ax.set_ylabel(AXIS_LABELS[plane[1]])
            ax.set_title(f"{side} shoulder, {name} plane")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, alpha=0.3)
            if row == 0 and k == 0:
                ax.legend(fontsize=7, loc="best", markerscale=3)
    fig.suptitle(f"Shoulder CORs of {acc.n} subjects (torso frame) and each KCF's range box")
    fig.tight_layout()
    return fig


def write_study_figures(study: Study, out_dir: str | Path) -> list[Path]:
    """Write the study's figures as PNG into ``out_dir`` (created); returns their paths.

    The curves and the front need a study run with ``explore=True``; the COR cloud is
    always written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    if study.curves is not None:
        paths.append(save_figure(accommodation_curves_figure(study.curves, study.design.target),
                                 out / "accommodation_curves.png"))
    if study.front is not None:
        paths.append(save_figure(pareto_figure(study.front, study.design),
                                 out / "pareto_front.png"))
    paths.append(save_figure(cor_cloud_figure(study.accommodator, study.current.ranges,
                                              study.design.ranges,
                                              study.current.accommodated),
                             out / "cor_cloud.png"))
    return paths
