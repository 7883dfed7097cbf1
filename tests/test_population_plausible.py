"""Implausible populations (metres in mm columns, sides swapped) and small-sample intervals."""

from __future__ import annotations

import numpy as np
import pytest

from exodesign import Device
from exodesign.cli import main
from exodesign.exceptions import PopulationError
from exodesign.population import Population, ansur_population, write_population_csv
from exodesign.population.plausible import check_plausible
from exodesign.redesign.confidence import effective_n, wilson_interval
from exodesign.redesign.study import run_study


def test_swapped_sides_are_refused_naming_the_rows():
    p = ansur_population(n=20, seed=1)
    side = p.side.copy()
    side[[0, 1]] = side[[1, 0]]                 # subject 0's shoulders swapped
    bad = Population(subject=p.subject, side=side, cor=p.cor, columns=p.columns, source="f.csv")
    with pytest.raises(PopulationError, match=rf"f.csv: 2 shoulder\(s\) on the other side .*"
                                              rf"subject '{p.subject[0]}' \(left\), subject "
                                              rf"'{p.subject[0]}' \(right\), e.g. z = "):
        check_plausible(bad)
    assert check_plausible(p) == []


def test_rows_in_metres_are_named_in_a_warning():
    p = ansur_population(n=20, seed=1)
    cor = p.cor.copy()
    cor[5] *= 1e-3
    mixed = Population(subject=p.subject, side=p.side, cor=cor, columns=p.columns)
    (warning,) = check_plausible(mixed)
    assert warning.startswith("1 of 40 shoulder(s) lie within 50 mm of the torso origin")
    assert f"subject '{p.subject[5]}' ({p.side[5]})" in warning


def test_swapped_population_exits_2_at_the_cli(tmp_path, capsys):
    p = ansur_population(n=10, seed=3)
    swapped = Population(subject=p.subject, side=np.where(p.side == "right", "left", "right"),
                         cor=p.cor, columns=p.columns)
    path = write_population_csv(swapped, tmp_path / "s.csv")
    assert main(["study", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "right and left swapped" in err


@pytest.mark.parametrize(("k", "n", "lo", "hi"), [(12, 12, 0.7575, 1.0), (0, 10, 0.0, 0.2775),
                                                  (5, 10, 0.2366, 0.7634)])
def test_wilson_interval_known_values(k, n, lo, hi):
    got = wilson_interval(np.arange(n) < k, np.ones(n))
    assert got == pytest.approx((lo, hi), abs=1e-4)


def test_wilson_interval_covers_at_its_level():
    """Binomial samples of 40 at p = 0.8: the interval holds p about 95 % of the time."""
    rng = np.random.default_rng(0)
    hits = [lo <= 0.8 <= hi for lo, hi in
            (wilson_interval(rng.random(40) < 0.8, np.ones(40)) for _ in range(2000))]
    assert 0.92 < np.mean(hits) < 0.98


def test_weights_shrink_the_effective_sample():
    assert effective_n(np.ones(10)) == pytest.approx(10)
    assert effective_n([1, 1, 1, 1, 4]) == pytest.approx(64 / 20)
    a = wilson_interval(np.arange(10) < 8, np.ones(10))
    b = wilson_interval(np.arange(10) < 8, [1, 1, 1, 1, 1, 1, 1, 1, 4, 4])
    assert (b[1] - b[0]) > (a[1] - a[0])


def test_a_small_study_gives_an_interval_on_every_fraction(tmp_path, capsys):
    pop = ansur_population(n=12, seed=1)
    study = run_study(Device.default(), pop, 0.010, 0.9)
    s = study.to_json()
    for key in ("accommodated_fraction", "accommodated_fraction_on_body",
                "accommodated_fraction_redesign", "accommodated_fraction_on_body_redesign"):
        lo, hi = s[f"{key}_ci95"]
        assert lo <= s[key] <= hi and hi - lo > 0.2
    for group in s["by_sex"].values():
        lo, hi = group["accommodated_fraction_ci95"]
        assert lo <= group["accommodated_fraction"] <= hi
    assert s["confidence"]["n_effective"] == pytest.approx(12)
    assert any("only 12 (effective) subjects" in w for w in s["warnings"])
    path = write_population_csv(pop, tmp_path / "p.csv")
    assert main(["study", str(path), "--target", "0.9"]) == 0
    lo, hi = s["accommodated_fraction_ci95"]
    assert f"95 % CI {lo * 100:.1f}-{hi * 100:.1f} %" in capsys.readouterr().out
    big = run_study(Device.default(), ansur_population(n=400, seed=1), 0.010, 0.9).to_json()
    assert not any("effective) subjects" in w for w in big["warnings"])
