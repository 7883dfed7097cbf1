"""Exploration (growth curves, Pareto front) and the redesign figures, checked for content."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import PathCollection
from matplotlib.patches import Polygon

from exodesign import Device
from exodesign.population import ansur_population
from exodesign.redesign import Accommodator
from exodesign.redesign.explore import ALL_BOUNDS, growth_curves, pareto_front
from exodesign.redesign.study import run_study
from exodesign.viz.figures.redesign import (
    accommodation_curves_figure,
    cor_cloud_figure,
    pareto_figure,
    write_study_figures,
)

DEVICE = Device.default()
TOL = 0.010


@pytest.fixture(scope="module")
def acc() -> Accommodator:
    return Accommodator(DEVICE, ansur_population(n=400, seed=9), TOL)


@pytest.fixture(scope="module")
def front(acc: Accommodator):  # type: ignore[no-untyped-def]
    return pareto_front(acc, targets=[0.85, 0.9, 0.95, 0.99])


def test_growth_curves_are_exact_and_monotone(acc: Accommodator) -> None:
    gc = growth_curves(acc, max_extension=0.04, spacing=0.005)
    assert gc.names[-1] == ALL_BOUNDS and "height upper" in gc.names
    assert np.all(np.diff(gc.fraction, axis=1) >= -1e-15)
    np.testing.assert_allclose(gc.fraction[:, 0], acc.fraction())
    base = acc.ranges()
    for name, e in (("height upper", 0.02), ("width lower", 0.015), ("depth upper", 0.01)):
        k = list(gc.extension).index(pytest.approx(e))
        lo, hi = base.lower.copy(), base.upper.copy()
        axis = name.split()[0]
        for j, a in enumerate(DEVICE.axes):
            if a.name.startswith(axis):
                if name.endswith("lower"):
                    lo[j] -= e
                else:
                    hi[j] += e
        direct = acc.accommodated(lo, hi).mean()
        assert gc.curve(name)[k] == pytest.approx(direct)
    grown = base.extended(0.02, 0.02)
    k = list(gc.extension).index(pytest.approx(0.02))
    assert gc.curve(ALL_BOUNDS)[k] == pytest.approx(acc.fraction(grown))


def test_pareto_front_is_non_dominated(acc: Accommodator, front) -> None:  # type: ignore[no-untyped-def]
    travel, frac = front.travel, front.fraction
    assert travel[0] == 0 and frac[0] == pytest.approx(acc.fraction())
    assert np.all(np.diff(travel) > 0) and np.all(np.diff(frac) > 0)
    for d in front.designs[1:]:
        assert d.optimal and d.fraction >= d.target - 1e-12
    assert front.max_fraction >= frac[-1]


def test_curves_figure_content(acc: Accommodator) -> None:
    gc = growth_curves(acc, max_extension=0.03)
    fig = accommodation_curves_figure(gc, target=0.95)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "extension of the bound(s) (mm)"
    assert ax.get_ylabel() == "accommodated (% of subjects)"
    lines = ax.get_lines()
    assert len(lines) == len(gc.names) + 1                      # + the target line
    assert [t.get_text() for t in ax.get_legend().get_texts()][:len(gc.names)] == list(gc.names)
    x, y = lines[0].get_data()
    np.testing.assert_allclose(np.asarray(y), gc.fraction[0] * 100)
    np.testing.assert_allclose(np.asarray(x), gc.extension * 1e3)


def test_pareto_figure_content(front) -> None:  # type: ignore[no-untyped-def]
    fig = pareto_figure(front, front.designs[-2])
    ax = fig.axes[0]
    assert ax.get_xlabel() == "added travel (mm)"
    assert ax.get_ylabel() == "accommodated (% of subjects)"
    points = next(ln for ln in ax.get_lines() if ln.get_label() == "least-travel designs")
    assert len(points.get_xdata()) == len(front.designs)
    np.testing.assert_allclose(points.get_ydata(), front.fraction * 100)
    star = next(ln for ln in ax.get_lines() if ln.get_label().startswith("recommended"))
    assert star.get_xdata()[0] == pytest.approx(front.designs[-2].cost * 1e3)


def test_cor_cloud_figure_content(acc: Accommodator, front) -> None:  # type: ignore[no-untyped-def]
    redesign = front.designs[-1].ranges
    fig = cor_cloud_figure(acc, acc.ranges(), redesign)
    assert len(fig.axes) == 6
    ok = acc.evaluate().accommodated
    for k, ax in enumerate(fig.axes):
        side = 0 if k < 3 else 1
        assert ax.get_title().startswith("right" if side == 0 else "left")
        clouds = [c for c in ax.collections if isinstance(c, PathCollection)]
        n_points = sum(len(c.get_offsets()) for c in clouds)
        assert n_points == int(acc.present[:, side].sum())
        assert len(clouds[1].get_offsets()) == int(ok.sum())      # the accommodated ones
        polys = [p for p in ax.patches if isinstance(p, Polygon)]
        assert {p.get_label() for p in polys} == {"current range box", "redesigned range box",
                                                  "current box + 10 mm"}
    sagittal = fig.axes[0]
    assert sagittal.get_xlabel() == "anterior X (mm)"
    assert sagittal.get_ylabel() == "superior Y (mm)"
    box = next(p for p in sagittal.patches if p.get_label() == "current range box")
    xy = box.get_xy()
    lo, hi = DEVICE.kcf_origin(DEVICE.setting_from_vector(DEVICE.lower)), \
        DEVICE.kcf_origin(DEVICE.setting_from_vector(DEVICE.upper))
    assert xy[:, 0].min() == pytest.approx(lo["right"][0] * 1e3)
    assert xy[:, 1].max() == pytest.approx(hi["right"][1] * 1e3)


def test_study_figures_are_written(tmp_path: Path) -> None:
    study = run_study(DEVICE, ansur_population(n=150, seed=2), TOL, 0.9, explore=True)
    paths = write_study_figures(study, tmp_path / "figs")
    assert sorted(p.name for p in paths) == ["accommodation_curves.png", "cor_cloud.png",
                                             "pareto_front.png"]
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_pareto_front_ends_at_the_best_reachable_accommodation_5mm() -> None:
    """The 5 mm case over all of ANSUR II: 90.9 % is reachable, the front must end there.

    (With targets rounded to 1e-6 the top target 0.909361 lay above the reachable
    0.90936058... and was dropped: the front ended at 90.1 %.)
    """
    acc5 = Accommodator(DEVICE, ansur_population(), 0.005)
    front5 = pareto_front(acc5)
    assert front5.max_fraction == pytest.approx(0.909, abs=5e-4)
    assert front5.fraction[-1] == front5.max_fraction
    assert np.all(np.diff(front5.fraction) > 0) and np.all(np.diff(front5.travel) > 0)
    # explicit targets below the maximum: the front still ends at it
    short = pareto_front(acc5, targets=[0.7])
    assert short.fraction[-1] == short.max_fraction
    assert short.travel[-1] == pytest.approx(front5.travel[-1])
