"""``exodesign demo``: the whole pipeline end to end, and its results agree with the API."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from exodesign import Device
from exodesign.adjust import recommend
from exodesign.cli import main
from exodesign.cor import fit_trial
from exodesign.demo import example_wearers
from exodesign.exceptions import AdjustmentError
from exodesign.population import ansur_population
from exodesign.redesign.study import run_study
from exodesign.trial import read_trial_csv


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory) -> tuple[Path, dict, str]:
    out = tmp_path_factory.mktemp("demo") / "run"
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["demo", "--out", str(out), "--json"]) == 0
    return out, json.loads((out / "results.json").read_text()), err.getvalue()


def test_demo_writes_every_output(demo_run):
    out, results, err = demo_run
    for name in ("report.md", "results.json", "scene.html"):
        assert (out / name).stat().st_size > 1000
    figures = results["files"]["figures"]
    assert len(figures) == 6 and all((out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
                                     for f in figures)
    assert len(list((out / "trials").glob("*.csv"))) == 12  # 3 wearers x 2 arms x 2 trials
    assert "<html" in (out / "scene.html").read_text()[:2000].lower()
    assert "done:" in err  # progress went to stderr
    report = (out / "report.md").read_text()
    for w in results["wearers"]:
        assert f"### {w['subject']}" in report
    assert f"{100 * results['population']['accommodated_fraction']:.1f} %" in report


def test_demo_fits_and_recommendations_agree_with_the_api(demo_run):
    out, results, _ = demo_run
    device = Device.default()
    wearers = example_wearers().subjects
    assert [w["subject"] for w in results["wearers"]] == wearers.ids.tolist()
    for w in results["wearers"]:
        fits = {}
        for side, arm in w["arms"].items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                trial = read_trial_csv(out / arm["first_trial"]["file"], device=device)
            fits[side] = fit_trial(trial, device)
            np.testing.assert_allclose(fits[side].centre * 1e3, arm["first_trial"]["fit"]["cor_mm"],
                                       atol=1e-6)
        # the demo follows every plan (an unusable fit is accepted and named; issue 21)
        adj = recommend(device, fits, device.centred_setting(), accept_unusable=True)
        if any(f.quality is not None and f.quality.verdict()[0] == "unusable"
               for f in fits.values()):
            with pytest.raises(AdjustmentError, match="fit verdict 'unusable'"):
                recommend(device, fits, device.centred_setting())
        got = w["adjustment"]["setting_mm"]
        for name, value in adj.setting.items():
            assert got[name] == pytest.approx(value * 1e3, abs=1e-6)
        assert w["adjustment"]["instructions"] == list(adj.instructions)


def test_demo_population_study_agrees_with_the_api(demo_run):
    _, results, _ = demo_run
    study = run_study(Device.default(), ansur_population(), tolerance=0.010, target=0.95)
    pop = results["population"]
    assert pop["accommodated_fraction"] == pytest.approx(study.current.fraction, abs=1e-12)
    assert pop["ranges_mm"] == study.design.ranges.to_mm()
    assert pop["added_travel_mm"] == pytest.approx(study.design.added_travel * 1e3, abs=1e-6)
    assert pop["accommodated_fraction_redesign"] >= 0.95
    assert [p["accommodated_fraction"] for p in pop["pareto_front"]] == sorted(
        p["accommodated_fraction"] for p in pop["pareto_front"])


def test_demo_refuses_a_bad_seed(capsys, tmp_path):
    assert main(["demo", "--out", str(tmp_path / "x"), "--seed", "-1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--seed: expected an integer >= 0" in err
    assert not (tmp_path / "x").exists()
