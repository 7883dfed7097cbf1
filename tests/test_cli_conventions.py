"""Conventions every command follows: same flag → same choices and validation, negative values
after vector flags, one error prefix, ``--json`` everywhere."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from exodesign import Device
from exodesign.adjust.recommend import MIN_CONFIDENCE, MIN_DOFF_GAIN
from exodesign.cli import build_parser, cmd_adjust, main
from exodesign.simulate import simulate_trial
from exodesign.trial import write_trial_csv


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _value_flags() -> list[tuple[str, str, argparse.Action]]:
    return [(name, flag, a) for name, sub in _subparsers().items() for a in sub._actions
            for flag in a.option_strings if a.nargs is None and flag.startswith("--")]


# ``mocap --method`` picks a joint-centre method (score, sara, sphere), not a sphere-fit
# estimator: a different concept, with the name the motion-capture command was specified with.
DIFFERENT_CONCEPTS = {("mocap", "--method")}


def test_same_flag_same_choices_and_type_in_every_command() -> None:
    seen: dict[str, tuple[str, tuple | None, object]] = {}
    for name, flag, action in _value_flags():
        if (name, flag) in DIFFERENT_CONCEPTS:
            continue
        choices = None if action.choices is None else tuple(action.choices)
        if flag in seen:
            first, choices0, type0 = seen[flag]
            assert choices == choices0, f"{flag}: {name} {choices} vs {first} {choices0}"
            assert action.type is type0, f"{flag}: {name} and {first} validate differently"
        else:
            seen[flag] = (name, choices, action.type)
    # The flags this checks are really shared (else the test would be vacuous).
    shared = {f for f in seen if sum(1 for _, g, _ in _value_flags() if g == f) > 1}
    assert {"--side", "--method", "--protocol", "--errors", "--n-samples", "--seed",
            "--cor-mm", "--setting-mm", "--device", "--l-init-mm"} <= shared


def test_fit_method_of_adjust_has_the_estimators_as_choices() -> None:
    subs = _subparsers()
    method = next(a for a in subs["fit"]._actions if "--method" in a.option_strings)
    fit_method = next(a for a in subs["adjust"]._actions if "--fit-method" in a.option_strings)
    from exodesign.cor import METHODS

    assert tuple(method.choices) == tuple(fit_method.choices) == tuple(METHODS)


def test_no_numeric_flag_is_parsed_by_bare_float_or_int() -> None:
    # Bare float()/int() accept nan, inf and negative lengths; every number goes through
    # exodesign.cli._common.number (or a parser built on it).
    bad = [(name, flag) for name, flag, a in _value_flags() if a.type in (float, int)]
    assert bad == []


@pytest.mark.parametrize("argv", [["bounds", "--cor-mm", "10,0,0", "--n-samples", "nan"],
                                  ["view", "x.csv", "--port", "1.5"],
                                  ["view", "x.csv", "--l-init-mm", "inf"],
                                  ["simulate", "--rate-hz", "-3"]])
def test_bad_numbers_are_one_line_errors(capsys: pytest.CaptureFixture[str],
                                         argv: list[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "expected" in err, err


def test_error_prefix_is_said_once(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    # flag errors name the command; output-policy errors name the flag and the path
    for argv, start in ((["simulate", "--side", "right"], "exodesign: error: simulate: "),
                        (["simulate", "--n-samples", "2"], "exodesign: error: simulate: "),
                        (["simulate", "--cor-mm=1,2,3", "--side", "right", "--out",
                          str(tmp_path)], f"exodesign: error: --out {tmp_path}: ")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(start), err
        assert err.count("exodesign") == 1 and err.count("error:") == 1, err


def test_negative_vector_after_a_space(capsys: pytest.CaptureFixture[str]) -> None:
    outs = []
    for argv in (["--cor-mm", "-5,0,0"], ["--cor-mm=-5,0,0"]):
        assert main(["adjust", *argv, "--side", "right", "--json"]) == 0
        outs.append(json.loads(capsys.readouterr().out))
    assert outs[0] == outs[1]
    assert outs[0]["cors_mm"]["right"] == [[-5.0, 0.0, 0.0]]


def test_negative_values_after_other_flags(capsys: pytest.CaptureFixture[str],
                                           tmp_path: Path) -> None:
    assert main(["bounds", "--cor-mm", "-10,-2.5,-.5", "--json"]) == 0
    assert "rms_mm" in json.loads(capsys.readouterr().out)
    # A negative number is handed to the flag's own check, not taken for a flag.
    assert main(["simulate", "--n-samples", "-3"]) == 2
    assert "expected an integer >= 5, got '-3'" in capsys.readouterr().err
    # A store-true flag never swallows what follows.
    assert main(["adjust", "--continuous", "-5,0,0"]) == 2
    capsys.readouterr()


def test_min_doff_gain_help_default_is_the_librarys() -> None:
    assert cmd_adjust._MIN_DOFF_GAIN_MM == pytest.approx(MIN_DOFF_GAIN * 1e3)
    assert cmd_adjust._MIN_CONFIDENCE == pytest.approx(MIN_CONFIDENCE)


def test_every_command_takes_json() -> None:
    missing = [name for name, sub in _subparsers().items()
               if not any("--json" in a.option_strings for a in sub._actions)]
    assert missing == []


def test_view_json(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                   device: Device) -> None:
    trial = simulate_trial(device, "left", np.array([10.0, -5.0, 8.0]) * 1e-3, seed=1,
                           n_samples=200)
    csv = write_trial_csv(trial, tmp_path / "t.csv")
    html = tmp_path / "scene.html"
    assert main(["view", str(csv), "--html", str(html), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["html"] == str(html) and html.is_file()
    assert out["side"] == "left" and out["kind"] == "trial"
    assert out["fit"]["cor_mm"] == pytest.approx([10.0, -5.0, 8.0], abs=3.0)
    assert set(out["recommended_setting_mm"]) == set(device.axis_names)


def test_adjust_trial_keeps_its_recorded_setting(capsys: pytest.CaptureFixture[str],
                                                 tmp_path: Path, device: Device) -> None:
    trial = simulate_trial(device, "right", np.array([12.0, -20.0, 30.0]) * 1e-3, seed=2,
                           n_samples=300, setting={"width_right": 0.01})
    csv = write_trial_csv(trial, tmp_path / "t.csv")
    assert main(["adjust", "--trial", str(csv), "--setting-mm", "width_right=0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "differs from the one right COR" in err and str(csv) in err
    assert main(["adjust", "--trial", str(csv), "--setting-mm", "width_right=10", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["setting_mm"]


def test_a_closed_stdout_is_not_an_internal_error(monkeypatch, capsys) -> None:
    # ``exodesign ... | head``: the reader leaves; the command ends quietly (status 141)
    import io
    import sys

    class Closed(io.StringIO):
        def write(self, text: str) -> int:
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self) -> int:
            raise ValueError("no file descriptor")

    monkeypatch.setattr(sys, "stdout", Closed())
    assert main(["simulate", "--list"]) == 141
    assert capsys.readouterr().err == ""
