"""Device logs read through a TOML log map: the packaged DAQ example, units, dropouts, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from exodesign.cli import main
from exodesign.cor import fit_trial
from exodesign.demo.daq_example import DAQ_TRUTH_MM, daq_example_paths, daq_example_texts
from exodesign.exceptions import TrialError
from exodesign.simulate import simulate_trial
from exodesign.trial import TrialWarning
from exodesign.trial.logmap import (
    MAX_DROPPED_FRACTION,
    parse_log,
    parse_log_map,
    sniff_delimiter,
)
from exodesign.trial.sources import read_trial

LOG, MAP = daq_example_paths()


def test_packaged_example_is_what_the_generator_writes(device):
    log_text, map_text = daq_example_texts(device)
    assert LOG.read_text(encoding="utf-8") == log_text
    assert MAP.read_text(encoding="utf-8") == map_text


@pytest.mark.parametrize("side", ["right", "left"])
def test_daq_example_fits_the_simulators_truth(device, side):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TrialWarning)
        trial = read_trial(LOG, side=side, device=device, log_map=MAP, drop_invalid=True)
    dropped = [str(w.message) for w in caught if "dropped" in str(w.message)]
    assert dropped == [f"{LOG}: dropped 1 of 600 rows with an empty or non-numeric cell "
                       f"(first at line {60 if side == 'left' else 236}, column "
                       f"'{'enc_l2' if side == 'left' else 'pot_r'}')"]
    assert trial.n_samples == 599 and trial.time[0] == 0.0
    assert trial.time[1] == pytest.approx(0.01)
    fit = fit_trial(trial, device)
    err = np.linalg.norm(fit.centre * 1e3 - np.array(DAQ_TRUTH_MM[side]))
    sd = np.sqrt(np.trace(fit.covariance)) * 1e3
    assert err < max(4 * sd, 0.5), (err, sd)


@pytest.mark.parametrize("side,line,column", [("right", 236, "pot_r"), ("left", 60, "enc_l2")])
def test_dropout_is_an_error_naming_the_line_by_default(device, side, line, column):
    with pytest.raises(TrialError, match=rf"row {line}, column '{column}': .*--drop-invalid"):
        read_trial(LOG, side=side, device=device, log_map=MAP)


def _map(extra_right: str = "", log_head: str = "") -> str:
    return f"""[log]
{log_head}time = {{ column = "t", unit = "s" }}
[log.right]
phi = {{ column = "a", unit = "rad" }}
theta = {{ column = "b", unit = "deg", scale = 2.0, offset = 1.0 }}
dl = {{ column = "c", unit = "m"{extra_right} }}
"""


def _log(n: int = 40, bad_rows: tuple[int, ...] = (), delimiter: str = ",") -> tuple[str, dict]:
    t = np.arange(n) * 0.01
    a = np.radians(20 + 10 * np.sin(t * 3))
    b_deg = 5 + 8 * np.cos(t * 2)
    c = 0.002 * np.sin(t)
    rows = [f"t{delimiter}a{delimiter}b{delimiter}c"]
    for k in range(n):
        cells = [f"{t[k]:.3f}", f"{a[k]:.9f}", f"{(b_deg[k] - 1.0) / 2.0:.9f}", f"{c[k]:.9f}"]
        if k in bad_rows:
            cells[3] = ""
        rows.append(delimiter.join(cells))
    return "\n".join(rows) + "\n", {"a": a, "b": np.radians(b_deg), "c": c}


def test_scale_offset_and_units_to_si(device):
    text, truth = _log()
    trial = parse_log(text, parse_log_map(_map()), side="right", device=device)
    np.testing.assert_allclose(trial.phi, truth["a"], atol=1e-9)
    np.testing.assert_allclose(trial.theta, truth["b"], atol=1e-8)
    np.testing.assert_allclose(trial.d_l, truth["c"], atol=1e-9)


@pytest.mark.parametrize("unit,factor", [("s", 1.0), ("ms", 1e-3), ("us", 1e-6)])
def test_time_units(device, unit, factor):
    text, _ = _log()
    lm = parse_log_map(_map().replace('unit = "s"', f'unit = "{unit}"'))
    trial = parse_log(text, lm, side="right", device=device)
    assert trial.time[-1] == pytest.approx(0.39 * factor)


def test_delimiter_is_sniffed():
    assert sniff_delimiter("t [ms];enc 1;enc,2") == ";"
    assert sniff_delimiter("a\tb\tc") == "\t"
    assert sniff_delimiter("a,b,c") == ","


def test_tab_log_with_sniffed_delimiter(device):
    text, truth = _log(delimiter="\t")
    trial = parse_log(text, parse_log_map(_map()), side="right", device=device)
    np.testing.assert_allclose(trial.phi, truth["a"], atol=1e-9)


def test_drop_invalid_threshold(device):
    lm = parse_log_map(_map())
    n = 50
    limit = int(MAX_DROPPED_FRACTION * n)
    ok_text, _ = _log(n, bad_rows=tuple(range(3, 3 + limit)))
    with pytest.warns(TrialWarning, match=f"dropped {limit} of {n} rows"):
        trial = parse_log(ok_text, lm, side="right", device=device, drop_invalid=True)
    assert trial.n_samples == n - limit
    bad_text, _ = _log(n, bad_rows=tuple(range(3, 4 + limit)))
    with pytest.raises(TrialError, match=f"{limit + 1} of {n} rows .* refusing"):
        parse_log(bad_text, lm, side="right", device=device, drop_invalid=True)


def test_unknown_columns_are_listed_by_name(device):
    text, _ = _log()
    lm = parse_log_map(_map().replace('"a"', '"enc_a"').replace('"c"', '"pot_c"'))
    with pytest.raises(TrialError, match=r"column\(s\) 'enc_a', 'pot_c' of the map"):
        parse_log(text, lm, side="right", device=device)


@pytest.mark.parametrize("text,match", [
    (_map(extra_right=", gain = 2"), r"line 6, field log\.right\.dl: unknown key\(s\) gain"),
    (_map().replace('unit = "m"', 'unit = "cm"'),
     r"line 6, field log\.right\.dl\.unit: expected one of mm, m, got 'cm'"),
    (_map().replace('scale = 2.0', 'scale = "2"'),
     r"line 5, field log\.right\.theta\.scale: expected a finite number"),
    (_map(log_head='sep = ";"\n'), r"line 2, field log\.sep: unknown key"),
    (_map(log_head='decimal = ";"\n'), r"field log\.decimal"),
    (_map().replace("[log.right]", "[log.rigth]"), r"unknown key\(s\) rigth"),
    ("[log\n", r"not valid TOML"),
    (_map().replace('dl = { column = "c", unit = "m" }\n', ""), r"\[log\.right\] lacks dl"),
    (_map().replace('column = "c"', 'column = "a"'), r"column\(s\) 'a' used for two"),
])
def test_bad_maps_are_one_line_errors(text, match):
    with pytest.raises(TrialError, match=match) as info:
        parse_log_map(text, source="m.toml")
    assert "\n" not in str(info.value) and str(info.value).startswith("m.toml")


def test_duplicate_header_column_is_an_error(device):
    text, _ = _log()
    text = text.replace("t,a,b,c", "t,a,b,a", 1)
    with pytest.raises(TrialError, match=r"row 1: column 'a' appears twice"):
        parse_log(text, parse_log_map(_map().replace('"c"', '"d"')), side="right",
                  device=device)


def test_side_without_table_and_decimal_comma_hint(device):
    text, _ = _log()
    with pytest.raises(TrialError, match=r"no \[log\.left\] table"):
        parse_log(text, parse_log_map(_map()), side="left", device=device)
    comma = text.replace(",", ";").replace(".", ",")
    with pytest.raises(TrialError, match='decimal commas'):
        parse_log(comma, parse_log_map(_map()), side="right", device=device)
    trial = parse_log(comma, parse_log_map(_map(log_head='decimal = ","\n')), side="right",
                      device=device)
    assert trial.n_samples == 40


def test_cli_fit_with_map(capsys):
    code = main(["fit", str(LOG), "--map", str(MAP), "--side", "right"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "row 236" in err
    code = main(["fit", str(LOG), "--map", str(MAP), "--side", "right", "--drop-invalid",
                 "--json"])  # the map says the log is a rigid mock-up's (shoulder = "rigid")
    import json
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["side"] == "right" and out["n_points"] == 599
    assert any("dropped 1 of 600" in w for w in out["warnings"])
    assert np.linalg.norm(np.array(out["cor_mm"]) - DAQ_TRUTH_MM["right"]) < 0.5


def test_cli_map_needs_side_and_drop_invalid_needs_map(capsys, tmp_path, device):
    assert main(["fit", str(LOG), "--map", str(MAP)]) == 2
    assert "--side" in capsys.readouterr().err
    trial = simulate_trial(device, "right", [0.01, 0, 0], n_samples=50)
    from exodesign.trial import write_trial_csv
    path = tmp_path / "t.csv"
    write_trial_csv(trial, path)
    assert main(["fit", str(path), "--drop-invalid"]) == 2
    assert "--drop-invalid applies to device logs" in capsys.readouterr().err


def test_cli_adjust_with_map_both_arms(capsys):
    import json
    code = main(["adjust", "--trial-right", str(LOG), "--trial-left", str(LOG), "--map",
                 str(MAP), "--drop-invalid", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    code = main(["adjust", "--cor-right-mm=" + ",".join(f"{v}" for v in
                                                       out["cors_mm"]["right"][0]),
                 "--cor-left-mm=" + ",".join(f"{v}" for v in out["cors_mm"]["left"][0]),
                 "--json"])
    again = json.loads(capsys.readouterr().out)
    assert code == 0 and again["setting_mm"] == out["setting_mm"]


def test_cli_view_html_of_a_log(tmp_path, capsys):
    out = tmp_path / "scene.html"
    assert main(["view", str(LOG), "--map", str(MAP), "--side", "left", "--drop-invalid",
                 "--html", str(out)]) == 0
    assert "dropped 1 of 600" in capsys.readouterr().err
    assert "daq_log.csv: COR fit, left arm, 599 points" in out.read_text()
    assert main(["view", str(LOG), "--map", str(MAP), "--side", "left", "--html",
                 str(tmp_path / "no.html")]) == 2
    assert not (tmp_path / "no.html").exists()


def test_the_map_states_the_shoulder_and_the_flag_overrides_it(capsys, tmp_path):
    import json

    code = main(["fit", str(LOG), "--map", str(MAP), "--side", "right", "--drop-invalid",
                 "--shoulder", "human", "--json"])
    human = json.loads(capsys.readouterr().out)
    assert code == 0 and human["quality"]["migration_sd_mm"] > 1.0   # the nominal migration
    assert np.linalg.norm(np.array(human["cor_mm"]) - DAQ_TRUTH_MM["right"]) > 5.0
    bad = tmp_path / "bad.toml"
    bad.write_text(MAP.read_text().replace('shoulder = "rigid"', 'shoulder = "robot"'))
    assert main(["fit", str(LOG), "--map", str(bad), "--side", "right"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "log.shoulder" in err and '"human" or "rigid"' in err
