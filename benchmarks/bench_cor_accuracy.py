"""Accuracy of the COR estimators (issue 4): against the KCR bound, and on the paper's grids.

1. Pure noise (the ``noise`` model: 0.2° on both angles, 0.2 mm on the slide), 500 samples,
   uniform caps (protocol ``cap``) of half-angle 50°, 30°, 15°: RMS centre error of every
   estimator divided by the RMS of the KCR bound, with its Monte-Carlo standard error and a
   one-sided 95 % upper confidence bound (so that "≤ 1.1" is decided, not guessed); median
   and 10 % trimmed mean of the error; how often the default's self-calibration kept a
   parameter (false positives: the data have none).
2. The paper's mock-up grids with the calibrated ``paper-2d`` / ``paper-3d`` error models and
   motions (``PAPER_MOCKUPS``; ``benchmarks/calibrate_paper_presets.py``): mean ± SD, median,
   trimmed mean, 90th percentile and maximum error of every estimator on the same trials. The
   baseline is the paper's pipeline: a Kasa fit of the raw contact points (in 2D a circle in
   the points' plane), as in the calibration. Errors are over the observable components (the
   plane of motion in 2D); the table says how many fits reported fewer observable
   directions than the motion has.

Beside the paper's pipeline, both parts run what a user would pick off the shelf on the same
trials: scikit-spatial's ``Sphere.best_fit`` on the raw contact points (in 2D its
``Plane.best_fit`` and ``Circle.best_fit`` in that plane), when scikit-spatial is installed
(``pip install ".[bench]"``).

Run: ``python benchmarks/bench_cor_accuracy.py [--mc N] [--out FILE]`` (N = 2000 by default,
about 6 minutes on the 2-core dev machine); results in ``benchmarks/results/cor_accuracy.md``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from environment import environment_lines
from scipy import stats

from exodesign import Device
from exodesign.cor import fit_trial
from exodesign.cor.algebraic import circle_in_plane
from exodesign.cor.bounds import protocol_bound
from exodesign.cor.paper_pipeline import paper_pipeline
from exodesign.exceptions import FitError
from exodesign.simulate import grid_runs, paper_grid_2d, paper_grid_3d, simulate_trial
from exodesign.simulate.protocols import PAPER_MOCKUPS

METHODS: list[tuple[str, str, dict[str, Any]]] = [
    ("kasa", "kasa", {}), ("hyper", "hyper", {}), ("geometric", "geometric", {}),
    ("ml, no self-cal", "ml", {"calibrate": "none"}), ("ml (default)", "ml", {}),
    ("robust", "robust", {})]
DEFAULT = "ml (default)"
SKSPATIAL = "scikit-spatial best_fit, raw points"
COR_MM = np.array([8.0, -6.0, 12.0])
HALF_ANGLES = (50.0, 30.0, 15.0)
TRIM = 0.1


def ratio_stats(err: np.ndarray, bound_rms: float) -> tuple[float, float, float]:
    """RMS error / bound, its standard error, and a one-sided 95 % upper bound (delta method)."""
    q = np.sum(err**2, axis=1)
    rel = float(np.std(q, ddof=1) / (np.mean(q) * math.sqrt(q.size)))
    ratio = float(math.sqrt(np.mean(q)) / bound_rms)
    return ratio, 0.5 * rel * ratio, ratio * math.sqrt(1.0 + 1.645 * rel)


def pure_noise(device: Device, n_mc: int, seed0: int = 1000) -> list[str]:
    cor = COR_MM * 1e-3
    lines = ["## 1. Pure noise: RMS centre error / RMS of the KCR bound", "",
             f"`noise` model (0.2° on phi and theta, 0.2 mm on the slide), protocol `cap`, 500 "
             f"samples, COR {COR_MM.tolist()} mm (right arm), {n_mc} seeded trials per "
             f"half-angle (seeds {seed0}–{seed0 + n_mc - 1}). Cell: ratio ± Monte-Carlo SE "
             f"[one-sided 95 % upper bound]. Target for the default: ≤ 1.1 at every range.", "",
             "| half-angle | KCR RMS (mm) | " + " | ".join(m[0] for m in METHODS) + " |",
             "|---|---|" + "---|" * len(METHODS)]
    robust_lines = ["", "Median and 10 % trimmed mean of the centre error, mm:", "",
                    "| half-angle | " + " | ".join(m[0] for m in METHODS) + " |",
                    "|---|" + "---|" * len(METHODS)]
    notes = []
    labels = [m[0] for m in METHODS]
    have_sk = skspatial_centre(np.eye(4, 3) + 0.1, planar=False) is not None
    if have_sk:
        labels.append(SKSPATIAL)
        lines[-2] = "| half-angle | KCR RMS (mm) | " + " | ".join(labels) + " |"
        lines[-1] = "|---|---|" + "---|" * len(labels)
        robust_lines[-2] = "| half-angle | " + " | ".join(labels) + " |"
        robust_lines[-1] = "|---|" + "---|" * len(labels)
    for half in HALF_ANGLES:
        t0 = time.perf_counter()
        bound = protocol_bound(device, "right", cor, protocol="cap", errors="noise",
                               n_samples=500, half_angle_deg=half)
        errs: dict[str, list[np.ndarray]] = {label: [] for label in labels}
        kept = 0
        for k in range(n_mc):
            trial = simulate_trial(device, "right", cor, protocol="cap", errors="noise",
                                   seed=seed0 + k, n_samples=500, half_angle_deg=half)
            for label, method, opts in METHODS:
                fit = fit_trial(trial, device, method=method, **opts)
                errs[label].append(np.where(np.isfinite(fit.centre), fit.centre, np.inf) - cor)
                if label == DEFAULT and fit.calibration:
                    kept += 1
            if have_sk:
                P = device.contact_points(trial.side, trial.phi, trial.theta, trial.d_l,
                                          trial.l_init)
                errs[SKSPATIAL].append(skspatial_centre(P, planar=False) - cor)
        cells, rob = [], []
        for label in labels:
            e = np.array(errs[label])
            r, se, up = ratio_stats(e, bound.rms)
            cells.append(f"{r:.3f} ± {se:.3f} [{up:.3f}]")
            d = np.linalg.norm(e, axis=1) * 1e3
            rob.append(f"{np.median(d):.3f} / {stats.trim_mean(d, TRIM):.3f}")
        lines.append(f"| {half:g}° | {bound.rms * 1e3:.3f} | " + " | ".join(cells) + " |")
        robust_lines.append(f"| {half:g}° | " + " | ".join(rob) + " |")
        notes.append(f"{half:g}°: {kept} of {n_mc} ({100 * kept / n_mc:.1f} %)")
        print(lines[-1], f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return [*lines, *robust_lines, "",
            "Trials in which the default's self-calibration kept a parameter (pure noise has "
            "none; each kept one is a false positive): " + "; ".join(notes) + ".", ""]


def skspatial_centre(P: np.ndarray, planar: bool) -> np.ndarray | None:
    """The centre scikit-spatial fits to the points (m); ``None`` without scikit-spatial."""
    try:
        from skspatial.objects import Circle, Plane, Sphere
    except ImportError:
        return None
    if not planar:
        return np.asarray(Sphere.best_fit(P).point, dtype=float)
    plane = Plane.best_fit(P)
    n = np.asarray(plane.normal.unit(), dtype=float)
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    origin = np.asarray(plane.point, dtype=float)
    circle = Circle.best_fit((P - origin) @ np.stack([u, v], axis=1))
    return origin + circle.point[0] * u + circle.point[1] * v


def baseline_error(dim: str, device: Device, trial: Any, cor: np.ndarray) -> float:
    """The paper's pipeline: Kasa on the raw points; in 2D a circle, error in its plane (m)."""
    return paper_pipeline(device, trial, cor, planar=dim == "paper-2d").error


