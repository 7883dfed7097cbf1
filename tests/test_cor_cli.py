import json
from pathlib import Path

import numpy as np
import pytest

from exodesign.cli import main

GOOD = ("# side: \"right\"\ntime_s,phi_deg,theta_deg,dl_mm\n"
        + "".join(f"{0.01 * i:.2f},{5 * i},{3 * i},{0.1 * i}\n" for i in range(8)))


def _run(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_fit_trial_json_has_contract_keys(tmp_path: Path, capsys):
    f = tmp_path / "t.csv"
    assert main(["simulate", "--cor-mm=10,-5,8", "--side", "left", "--protocol", "spiral",
                 "--errors", "none", "--seed", "1", "--out", str(f), "--n-samples", "300"]) == 0
    capsys.readouterr()
    code, out, _ = _run(capsys, ["fit", str(f), "--side", "left", "--json"])
    assert code == 0
    js = json.loads(out)
    for key in ("cor_mm", "radius_mm", "cor_cov_mm2", "misalignment_mm", "n_points", "method",
                "warnings", "observable"):
        assert key in js
    assert js["method"] == "ml" and js["n_points"] == 300
    assert js["cor_mm"] == pytest.approx([10.0, -5.0, 8.0], abs=1e-6)


def test_fit_points_json(tmp_path: Path, capsys):
    f = tmp_path / "p.csv"
    f.write_text("x_mm,y_mm,z_mm\n100,0,0\n0,100,0\n0,0,100\n-100,0,0\n0,-100,0\n0,0,-100\n")
    code, out, _ = _run(capsys, ["fit", str(f), "--json", "--method", "kasa"])
    js = json.loads(out)
    assert code == 0 and js["cor_mm"] == pytest.approx([0, 0, 0], abs=1e-9)
    assert "misalignment_mm" not in js


@pytest.mark.parametrize(("content", "args", "words"), [
    (None, [], "cannot read"),
    ("", [], "empty file"),
    ("a,b,c\n1,2,3\n", [], "neither"),
    (GOOD.replace("0.03,15", "0.03,x"), [], "not a number"),
    (GOOD.replace("0.03,", "0.01,"), [], "does not increase"),
    (GOOD.replace("0.03,15", "0.03,170"), [], "outside"),
    (GOOD.replace('# side: "right"\n', ""), [], "side"),
    (GOOD, ["--method", "bogus"], "invalid choice"),
    (GOOD, ["--l-init-mm", "-3"], "positive"),
    ("x_mm,y_mm,z_mm\n1,2,3\n", [], "too few points"),
    ("x_mm,y_mm,z_mm\n0,0,1\n0,0,2\n0,0,3\n0,0,4\n", [], "line"),
])
def test_bad_input_exit_2_one_line(tmp_path: Path, capsys, content, args, words):
    f = tmp_path / "in.csv"
    if content is not None:
        f.write_text(content)
    code, out, err = _run(capsys, ["fit", str(f), *args])
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and words in err


def test_bounds_command(capsys):
    code, out, _ = _run(capsys, ["bounds", "--cor-mm=8,-6,12", "--protocol", "cap",
                                 "--n-samples", "500", "--json"])
    js = json.loads(out)
    assert code == 0 and js["observable"] == ["x", "y", "z"] and 0.05 < js["rms_mm"] < 0.5
    code, out, err = _run(capsys, ["bounds", "--cor-mm=8,-6", "--protocol", "cap"])
    assert code == 2 and err.count("\n") == 1
    code, _, err = _run(capsys, ["bounds", "--cor-mm=1,2,3", "--protocol", "nope"])
    assert code == 2 and "nope" in err


def _field_trial(tmp_path: Path, capsys, name: str, seed: int, cor: str = "10,5,-8",
                 errors: str = "field") -> Path:
    f = tmp_path / name
    assert main(["simulate", f"--cor-mm={cor}", "--side", "right", "--errors", errors,
                 "--seed", str(seed), "--out", str(f), "--n-samples", "800"]) == 0
    capsys.readouterr()
    return f


def test_fit_reports_quality_and_both_covariances(tmp_path: Path, capsys):
    f = _field_trial(tmp_path, capsys, "t.csv", 3)
    code, out, _ = _run(capsys, ["fit", str(f), "--json"])
    js = json.loads(out)
    assert code == 0
    word = js["quality"]["verdict"]
    assert word in ("good", "doubtful") and js["quality"]["reason"]
    # a worn device's moving shoulder: the reason names the migration's share of the SD
    assert "the shoulder's migration cannot be told from its centre" in js["quality"]["reason"]
    assert js["quality"]["effective_samples"] < 100
    assert js["cor_cov_fisher_mm2"][2][2] < js["cor_cov_mm2"][2][2]
    code, out, _ = _run(capsys, ["fit", str(f)])
    assert code == 0 and f"fit quality: {word}" in out


def test_fit_zero_tolerance_widens_the_covariance(tmp_path: Path, capsys):
    f = _field_trial(tmp_path, capsys, "t.csv", 3)
    assert "# zero_sd_deg: 1.0\n" in f.read_text()   # field draws its zeros with a 1° SD
    base = json.loads(_run(capsys, ["fit", str(f), "--json", "--zero-sd-deg", "0"])[1])
    stated = json.loads(_run(capsys, ["fit", str(f), "--json"])[1])
    wide = json.loads(_run(capsys, ["fit", str(f), "--json", "--zero-sd-deg", "2"])[1])
    assert wide["cor_mm"] == base["cor_mm"] == stated["cor_mm"]
    assert base["cor_cov_mm2"][0][0] < stated["cor_cov_mm2"][0][0] < wide["cor_cov_mm2"][0][0]
    assert (base["quality"]["zero_sd_deg"], stated["quality"]["zero_sd_deg"],
            wide["quality"]["zero_sd_deg"]) == (0.0, 1.0, 2.0)
    assert base["quality"]["tolerance_sd_mm"] == 0.0 < stated["quality"]["tolerance_sd_mm"]
    # The tolerance is not the residuals' doing: the verdict's inflation leaves it out.
    assert stated["quality"]["sd_inflation"] == pytest.approx(base["quality"]["sd_inflation"])
    text = _run(capsys, ["fit", str(f)])[1]
    assert "tolerances in the covariance: sensor zeros 1° (alone √trace" in text
    assert "tolerances" not in _run(capsys, ["fit", str(f), "--zero-sd-deg", "0"])[1]
    code, _, err = _run(capsys, ["fit", str(f), "--zero-sd-deg", "-1"])
    assert code == 2 and err.count("\n") == 1 and "--zero-sd-deg" in err


def test_fit_lag_tolerance_widens_the_covariance_and_is_refused_for_points(tmp_path: Path,
                                                                          capsys):
    f = _field_trial(tmp_path, capsys, "t.csv", 3)
    # Fitted as a rigid shoulder: on a human one the prior check of the migration counts the
    # tolerance among what could explain the trial's departure from the nominal, and its
    # widening can fall by more than the tolerance adds (docs/cor.md, "A shoulder that moves").
    rigid = ["--shoulder", "rigid"]
    base = json.loads(_run(capsys, ["fit", str(f), "--json", *rigid])[1])
    # Taken as a first-order lag, the tolerance only widens: the lag term is exact for it.
    first = ["--lag-form", "first-order"]
    wide = json.loads(_run(capsys, ["fit", str(f), "--json", *rigid, *first,
                                    "--lag-sd-ms", "50"])[1])
    assert wide["cor_mm"] == base["cor_mm"]
    assert np.trace(wide["cor_cov_mm2"]) > np.trace(base["cor_cov_mm2"])
    assert wide["quality"]["lag_sd_ms"] == 50.0 and base["quality"]["lag_sd_ms"] == 0.0
    assert wide["quality"]["lag_form"] == "first-order"
    assert wide["quality"]["lag_curvature_ms2"] == 0.0
    # By default (either form) the readings are corrected by half a 50 ms delay's
    # second-order part (E λ² / 2 = 1250 ms²), which moves the COR by less than the
    # tolerance's own SD, and the covariance holds the other half.
    either = json.loads(_run(capsys, ["fit", str(f), "--json", *rigid, "--lag-sd-ms", "50"])[1])
    assert either["quality"]["lag_form"] == "either"
    assert either["quality"]["lag_curvature_ms2"] == pytest.approx(1250.0)
    moved = np.linalg.norm(np.subtract(either["cor_mm"], wide["cor_mm"]))
    assert 0.0 < moved < wide["quality"]["tolerance_sd_mm"]
    assert np.trace(either["cor_cov_mm2"]) > np.trace(wide["cor_cov_mm2"])
    text = _run(capsys, ["fit", str(f), *rigid, "--lag-sd-ms", "50"])[1]
    assert "slide lag taken as a first-order lag or a delay: the slide readings corrected " \
        "by its second-order part (1250 ms²)" in text
    code, _, err = _run(capsys, ["fit", str(f), "--lag-form", "skew"])
    assert code == 2 and err.count("\n") == 1 and "--lag-form" in err
    human = json.loads(_run(capsys, ["fit", str(f), "--json", "--lag-sd-ms", "50"])[1])
    assert human["quality"]["lag_sd_ms"] == 50.0 and human["quality"]["tolerance_sd_mm"] > 0
    pts = tmp_path / "p.csv"
    pts.write_text("x_mm,y_mm,z_mm\n100,0,0\n0,100,0\n0,0,100\n-100,0,0\n0,-100,0\n",
                   encoding="utf-8")
    code, _, err = _run(capsys, ["fit", str(pts), "--lag-sd-ms", "50"])
    assert code == 2 and err.count("\n") == 1 and "--lag-sd-ms" in err
    code, _, err = _run(capsys, ["fit", str(f), "--lag-sd-ms", "-5"])
    assert code == 2 and err.count("\n") == 1 and "--lag-sd-ms" in err


def test_fit_repeat_combines_trials_and_plot_writes_a_png(tmp_path: Path, capsys):
    # One wearer twice: field-linear's shoulder is the same in every trial (field draws a new
    # person's rhythm per seed, and two people's centres rightly do not combine into one).
    a = _field_trial(tmp_path, capsys, "a.csv", 3, errors="field-linear")
    b = _field_trial(tmp_path, capsys, "b.csv", 4, errors="field-linear")
    png = tmp_path / "q.png"
    code, out, _ = _run(capsys, ["fit", str(a), "--repeat", str(b), "--plot", str(png),
                                 "--json"])
    js = json.loads(out)
    assert code == 0 and js["method"] == "combined" and len(js["trials"]) == 2
    assert js["n_points"] == 1600
    singles = [t["cor_cov_mm2"][0][0] for t in js["trials"]]
    assert js["cor_cov_mm2"][0][0] < min(singles)
    assert png.read_bytes()[:4] == b"\x89PNG"
    # the figure is an output: an existing one is kept unless --force
    code, _, err = _run(capsys, ["fit", str(a), "--plot", str(png)])
    assert code == 2 and "--force" in err
    pts = tmp_path / "p.csv"
    pts.write_text("x_mm,y_mm,z_mm\n100,0,0\n0,100,0\n0,0,100\n-100,0,0\n0,-100,0\n")
    code, _, err = _run(capsys, ["fit", str(a), "--repeat", str(pts)])
    assert code == 2 and "cannot be combined" in err


def test_fit_leaves_out_a_slipped_block_unless_asked_to_keep_all(tmp_path: Path, capsys):
    f = tmp_path / "slip.csv"
    assert main(["simulate", "--cor-mm=10,5,-8", "--side", "right", "--errors", "cuff-slip",
                 "--seed", "4", "--out", str(f), "--n-samples", "2000"]) == 0
    capsys.readouterr()
    cut = json.loads(_run(capsys, ["fit", str(f), "--json"])[1])
    whole = json.loads(_run(capsys, ["fit", str(f), "--json", "--keep-all-blocks"])[1])
    assert cut["quality"]["rejected_spans_s"] and not whole["quality"]["rejected_spans_s"]
    assert cut["n_points"] < whole["n_points"] == 2000
    assert any("left out" in w for w in cut["warnings"])
    pts = tmp_path / "p.csv"
    pts.write_text("x_mm,y_mm,z_mm\n100,0,0\n0,100,0\n0,0,100\n-100,0,0\n0,-100,0\n",
                   encoding="utf-8")
    code, _, err = _run(capsys, ["fit", str(pts), "--keep-all-blocks"])
    assert code == 2 and err.count("\n") == 1 and "--keep-all-blocks" in err


def test_bounds_plans_with_the_error_model_not_only_white_noise(capsys):
    from exodesign.cli import main

    assert main(["bounds", "--cor-mm=12,-5,20", "--errors", "correlated", "--n-samples",
                 "800", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    planned = out["planned"]
    # Time-correlated errors: what the fit reports is far above the white-noise bound, and
    # the planned figure is what the simulated fits report, within a factor of 2 of their error.
    assert planned["rms_mm"] > 5 * out["rms_mm"]
    assert 0.5 < planned["rms_mm"] / planned["error_rms_mm"] < 4.0
    assert sum(planned["verdicts"].values()) == planned["n_trials"] == 8
