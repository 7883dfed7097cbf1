"""matplotlib figures: content (labels, plotted points, values, box extents), not just files."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from matplotlib.patches import Polygon

from exodesign.exceptions import OutputError, VisualisationError
from exodesign.simulate import paper_grid_2d, paper_grid_3d
from exodesign.viz import adjustment_space_figure, error_grid_figure, save_figure
from exodesign.viz.figures.paper import TrialCors


def _offsets(ax, i=0):
    return np.asarray(ax.collections[i].get_offsets())


def test_error_grid_has_one_square_per_preset_coloured_by_its_mean_error():
    rng = np.random.default_rng(1)
    T = np.repeat(paper_grid_3d((0.0, -5.0)), 2, axis=0)
    E = T + rng.normal(0, 0.002, T.shape)
    fig = error_grid_figure(T, E)
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(panels) == 2
    assert [ax.get_title() for ax in panels] == ["Y = 0 mm, 49 presets, 98 measurements",
                                                 "Y = -5 mm, 49 presets, 98 measurements"]
    err = np.linalg.norm(E - T, axis=1) * 1e3
    for ax, y in zip(panels, (0.0, -0.005), strict=True):
        xy = _offsets(ax)
        assert xy.shape == (49, 2)
        assert sorted(set(xy[:, 0])) == [-24, -16, -7, 0, 7, 16, 24]
        mean = np.asarray(ax.collections[0].get_array())
        for (x, z), m in zip(xy, mean, strict=True):
            pick = np.all(np.isclose(T, [x * 1e-3, y, z * 1e-3]), axis=1)
            assert pick.sum() == 2 and m == pytest.approx(err[pick].mean())
        assert ax.get_xlabel() == "preset anterior X (mm)"
        assert len(ax.texts) == 49
    assert panels[0].get_ylabel() == "preset lateral Z (mm)"
    assert fig.axes[-1].get_ylabel() == "error (mm)"
    assert f"mean {err.mean():.2f} mm, SD {err.std(ddof=1):.2f} mm, n = 196" in \
        fig.get_suptitle()


def test_error_grid_2d_is_one_panel_and_drops_unobservable_fits_with_a_note():
    T = np.repeat(paper_grid_2d(), 3, axis=0)
    E = T + 0.0005
    E[5, 2] = np.nan
    fig = error_grid_figure(T, E, plane=("x", "y"), level=None)
    (ax,) = (a for a in fig.axes if a.get_label() != "<colorbar>")
    assert _offsets(ax).shape == (77, 2)
    assert ax.get_ylabel() == "preset superior Y (mm)"
    assert "n = 230" in fig.get_suptitle()
    assert any("1 fit(s) without a fully observable COR" in t.get_text() for t in fig.texts)


@pytest.mark.parametrize(("presets", "estimates", "kw", "message"), [
    (np.zeros((3, 2)), np.zeros((3, 2)), {}, r"\(n, 3\)"),
    (np.zeros((3, 3)), np.zeros((2, 3)), {}, "must match"),
    (np.zeros((3, 3)), np.full((3, 3), np.nan), {}, "no estimate"),
    (np.zeros((3, 3)), np.zeros((3, 3)), {"plane": ("x", "w")}, "axis must be"),
])
def test_error_grid_rejects_bad_input(presets, estimates, kw, message):
    with pytest.raises(VisualisationError, match=message):
        error_grid_figure(presets, estimates, **kw)


@pytest.fixture(scope="module")
def two_trials(device):
    rng = np.random.default_rng(2)
    first = np.array([0.050, -0.040, 0.045]) + rng.normal(0, 0.005, (12, 3))
    adjusted = {"width_right": 0.02, "depth_right": 0.02, "height": -0.03}
    shift = device.kcf_origin(adjusted)["right"] - device.kcf_origin()["right"]
    second = first - shift + rng.normal(0, 0.003, (12, 3))
    return first, second, adjusted, shift


def test_adjustment_space_shows_the_range_box_the_cors_and_the_kcf(device, two_trials):
    first, second, adjusted, shift = two_trials
    fig = adjustment_space_figure(
        device, "right", [TrialCors("(a) centred", first), TrialCors("(b) adjusted", second,
                                                                     adjusted)],
        planes=(("z", "x"), ("z", "y")), recommended_setting=adjusted)
    axes = np.array(fig.axes).reshape(2, 2)
    for r, (lo, hi) in enumerate((((-20, -20), (20, 20)), ((-20, -30), (20, 30)))):
        for ax in axes[r]:
            box = next(p for p in ax.patches if isinstance(p, Polygon))
            xy = box.get_xy()
            assert np.allclose(xy.min(axis=0), lo) and np.allclose(xy.max(axis=0), hi)
    assert axes[0, 0].get_xlabel() == "lateral Z (mm)"
    assert axes[0, 0].get_ylabel() == "anterior X (mm)"
    assert axes[1, 0].get_ylabel() == "superior Y (mm)"
    # segment CORs of trial (a): 12 points at (z, x) mm
    assert np.allclose(_offsets(axes[0, 0], 0), first[:, [2, 0]] * 1e3)
    # trial (b): the CORs are drawn where the body is, i.e. shifted back by the adjustment
    assert np.allclose(_offsets(axes[0, 1], 0), (second + shift)[:, [2, 0]] * 1e3)
    # mean COR (a red triangle) and the KCF origin at each trial's setting
    assert np.allclose(_offsets(axes[0, 0], 1), [first.mean(axis=0)[[2, 0]] * 1e3])
    assert np.allclose(_offsets(axes[0, 0], 2), [[0, 0]])
    assert np.allclose(_offsets(axes[1, 1], 2), [shift[[2, 1]] * 1e3])
    # the recommended KCF origin on the last trial only
    assert len(axes[0, 1].collections) == 4 and len(axes[0, 0].collections) == 3
    apart = np.linalg.norm((second + shift).mean(axis=0) - first.mean(axis=0)) * 1e3
    assert f"mean CORs {apart:.1f} mm apart" in fig.get_suptitle()
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[:4] == ["adjustment range", "segment CORs", "mean of the segment CORs",
                          "KCF origin at the trial setting"]


def test_adjustment_space_marks_the_fitted_cor_beside_the_segment_mean(device, two_trials):
    first, second, adjusted, _ = two_trials
    fitted = first.mean(axis=0) + np.array([0.004, -0.003, 0.0])
    fig = adjustment_space_figure(
        device, "right", [TrialCors("(a) centred", first, fitted_kcf=fitted),
                          TrialCors("(b) adjusted", second, adjusted)],
        recommended_setting=adjusted)
    a, b = fig.axes
    assert np.allclose(_offsets(a, 2), [fitted[[2, 0]] * 1e3])  # the star, after the mean
    assert len(a.collections) == 4 and len(b.collections) == 4
    apart = np.linalg.norm(fitted - first.mean(axis=0)) * 1e3
    assert f"{apart:.1f} mm from the mean" in a.get_title()
    assert "from the mean" not in b.get_title()  # no fitted COR given for (b)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "fitted COR (whole trial, as in the report)" not in labels  # legend of the last
    fig = adjustment_space_figure(device, "right", [TrialCors("(a)", first, fitted_kcf=fitted)],
                                  recommended_setting=adjusted)
    ro = (device.kcf_origin(adjusted)["right"] - device.kcf_origin()["right"]) * 1e3
    assert f"{np.linalg.norm(fitted * 1e3 - ro):.1f} mm to the fitted COR" in \
        fig.axes[0].get_title()


def test_adjustment_space_draws_a_redesigned_range(device, two_trials):
    first, *_ = two_trials
    fig = adjustment_space_figure(device, "left", [TrialCors("left", first * [1, 1, -1])],
                                  ranges={"width_left": (-0.04, 0.05)})
    (ax,) = fig.axes
    boxes = [p.get_xy() for p in ax.patches if isinstance(p, Polygon)]
    assert len(boxes) == 2
    assert np.allclose(boxes[1][:, 0].min(), -50) and np.allclose(boxes[1][:, 0].max(), 40)
    with pytest.raises(VisualisationError, match="at least one trial"):
        adjustment_space_figure(device, "left", [])
    with pytest.raises(VisualisationError, match="no finite segment COR"):
        adjustment_space_figure(device, "left", [TrialCors("x", np.full((2, 3), np.nan))])


def test_save_figure_writes_a_png_atomically(tmp_path, two_trials):
    T = paper_grid_2d()
    path = save_figure(error_grid_figure(T, T + 0.001, plane=("x", "y"), level=None),
                       tmp_path / "grid.png", dpi=60)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    assert [p.name for p in tmp_path.iterdir()] == ["grid.png"]
    with pytest.raises(OutputError, match="does not exist"):
        save_figure(error_grid_figure(T, T), tmp_path / "no" / "x.png")


def test_figures_never_import_pyplot():
    code = ("import sys, numpy as np; from exodesign.viz import error_grid_figure; "
            "error_grid_figure(np.zeros((2, 3)), np.ones((2, 3)) * 1e-3); "
            "sys.exit('matplotlib.pyplot' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
