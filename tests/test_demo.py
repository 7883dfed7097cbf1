"""``exodesign demo``: the whole pipeline end to end, and its results agree with the API."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from exodesign import Device
from exodesign.adjust import recommend
from exodesign.adjust.prior import CorPrior
from exodesign.cli import main
from exodesign.cor import fit_trial
from exodesign.demo import example_wearers
from exodesign.demo.pipeline import WORSE_TOL
from exodesign.demo.sizing import model_cors
from exodesign.population import ansur_population
from exodesign.redesign.study import run_study
from exodesign.trial import read_trial_csv


def _si(device, setting_mm):
    return device.check_setting({n: device.axis(n).from_display(v)
                                 for n, v in setting_mm.items()})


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
    for name in ("report.md", "results.json"):
        assert (out / name).stat().st_size > 1000
    figures = results["files"]["figures"]
    assert len(figures) == 6 and all((out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
                                     for f in figures)
    n_trials = sum(len(a["trials"]) for w in results["wearers"] for a in w["arms"].values())
    assert n_trials >= 12  # 3 wearers x 2 arms x 2 trials (+ repeats of unusable fits)
    assert len(list((out / "trials").glob("*.csv"))) == n_trials
    # one scene per wearer, each with that wearer's name
    scenes = results["files"]["scenes"]
    assert [f"scenes/{w['subject']}.html" for w in results["wearers"]] == scenes
    for w, f in zip(results["wearers"], scenes, strict=True):
        html = (out / f).read_text()
        assert "<html" in html[:2000].lower() and w["subject"] in html
    assert "done:" in err  # progress went to stderr
    report = (out / "report.md").read_text()
    for w in results["wearers"]:
        assert f"### {w['subject']}" in report
    assert f"{100 * results['population']['accommodated_fraction']:.1f} %" in report


def test_demo_uses_the_recommended_spiral_and_no_fit_is_unusable(demo_run):
    _, results, _ = demo_run
    assert results["protocol"] == "spiral" and results["protocol_half_angles_deg"][0] == 50.0
    verdicts = [t["verdict"] for w in results["wearers"] for a in w["arms"].values()
                for t in a["trials"]]
    # issue 21: fits mostly good (the verdict doubts only what a repeat checks or narrows)
    assert verdicts.count("good") > len(verdicts) / 2, verdicts
    for w in results["wearers"]:
        # a note names a trial by its file name, never by a path (the output's staging
        # directory changes from run to run: the same seed must give the same bytes)
        assert not any("/" in n or ".exodesign-" in n for n in w["reader_warnings"]), w
        for arm in w["arms"].values():
            for t in arm["trials"]:
                assert t["protocol"] == "spiral" and t["verdict"] == t["fit"]["quality"]["verdict"]
                if t["half_angle_deg"] != 50.0:  # only where the slide cannot follow it, said
                    name = Path(t["file"]).name
                    assert t["half_angle_deg"] in (45.0, 40.0, 35.0, 30.0), name
                    assert any(n.startswith(f"{name}: the slide cannot follow a 50° spiral")
                               for n in w["reader_warnings"]), name
            # what the plans rest on is never unusable (a repeat would have been combined in)
            plan_fit = arm["trials"][0] if len(arm["trials"]) == 2 else None
            if plan_fit is not None:
                assert plan_fit["verdict"] != "unusable", plan_fit["file"]
            assert arm["combined"]["verdict"] != "unusable"
        for adj in (w["adjustment"], w["final_adjustment"]):
            assert all(q["verdict"] != "unusable" for qs in adj["cor_quality"].values()
                       for q in qs)
            assert not any("accepted on request" in x for x in adj["warnings"])


def test_no_shoulder_ends_truly_worse_and_the_report_says_so(demo_run, device):
    out, results, _ = demo_run
    report = (out / "report.md").read_text()
    for w in results["wearers"]:
        for side, arm in w["arms"].items():
            true = arm["true_misalignment_mm"]
            # recomputed from the truth the demo wrote: the first trial's true centre and the
            # KCF origins at the settings the report lists
            pose = device.kcf_pose(_si(device,
                arm["first_trial"]["setting_mm"]))[side]
            centre = pose.translation + pose.rotation @ (
                np.array(arm["first_trial"]["true_mean_cor_kcf_mm"]) * 1e-3)
            for stage, setting in (("measured", w["measured_setting_mm"]),
                                   ("recommended", w["adjustment"]["setting_mm"]),
                                   ("final", w["final_adjustment"]["setting_mm"])):
                o = device.kcf_origin(_si(device, setting))[side]
                assert np.linalg.norm(centre - o) * 1e3 == pytest.approx(true[stage], abs=0.01)
            # worse by more than the report's rounding (WORSE_TOL, 0.1 mm)
            worse = true["final"] > true["measured"] + WORSE_TOL * 1e3
            assert arm["truly_worse_after_final"] == worse, (w["subject"], side)
            assert (f"| {side} | {true['centred']:.1f} | {true['measured']:.1f} | "
                    f"{true['recommended']:.1f} | {true['final']:.1f} |") in report
            if worse:  # the report says so, by name
                assert f"{w['subject']} {side}" in report.split("\n")[4]
            elif true["final"] - true["measured"] >= 0.005:  # further off within the rounding:
                # named with how much, in the summary and in the arm's row
                more = true["final"] - true["measured"]
                assert f"{w['subject']} {side} by {more:.2f} mm" in report.split("\n")[4]
                assert f"({more:.2f} mm more)" in report
    if not any(a["truly_worse_after_final"] for w in results["wearers"]
               for a in w["arms"].values()):
        assert "no shoulder ends the session worse than it was measured" in report


def test_every_move_the_demo_asks_for_is_worth_it(demo_run, device):
    # On a moving shoulder a fit is uncertain by about 10 mm along the arm: a side's own scales
    # move only for an expected gain of at least MIN_GAIN and a chance of at least
    # MIN_CONFIDENCE of ending better, under the COR's covariance (with the sizing prior); the
    # rest is declined in words.
    from exodesign.adjust.recommend import MIN_CONFIDENCE, MIN_GAIN
    _, results, _ = demo_run
    assert results["min_confidence"] == MIN_CONFIDENCE
    for w in results["wearers"]:
        for adj in (w["adjustment"], w["final_adjustment"]):
            assert adj["prior"]["sd_mm"] == [5.0, 5.0, 5.0]
            moved = {a.scope for a in device.axes if a.scope != "shared"
                     and adj["change_mm"][a.name] != 0}
            for side in moved:
                gain = (adj["prediction_before"][side]["expected_mm"]
                        - adj["prediction"][side]["expected_mm"])
                assert gain >= MIN_GAIN * 1e3 - 1e-9, (w["subject"], side, gain)
                assert adj["prediction"][side]["p_better"] >= MIN_CONFIDENCE
            for note in adj["declined"]:
                assert ("less than the 1 mm worth a move" in note
                        or "a chance below the 75 % worth a move" in note), note


def test_report_has_a_verdict_column_and_sds_per_axis(demo_run):
    out, results, _ = demo_run
    report = (out / "report.md").read_text()
    assert "| arm | trial | spiral cap | verdict | fitted COR in KCF (x, y, z mm) | " \
           "SD x / y / z (mm) |" in report
    for w in results["wearers"]:
        for side, arm in w["arms"].items():
            t = arm["first_trial"]
            sd = " / ".join(f"{v:.1f}" for v in t["fit"]["cor_sd_mm"])
            assert (f"| {side} | 1 | {t['half_angle_deg']:g}° | **{t['verdict']}** | ") in report
            assert f"| {sd} |" in report
    # the figures' segment mean and the tables' fitted COR: the difference is explained
    assert "their mean (triangle) and the trial's fitted COR (star)" in report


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
        if any(len(a["trials"]) > 2 for a in w["arms"].values()):
            continue  # an unusable first fit: the plan used it combined with its repeat
        setting = _si(device, w["measured_setting_mm"])
        # the sizing prior: the body-measurement model's centres in each KCF, 5 mm SD
        model = model_cors(str(wearers.attrs["ansur_subject"][wearers.ids.tolist().index(
            w["subject"])]))
        poses = device.kcf_pose(setting)
        mean = {s: poses[s].rotation.T @ (model[s] - poses[s].translation) for s in fits}
        adj = recommend(device, fits, setting, prior=CorPrior(0.005, mean))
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


def test_the_demo_never_plans_from_an_unusable_cor(device):
    from exodesign.adjust import Cor
    from exodesign.demo.session import _plan

    good = Cor(np.array([0.012, -0.011, 0.008]), covariance=np.eye(3) * 1e-6,
               label="right COR", verdict="doubtful", verdict_reason="test")
    bad = Cor(np.array([0.0, 0.03, 0.0]), covariance=np.eye(3) * 9e-4, label="left COR",
              verdict="unusable", verdict_reason="SD 30 mm")
    notes: list[str] = []
    centred = device.centred_setting()
    prior = CorPrior(0.005)
    adj = _plan(device, {"right": good, "left": bad}, centred, notes, "final plan", prior)
    assert adj.sides == ("right",) and "left COR is still 'unusable'" in notes[0]
    for a in device.axes:  # the shared height and the left arm's axes are held
        if a.scope != "right":
            assert adj.setting[a.name] == centred[a.name]
    assert adj.setting["width_right"] != centred["width_right"]  # the usable arm is planned
    stay = _plan(device, {"left": bad}, centred, [], "first plan", prior)
    assert stay.setting == centred and stay.recommended in ("none", "on_body")


def test_a_session_records_the_motion_it_is_given(device, tmp_path):
    # bench_demo_sessions.py runs the sessions with spiral-return too: the motion reaches the
    # recorded trials. With a lagging cuff the returning spiral measures the lag (50 ms);
    # the one-way spiral cannot show it and the fit drops the term.
    from exodesign.demo.session import record

    centred = device.centred_setting()
    cor = device.kcf_origin(centred)["right"] + np.array([0.01, -0.005, 0.008])
    fits = {p: record(device, "right", cor, centred, 3, tmp_path / f"{p}.csv", [],
                      errors="cuff-lag", protocol=p).fit
            for p in ("spiral", "spiral-return")}
    assert "lag_dl" in fits["spiral"].calibration_dropped
    assert fits["spiral-return"].calibration["lag_dl"] == pytest.approx(0.05, abs=0.01)