def grid(device: Device, dim: str, runs: list[Any], paper: str) -> list[str]:
    proto = PAPER_MOCKUPS[dim]
    want = 2 if dim == "paper-2d" else 3
    base_label = "Kasa, raw points (paper's pipeline)"
    errs: dict[str, list[float]] = {base_label: [], **{m[0]: [] for m in METHODS}}
    have_sk = skspatial_centre(np.eye(4, 3) + 0.1, planar=False) is not None
    if have_sk:
        errs[SKSPATIAL] = []
    fails = dict.fromkeys(errs, 0)
    partial = dict.fromkeys(errs, 0)
    t0 = time.perf_counter()
    for run in runs:
        trial = simulate_trial(device, "right", run.cor_kcf, protocol=proto, errors=dim,
                               seed=run.seed)
        errs[base_label].append(baseline_error(dim, device, trial, run.cor_kcf))
        if have_sk:
            P = device.contact_points(trial.side, trial.phi, trial.theta, trial.d_l,
                                      trial.l_init)
            e = skspatial_centre(P, planar=dim == "paper-2d") - run.cor_kcf
            if dim == "paper-2d":  # in the plane of motion, as the baseline
                _, plane = circle_in_plane(P, "kasa")
                e = e - (e @ plane.normal) * plane.normal
            errs[SKSPATIAL].append(float(np.linalg.norm(e)))
        for label, method, opts in METHODS:
            try:
                fit = fit_trial(trial, device, method=method, **opts)
            except FitError:
                fails[label] += 1
                continue
            partial[label] += fit.observable_basis.shape[1] < want
            errs[label].append(fit.error(run.cor_kcf))
    base = float(np.mean(errs[base_label]))
    lines = [f"## 2{'a' if dim == 'paper-2d' else 'b'}. The paper's {dim[-2:].upper()} "
             f"mock-up grid", "",
             f"{len(runs)} trials: errors `{dim}`, motion `{type(proto).__name__}` "
             f"{proto.params()}, 1000 samples, right arm; the paper: {paper}. Error in mm "
             f"({time.perf_counter() - t0:.0f} s).", "",
             "| estimator | mean ± SD | (SE of mean) | median | 10 % trimmed mean | 90th pct | "
             "max | mean / baseline mean | fewer observable dirs | failed |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for label, e_list in errs.items():
        e = np.array(e_list) * 1e3
        lines.append(f"| {label} | {e.mean():.3f} ± {e.std(ddof=1):.3f} | "
                     f"{e.std(ddof=1) / math.sqrt(e.size):.3f} | {np.median(e):.3f} | "
                     f"{stats.trim_mean(e, TRIM):.3f} | {np.percentile(e, 90):.3f} | "
                     f"{e.max():.3f} | {e.mean() / (base * 1e3):.2f} | {partial[label]} | "
                     f"{fails[label]} |")
        print(lines[-1], file=sys.stderr)
    target = "≤ 0.5" if dim == "paper-3d" else "< 1"
    ratio = float(np.mean(errs[DEFAULT])) / base
    met = ratio <= 0.5 if dim == "paper-3d" else ratio < 1.0
    lines += ["", f"Default estimator / baseline: {ratio:.2f} (target {target}: "
                  f"{'met' if met else 'NOT met'}).", ""]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mc", type=int, default=2000, help="Monte-Carlo trials per half-angle")
    ap.add_argument("--skip-noise", action="store_true")
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).parent / "results" / "cor_accuracy.md")
    args = ap.parse_args()
    device = Device.default()
    t0 = time.perf_counter()
    lines = ["# COR estimation accuracy (benchmarks/bench_cor_accuracy.py)", ""]
    if not args.skip_noise:
        lines += pure_noise(device, args.mc)
    lines += grid(device, "paper-2d", list(grid_runs(paper_grid_2d(), 3)),
                  "0.84 ± 0.24 mm (n = 231)")
    lines += grid(device, "paper-3d", list(grid_runs(paper_grid_3d(), 1, base_seed=10_000)),
                  "7.97 ± 1.30 mm (n = 159 over the 98 presets)")
    lines += [f"Total {time.perf_counter() - t0:.0f} s.", "", *environment_lines()]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
