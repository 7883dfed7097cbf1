"""The studies' quick modes: each script runs, writes tables that agree with independent
computations and with the committed full results, and stable bytes.

Every study in ``studies/`` is imported by path and its ``main(["--quick", "--out", DIR])`` run
once into a temporary folder (shared by the tests of that study) and once more into another
folder for the byte-for-byte comparison. Where a quick figure has a counterpart in the
committed ``studies/results/`` (same motion, same error model), it is compared with it, with a
tolerance derived from the sampling error; elsewhere the test recomputes it from the library.
"""

from __future__ import annotations

import importlib.util
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

STUDIES = Path(__file__).resolve().parents[1] / "studies"
COMMITTED = STUDIES / "results"
NAMES = ("field_study", "range_redesign", "protocols", "mockup_2d", "mockup_3d",
         "migration_motions")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def load(name: str):
    if str(STUDIES) not in sys.path:  # the studies import their sibling modules, as when run
        sys.path.insert(0, str(STUDIES))
    spec = importlib.util.spec_from_file_location(f"study_{name}", STUDIES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module          # dataclasses look their module up while defined
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """``quick(name, run="a")`` → the output folder of that study's quick run (cached)."""
    done: dict[tuple[str, str], Path] = {}

    def run(name: str, tag: str = "a") -> Path:
        if (name, tag) not in done:
            out = tmp_path_factory.mktemp(f"{name}-{tag}")
            assert load(name).main(["--quick", "--out", str(out)]) == 0
            done[name, tag] = out
        return done[name, tag]

    return run


def section(md: str, number: int) -> str:
    """The text of section ``## <number>.`` up to the next section."""
    m = re.search(rf"^## {number}\. .*?(?=^## |\Z)", md, flags=re.M | re.S)
    assert m, f"no section {number}"
    return m.group(0)


def rows(text: str) -> list[list[str]]:
    """The body rows of the first Markdown table in ``text`` (header and rule dropped)."""
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    assert len(lines) >= 3, "no table"
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:]]


def num(cell: str) -> float:
    """The first number of a cell (``12.3 ± 4.5`` → 12.3, ``57.7 %`` → 57.7)."""
    m = re.search(r"[-+]?\d+(?:\.\d+)?", cell)
    assert m, f"no number in {cell!r}"
    return float(m.group(0))


