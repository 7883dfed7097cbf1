"""A study whose target the device cannot reach still answers (exit 0, warning, JSON)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from devices import no_depth_device

from exodesign import Device
from exodesign.cli import main
from exodesign.exceptions import UnreachableTargetError
from exodesign.population import ansur_population, read_population_csv, write_population_csv
from exodesign.redesign import Accommodator, optimise_ranges
from exodesign.redesign.ranges import Ranges
from exodesign.redesign.stops import unbounded


@pytest.fixture(scope="module")
def case(tmp_path_factory: pytest.TempPathFactory) -> tuple[Device, Path]:
    folder = tmp_path_factory.mktemp("nodepth")
    dev = no_depth_device(folder)
    pop = write_population_csv(ansur_population(n=200, seed=2), folder / "pop.csv")
    return dev, pop


def test_optimise_says_how_far_it_gets(case: tuple[Device, Path]) -> None:
    dev, pop_file = case
    acc = Accommodator(dev, read_population_csv(pop_file), 0.010)
    with pytest.raises(UnreachableTargetError) as info:
        optimise_ranges(acc, 0.95)
    best = acc.evaluate(unbounded(acc, acc.ranges(), None)).fraction
    assert info.value.best_fraction == pytest.approx(best) and 0.2 < best < 0.95
    assert info.value.target == 0.95


def test_study_answers_with_the_best_reachable_redesign(case: tuple[Device, Path],
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    dev, pop_file = case
    code = main(["study", str(pop_file), "--device", str(dev.path), "--json"])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    s = json.loads(out)
    assert s["target"] == 0.95 and s["target_reached"] is False
    best = s["best_reachable_fraction"]
    assert s["redesign_target"] == best and s["accommodated_fraction_redesign"] >= best - 1e-12
    assert any("cannot be reached" in w and "best fraction instead" in w
               for w in s["warnings"])
    acc = Accommodator(dev, read_population_csv(pop_file), 0.010)
    assert s["accommodated_fraction"] == pytest.approx(acc.fraction())
    assert s["accommodated_fraction_on_body"] <= s["accommodated_fraction"]
    redesigned = Ranges.from_mm(acc.kcf, s["ranges_mm"])
    assert acc.fraction(redesigned) == pytest.approx(s["accommodated_fraction_redesign"])
    assert s["added_travel_mm"] > 0
    code = main(["study", str(pop_file), "--device", str(dev.path)])
    out, _ = capsys.readouterr()
    assert code == 0
    assert f"at most {best * 100:.1f} %" in out and "warning: target 0.95 cannot be reached" in out


def test_a_reachable_target_says_so(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    pop = write_population_csv(ansur_population(n=100, seed=3), tmp_path / "p.csv")
    assert main(["study", str(pop), "--target", "0.8", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["target_reached"] is True and s["best_reachable_fraction"] is None
    assert s["redesign_target"] == s["target"] == 0.8


def test_a_target_beyond_the_max_extension_answers_too(capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    """(Was exit 2; the third-wave contract makes it an answer.)"""
    code = main(["study", "--ansur", "--n", "50", "--target", "1", "--max-extension-mm", "5",
                 "--json"])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    s = json.loads(out)
    assert s["target_reached"] is False and s["best_reachable_fraction"] < 1
    # at most 5 mm rounded up to a whole notch: one notch on each axis here
    steps = {a.name: a.to_display(a.step) for a in Device.default().axes}
    assert all(max(v) <= steps[k] + 1e-9 for k, v in s["added_mm"].items())
