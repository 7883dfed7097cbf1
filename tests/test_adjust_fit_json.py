"""The hand-off ``fit --json`` → ``adjust --fit*``: COR and covariance carried, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from exodesign.adjust.fit_json import parse_fit_json, read_fit_json
from exodesign.cli import main
from exodesign.exceptions import AdjustmentError
from exodesign.simulate import simulate_trial
from exodesign.trial import write_trial_csv


@pytest.fixture(scope="module")
def fits(tmp_path_factory, device):
    folder = tmp_path_factory.mktemp("fits")
    out = {}
    for side, cor, seed in (("right", (12, -6, 9), 1), ("left", (-5, 8, 14), 2)):
        trial = simulate_trial(device, side, np.array(cor) * 1e-3, seed=seed, n_samples=300)
        csv = folder / f"{side}.csv"
        write_trial_csv(trial, csv)
        out[side] = csv
    return out


def _run(capsys, argv):
    code = main([*argv, "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def _save_fit(capsys, csv, path):
    fit = _run(capsys, ["fit", str(csv)])
    path.write_text(json.dumps(fit))
    return fit


def test_fit_json_carries_cor_and_covariance(tmp_path, fits, capsys):
    fit = _save_fit(capsys, fits["right"], tmp_path / "f.json")
    saved = read_fit_json(tmp_path / "f.json")
    np.testing.assert_allclose(saved.cor.position * 1e3, fit["cor_mm"], atol=1e-9)
    np.testing.assert_allclose(saved.cor.covariance * 1e6, fit["cor_cov_mm2"], atol=1e-9)
    assert saved.side == "right" and saved.setting_mm is not None


def test_nominal_plan_equals_cor_flags(tmp_path, fits, capsys):
    fr = _save_fit(capsys, fits["right"], tmp_path / "r.json")
    fl = _save_fit(capsys, fits["left"], tmp_path / "l.json")
    handed = _run(capsys, ["adjust", "--fit-right", str(tmp_path / "r.json"),
                           "--fit-left", str(tmp_path / "l.json")])
    direct = _run(capsys, ["adjust", "--cor-right-mm=" + ",".join(map(str, fr["cor_mm"])),
                           "--cor-left-mm=" + ",".join(map(str, fl["cor_mm"]))])
    for key in ("setting_mm", "change_mm", "residual_mm", "instructions"):
        assert handed[key] == direct[key], key
    single = _run(capsys, ["adjust", "--fit", str(tmp_path / "r.json"), "--side", "right"])
    one = _run(capsys, ["adjust", "--cor-mm=" + ",".join(map(str, fr["cor_mm"])),
                        "--side", "right"])
    assert single["setting_mm"] == one["setting_mm"]
    assert single["residual_mm"] == one["residual_mm"]


def test_robust_plan_from_saved_fit_equals_plan_from_trial(tmp_path, fits, capsys):
    _save_fit(capsys, fits["right"], tmp_path / "r.json")
    _save_fit(capsys, fits["left"], tmp_path / "l.json")
    for mode in ("expected", "robust"):
        handed = _run(capsys, ["adjust", "--fit-right", str(tmp_path / "r.json"),
                               "--fit-left", str(tmp_path / "l.json"), "--uncertainty", mode])
        trial = _run(capsys, ["adjust", "--trial-right", str(fits["right"]),
                              "--trial-left", str(fits["left"]), "--uncertainty", mode])
        assert handed["setting_mm"] == trial["setting_mm"]
        assert handed["residual_mm"] == pytest.approx(trial["residual_mm"], abs=1e-6)


def test_covariance_changes_the_expected_residual(tmp_path, fits, capsys):
    fit = _save_fit(capsys, fits["right"], tmp_path / "r.json")
    big = dict(fit, cor_cov_mm2=[[v * 400.0 for v in row] for row in fit["cor_cov_mm2"]])
    (tmp_path / "big.json").write_text(json.dumps(big))
    base = _run(capsys, ["adjust", "--fit", str(tmp_path / "r.json"), "--uncertainty",
                         "expected"])
    wide = _run(capsys, ["adjust", "--fit", str(tmp_path / "big.json"), "--uncertainty",
                         "expected"])
    # Jensen: |e| <= E|e - d| <= sqrt(|e|² + tr C); the 400x covariance must show.
    tr = np.trace(np.array(fit["cor_cov_mm2"]))
    for out, scale in ((base, 1.0), (wide, 400.0)):
        full = out["full"]
        assert full["residual_mm"] - 1e-9 <= full["expected_mm"]
        assert full["expected_mm"] ** 2 <= full["residual_mm"] ** 2 + scale * tr + 1e-6
    assert wide["full"]["expected_mm"] > base["full"]["expected_mm"] + 0.1


@pytest.mark.parametrize("text,match", [
    ('{"cor_mm": [1, 2', r"line 1: not valid JSON"),
    ("[1, 2, 3]", r"expected a JSON object"),
    ('{"cor_mm": [1, 2, 3]}', r"no 'cor_cov_mm2'"),
    ('{"cor_mm": [1, 2], "cor_cov_mm2": []}', r"field 'cor_mm': expected a list of 3"),
    ('{"cor_mm": [1, "a", 3], "cor_cov_mm2": [[1,0,0],[0,1,0],[0,0,1]]}',
     r"field 'cor_mm\[1\]'"),
    ('{"cor_mm": [1, null, 3], "cor_cov_mm2": [[1,0,0],[0,1,0],[0,0,1]], '
     '"observable": ["x", "y", "z"]}', r"null but listed as observable"),
    ('{"cor_mm": [1, 2, 3], "cor_cov_mm2": [[1,0,0],[0,1,0],[0,0,1]], "side": "up"}',
     r"field 'side'"),
])
def test_bad_fit_files_are_one_line_errors(text, match):
    with pytest.raises(AdjustmentError, match=match) as info:
        parse_fit_json(text, source="f.json")
    assert "\n" not in str(info.value)


def test_cli_fit_file_errors(tmp_path, fits, capsys):
    _save_fit(capsys, fits["right"], tmp_path / "r.json")
    assert main(["adjust", "--fit", str(tmp_path / "r.json"), "--side", "left"]) == 2
    assert "right arm, not the left" in capsys.readouterr().err
    assert main(["adjust", "--fit", str(tmp_path / "r.json"), "--cor-mm=1,2,3",
                 "--side", "right"]) == 2
    assert "alternatives" in capsys.readouterr().err
    (tmp_path / "x.json").write_text('{"cor_mm": [1, 2, 3], "cor_cov_mm2": '
                                     '[[1,0,0],[0,1,0],[0,0,1]]}')
    assert main(["adjust", "--fit", str(tmp_path / "x.json")]) == 2
    assert "give --side" in capsys.readouterr().err
    assert main(["adjust", "--fit", str(tmp_path / "missing.json"), "--side", "right"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_unobservable_component_is_carried_as_unknown(tmp_path, device, capsys):
    trial = simulate_trial(device, "right", np.array([10.0, 5.0, -4.0]) * 1e-3,
                           protocol="planar", seed=1, n_samples=300)
    write_trial_csv(trial, tmp_path / "p.csv")
    fit = _save_fit(capsys, tmp_path / "p.csv", tmp_path / "p.json")
    assert fit["cor_mm"][2] is None and fit["observable"] == ["x", "y"]
    assert main(["adjust", "--fit", str(tmp_path / "p.json")]) == 2
    assert "not observable along z" in capsys.readouterr().err
    held = _run(capsys, ["adjust", "--fit", str(tmp_path / "p.json"), "--hold-unobservable"])
    direct = _run(capsys, ["adjust", "--trial", str(tmp_path / "p.csv"), "--hold-unobservable"])
    assert held["setting_mm"] == direct["setting_mm"]
    assert held["residual_mm"] == direct["residual_mm"]


@pytest.mark.parametrize(("setting", "why"), [({"heigth": 0.0}, "unknown adjustment axis"),
                                              ({"height": 500.0}, "outside its range")])
def test_a_bad_saved_setting_is_bad_input(tmp_path, fits, capsys, setting, why):
    fit = _save_fit(capsys, fits["right"], tmp_path / "f.json")
    fit["setting_mm"] = setting
    (tmp_path / "f.json").write_text(json.dumps(fit))
    assert main(["adjust", "--fit", str(tmp_path / "f.json"), "--json"]) == 2
    err = capsys.readouterr().err
    assert "field 'setting_mm'" in err and why in err and err.count("\n") == 1


def test_an_internal_error_while_reading_a_saved_setting_is_not_bad_input(
        tmp_path, fits, capsys, monkeypatch):
    from exodesign.device import Device

    _save_fit(capsys, fits["right"], tmp_path / "f.json")

    def broken(self, setting=None):
        raise ZeroDivisionError("a bug, not the file's fault")

    monkeypatch.setattr(Device, "check_setting", broken)
    assert main(["adjust", "--fit", str(tmp_path / "f.json"), "--json"]) == 1  # not 2
    err = capsys.readouterr().err
    assert "internal error: ZeroDivisionError" in err and "setting_mm" not in err