def _grid_table(md: str, title: str) -> dict[float, dict[float, float]]:
    """The ``Z \\ X`` table after the line ``title``: z → x → value."""
    block = md.split(title, 1)[1].split("\n\n", 2)[1]
    lines = [ln for ln in block.splitlines() if ln.startswith("|")]
    xs = [float(c) for c in lines[0].strip("|").split("|")[1:]]
    out: dict[float, dict[float, float]] = {}
    for ln in lines[2:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        out[float(cells[0])] = {x: float(v) for x, v in zip(xs, cells[1:], strict=True)}
    return out


def _zero_preset_2d_errors() -> tuple[list[float], list[float]]:
    """Kasa (in-plane) and default-fit errors, mm, of the 2D quick run's zero-preset trials."""
    from exodesign import Device
    from exodesign.cor import fit_trial
    from exodesign.cor.algebraic import circle_in_plane
    from exodesign.simulate import PAPER_MOCKUPS, paper_grid_2d, simulate_trial

    grid = paper_grid_2d()
    size = np.abs(grid).max(axis=1)
    quick = grid[(size == 0) | (np.abs(grid[:, 0]) == grid[:, 0].max())
                 & (np.abs(grid[:, 1]) == grid[:, 1].max())]
    index = int(np.flatnonzero(np.abs(quick).max(axis=1) == 0)[0])
    device = Device.default()
    kasa_mm, ml_mm = [], []
    for rep in range(2):
        trial = simulate_trial(device, "right", np.zeros(3), protocol=PAPER_MOCKUPS["paper-2d"],
                               errors="paper-2d", seed=2025 + 2 * index + rep, n_samples=300)
        P = device.contact_points("right", trial.phi, trial.theta, trial.d_l, trial.l_init)
        est, plane = circle_in_plane(P, "kasa")
        e = est.centre - (est.centre @ plane.normal) * plane.normal
        kasa_mm.append(float(np.linalg.norm(e)) * 1e3)
        fit = fit_trial(trial, device)
        B = fit.observable_basis
        ml_mm.append(float(np.linalg.norm(B @ fit.centre_along(B.T))) * 1e3)
    return kasa_mm, ml_mm


def check_pngs(folder: Path, names: list[str]) -> None:
    for name in names:
        data = (folder / name).read_bytes()
        assert data.startswith(PNG_SIGNATURE), name
        assert b"matplotlib version" not in data, f"{name} carries the software version"


@pytest.mark.parametrize("name", NAMES)
def test_two_quick_runs_give_the_same_bytes(quick, name):
    a, b = quick(name, "a"), quick(name, "b")
    files_a = sorted(p.name for p in a.iterdir())
    assert files_a == sorted(p.name for p in b.iterdir())
    assert any(f.endswith(".md") for f in files_a) and any(f.endswith(".png") for f in files_a)
    for f in files_a:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f"{name}: {f} differs"


def test_field_study_accounts_for_every_wearer_and_splits_what_remains(quick):
    out = quick("field_study")
    md = (out / "field_study.md").read_text(encoding="utf-8")
    first, spiral = section(md, 1), section(md, 5)
    for text in (first, spiral):
        table = {r[0]: r for r in rows(next(b for b in text.split("\n\n")
                                             if b.startswith("| scenario | shoulders |")))}
        assert set(table) == {"ANSUR model", "+ 40 mm scatter", "paper"}
        for name in ("ANSUR model", "+ 40 mm scatter"):
            r = table[name]
            refused, wearers = (int(x) for x in r[8].split(" of "))
            # every wearer is adjusted (two shoulders) or counted as refused / not measurable
            said = re.search(rf"^- {re.escape(name)}: .*?(\d+) not measurable", text, re.M)
            unmeasurable = int(said.group(1)) if said else 0
            assert int(r[1]) + 2 * refused + 2 * unmeasurable == 2 * wearers
            if int(r[1]):
                assert all(math.isfinite(num(c)) and 0 < num(c) < 300 for c in r[2:8])
                # the full plan (height too) leaves less true misalignment than the centred one
                assert num(r[7]) < num(r[3])
    table = {r[0]: r for r in rows(first.split("Wearers without")[0])}
    assert num(table["+ 40 mm scatter"][3]) > num(table["ANSUR model"][3])
    assert "got no recommendation (an `unusable` trial-1 fit" in md
    breakdowns = [b for b in (section(md, 2) + spiral).split("\n\n")
                  if b.startswith("| scenario | plan |")]
    assert len(breakdowns) == 2
    for text in breakdowns:
        for r in rows(text):
            floor, limits, tool = num(r[2]), num(r[3]), num(r[4])
            # the oracles: the best setting for the true COR can only get worse with limits,
            # and no setting the tool picks beats the best one within the limits
            assert floor <= limits + 1e-9 and limits <= tool + 0.05
            assert 0 <= num(r[8]) <= 100
    ablation = {(r[0], r[1].split(" (")[0]): r
                for r in rows(section(md, 4).split("What the migration handling buys")[1])}
    for motion in ("paper-circle", "spiral"):
        default = ablation[motion, "field, default fit"]
        none = ablation[motion, "field, no migration model"]
        still = ablation[motion, "field without migration, no migration model"]
        # ignoring the moving shoulder costs more than the default handling, and the truth
        # falls outside the ignorant fit's ellipsoid more often; without the moving shoulder
        # the other errors cost less than the migration does
        assert num(none[2]) > num(default[2]) > num(still[2])
        assert num(none[5]) < num(default[5])
    check_pngs(out, ["field_study_misalignment.png", "field_study_adjustment_space.png"])


def test_range_redesign_reaches_its_targets_with_growing_travel(quick):
    out = quick("range_redesign")
    md = (out / "range_redesign.md").read_text(encoding="utf-8")
    acc = {r[0]: [num(c) for c in r[1:]] for r in rows(section(md, 1))}
    assert set(acc) == {"5 mm", "10 mm"}
    assert all(0 <= v <= 100 for v in acc["5 mm"] + acc["10 mm"])
    assert all(a <= b for a, b in zip(acc["5 mm"], acc["10 mm"], strict=True))
    designs = rows(section(md, 3))
    ten = [r for r in designs if r[0] == "10 mm" and r[1] == "all"]
    assert [num(r[2]) for r in ten] == [90.0, 95.0, 99.0]
    travel = [num(r[3]) for r in ten]
    assert travel == sorted(travel) and travel[0] > 0
    assert all(num(r[4]) >= num(r[2]) for r in ten)          # the target is reached
    five = {num(r[2]): r for r in designs if r[0] == "5 mm" and r[1] == "all"}
    assert "unreachable" in five[99.0][3]                    # the notches alone leave > 5 mm
    finer = {num(r[2]): r for r in rows(section(md, 4))}
    assert "unreachable" not in finer[99.0][3] and num(finer[99.0][4]) >= 99.0
    for r in rows(section(md, 5)):
        pts = re.findall(r"(\d+) → (\d+\.\d) %", r[1])
        travel, frac = [float(t) for t, _ in pts], [float(f) for _, f in pts]
        assert travel == sorted(travel) and frac == sorted(frac) and travel[0] == 0
    check_pngs(out, ["range_redesign_pareto.png", "range_redesign_curves.png",
                     "range_redesign_cloud.png"])


def test_protocols_bounds_errors_and_the_failing_cone(quick):
    out = quick("protocols")
    md = (out / "protocols.md").read_text(encoding="utf-8")
    bound = {r[0]: num(r[1]) for r in rows(section(md, 1))}
    assert set(bound) == {"paper-circle", "spiral", "segments", "figure-eight", "cap"}
    # The bound falls as 1/sqrt(samples) for the same path: the quick 3 s bound is the committed
    # 10 s bound (same 30° range, same rate) times sqrt(10 / 3), to the samples' discreteness.
    full = (COMMITTED / "protocols.md").read_text(encoding="utf-8")
    header = next(ln for ln in section(full, 1).splitlines() if ln.startswith("| protocol"))
    col = [c.strip() for c in header.strip("|").split("|")].index("30°, 10 s")
    committed = {r[0]: num(r[col]) for r in rows(section(full, 1))}
    for name, b in bound.items():
        assert b == pytest.approx(committed[name] * math.sqrt(10 / 3), rel=0.03), name
    ratios = []
    for r in rows(section(md, 2)):
        rms, ratio = num(r[1]), float(re.search(r"\(([\d.]+)\)", r[1]).group(1))
        assert ratio == pytest.approx(rms / bound[r[0]], abs=0.006), r   # the ratio is RMS/bound
        ratios.append(ratio)
    # An efficient estimator's squared RMS error over 3 trials is at least as spread as
    # bound² · chi²(3)/3 (all error along one direction); pooled over the 5 protocols,
    # chi²(15)/15. The band holds with probability 0.998 for such an estimator and fails for
    # one whose error is 1.6x the bound.
    pooled = math.sqrt(np.mean(np.square(ratios)))
    lo, hi = (math.sqrt(stats.chi2.ppf(p, 15) / 15) for p in (0.001, 0.999))
    assert lo < pooled < hi, (pooled, lo, hi)
    cone = section(md, 5)
    assert "not observable along the cone axis" in cone and "`cor_mm` = [None, None, None]" in cone
    legs = rows(cone)
    with_legs = [num(r[1]) for r in legs[:-1]]
    rim = [num(r[2]) for r in legs[:-1]]
    assert rim == sorted(rim) and rim[-1] > 50 * rim[0]      # tends to the cone: blows up
    assert max(with_legs) < 1.0 and legs[-1][2] == "∞"
    check_pngs(out, ["protocols_error.png", "protocols_cone.png"])


def test_mockup_2d_zero_preset_beats_the_grid(quick):
    out = quick("mockup_2d")
    md = (out / "mockup_2d.md").read_text(encoding="utf-8")
    grid = {r[0]: r for r in rows(section(md, 1))}
    zero = {r[0]: r for r in rows(section(md, 2))}
    paper = "Kasa on the raw points (the paper's pipeline)"
    ml = "ML, self-calibrating (default)"
    assert paper in grid and ml in grid
    # The zero preset's errors, recomputed here from the library alone (the quick run: seed
    # 2025 + run index, 300 samples, right arm, the calibrated 2D mock-up motion and errors).
    kasa_mm, ml_mm = _zero_preset_2d_errors()
    assert num(zero[paper][1]) == pytest.approx(np.mean(kasa_mm), abs=6e-4)
    assert num(zero[ml][1]) == pytest.approx(np.mean(ml_mm), abs=6e-4)
    assert num(zero[paper][1]) < num(grid[paper][1])
    assert "| Y \\ X (mm) |" in section(md, 4)
    check_pngs(out, ["mockup_2d_grid_paper.png", "mockup_2d_grid_ml.png",
                     "mockup_2d_growth.png"])


def test_mockup_3d_paper_pipeline_and_the_tools_motion(quick):
    out = quick("mockup_3d")
    md = (out / "mockup_3d.md").read_text(encoding="utf-8")
    grid = {r[0]: r for r in rows(section(md, 1))}
    paper = "Kasa on the raw points (the paper's pipeline)"
    full = (COMMITTED / "mockup_3d.md").read_text(encoding="utf-8")
    # The bound of the mock-up motion does not depend on the presets: the committed sentence.
    sentence = r"KCR bound for the preset's white noise alone is ([\d.]+) mm RMS"
    assert re.search(sentence, md).group(1) == re.search(sentence, full).group(1)
    # The quick presets (zero, four corners of the top Y level) are in the committed full run
    # with other seeds: the quick Kasa mean (10 trials) agrees with the committed per-preset
    # means of the same presets. Within-preset SD ~0.85 mm → SE of the difference ~0.4 mm;
    # 1.5 mm is ~4 SE, and a Kasa bias moved by 2 mm fails.
    top = _grid_table(full, "Y = 5 mm:")
    corners = [top[z][x] for z in (min(top), max(top)) for x in (min(top[z]), max(top[z]))]
    zero_full = num({r[0]: r for r in rows(section(full, 3))}[paper][1])
    expected = (sum(corners) + zero_full) / 5
    assert num(grid[paper][2]) == pytest.approx(expected, abs=1.5)
    for name, r in grid.items():                             # "k of n" determined
        if name != "paper":
            k, n = (int(v) for v in re.findall(r"\d+", r[1])[:2])
            assert 0 <= k <= n
    tool = {r[0]: r for r in rows(section(md, 2))}
    ml = tool["ML, self-calibrating (default)"]
    assert "10 of 10" in ml[1] and num(ml[2]) < num(grid[paper][2]) / 10
    growth = {r[0]: r for r in rows(section(md, 4))}
    assert math.isfinite(num(growth[paper][-2]))             # slope of error vs size
    check_pngs(out, ["mockup_3d_grid_paper.png", "mockup_3d_grid_spiral.png",
                     "mockup_3d_growth.png"])


def test_migration_motions_table_is_the_fits_own(quick):
    # Recompute one quick row from the library: the 50° spiral on the moving shoulder.
    out = quick("migration_motions")
    text = (out / "migration_motions.md").read_text()
    study = load("migration_motions")
    from exodesign import Device

    row = study.run_motion(Device.default(), "spiral", {"half_angle_deg": 50.0},
                           "migration-real", 4)
    assert f"| spiral 50° | {row['n']} ({row['skipped']}) | {row['error']:.2f} | " \
           f"{row['sd']:.2f} |" in text
    assert (out / "migration_motions.png").read_bytes().startswith(PNG_SIGNATURE)
