"""``exodesign study``: JSON contract, ANSUR mode, export round trip, figures, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from exodesign import Device
from exodesign.cli import main
from exodesign.population import ansur_population, read_population_csv, write_population_csv
from exodesign.redesign import Accommodator


@pytest.fixture(scope="module")
def pop_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("pop") / "pop.csv"
    write_population_csv(ansur_population(n=250, seed=7), path)
    return path


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_json_contract_and_quiet_stderr(capsys: pytest.CaptureFixture[str],
                                        pop_file: Path) -> None:
    code, out, err = run(capsys, "study", str(pop_file), "--json")
    assert code == 0 and err == ""
    s = json.loads(out)
    for key in ("accommodated_fraction", "ranges_mm", "accommodated_fraction_redesign",
                "added_travel_mm", "stops", "by_sex", "added_mm", "current_ranges_mm"):
        assert key in s
    assert s["tolerance_mm"] == 10.0 and s["target"] == 0.95
    acc = Accommodator(Device.default(), read_population_csv(pop_file), 0.010)
    assert s["accommodated_fraction"] == pytest.approx(acc.fraction())
    assert s["accommodated_fraction_redesign"] >= 0.95
    assert set(s["ranges_mm"]) == set(Device.default().axis_names)
    assert all(len(v) == 2 and v[0] <= v[1] for v in s["ranges_mm"].values())
    assert s["added_travel_mm"] == pytest.approx(sum(a + b for a, b in s["added_mm"].values()))
    assert set(s["by_sex"]) == {"female", "male"}
    assert s["stops"]["height"]["upper"]["n_stopped"] >= 0
    assert s["redesign"]["optimal"] is True


def test_ansur_mode_and_flags(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "study", "--ansur", "--n", "300", "--seed", "3",
                         "--tolerance-mm", "15", "--target", "0.9", "--symmetric",
                         "--axis-weight", "height=2", "--json")
    assert code == 0 and err == ""
    s = json.loads(out)
    assert s["population"]["n_subjects"] == 300 and "ANSUR II" in s["population"]["source"]
    assert s["tolerance_mm"] == 15.0 and s["accommodated_fraction_redesign"] >= 0.9
    assert s["redesign"]["symmetric"] and s["redesign"]["axis_weights"]["height"] == 2.0
    assert s["added_mm"]["width_right"] == s["added_mm"]["width_left"]
    code, out, _ = run(capsys, "study", "--ansur", "--sex", "female", "--n", "100", "--json")
    assert code == 0 and set(json.loads(out)["by_sex"]) == {"female"}


def test_export_round_trip_through_the_cli(capsys: pytest.CaptureFixture[str], pop_file: Path,
                                           tmp_path: Path) -> None:
    code, out, _ = run(capsys, "study", str(pop_file), "--json", "--export", str(tmp_path),
                       "--export-name", "lucy-wide")
    assert code == 0
    first = json.loads(out)
    spec = Path(first["export"]["spec"])
    assert spec == tmp_path / "lucy-wide.toml" and spec.is_file()
    code, out, _ = run(capsys, "study", str(pop_file), "--device", str(spec), "--json")
    again = json.loads(out)
    assert again["accommodated_fraction"] == first["accommodated_fraction_redesign"]
    assert again["current_ranges_mm"] == first["ranges_mm"]
    assert again["added_travel_mm"] == 0.0


def test_text_report_figures_and_progress(capsys: pytest.CaptureFixture[str],
                                          tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                          ) -> None:
    monkeypatch.setattr("sys.stderr.isatty", lambda: True)     # as on a terminal
    code, out, err = run(capsys, "study", "--ansur", "--n", "120", "--target", "0.9",
                         "--figures", str(tmp_path / "figs"),
                         "--save-population", str(tmp_path / "p.csv"))
    assert code == 0
    assert "current ranges:" in out and "redesign for 90 %" in out
    assert "\r" in err and "100%|" in err and "done" not in out   # the bar (tqdm): stderr only
    names = sorted(p.name for p in (tmp_path / "figs").iterdir())
    assert names == ["accommodation_curves.png", "cor_cloud.png", "pareto_front.png"]
    assert read_population_csv(tmp_path / "p.csv").n_subjects == 120


BAD_FILES = [
    ("subject,side,x_mm,y_mm,z_mm\np,right,1,oops,3\n", ["row 2", "column 'y_mm'", "oops"]),
    ("subject,side,x_mm,y_mm,z_mm\np,middle,1,2,3\n", ["row 2", "column 'side'"]),
    ("subject,side,x_mm,y_mm\n", ["missing column(s) z_mm"]),
    ("", ["no header row"]),
]


@pytest.mark.parametrize(("text", "parts"), BAD_FILES)
def test_bad_population_files_exit_2_with_one_line(capsys: pytest.CaptureFixture[str],
                                                   tmp_path: Path, text: str,
                                                   parts: list[str]) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    code, out, err = run(capsys, "study", str(path), "--json")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and str(path) in err
    for part in parts:
        assert part in err


@pytest.mark.parametrize(("argv", "part"), [
    (["study", "/nonexistent/pop.csv"], "cannot read population file"),
    (["study"], "give a population FILE, or --ansur"),
    (["study", "x.csv", "--ansur"], "either FILE or --ansur"),
    (["study", "--ansur", "--target", "1.5"], "expected a fraction in (0, 1]"),
    (["study", "--ansur", "--tolerance-mm", "0"], "expected a positive length in mm"),
    (["study", "x.csv", "--n", "10"], "--n only apply with --ansur"),
    (["study", "--ansur", "--n", "50", "--axis-weight", "tilt=2"], "unknown axis 'tilt'"),
    (["study", "--ansur", "--n", "50", "--axis-weight", "height=-1"], "NAME=WEIGHT"),
])
def test_bad_arguments_exit_2_with_one_line(capsys: pytest.CaptureFixture[str],
                                            argv: list[str], part: str) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and part in err and "Traceback" not in err


def test_file_with_sex_column_filters(capsys: pytest.CaptureFixture[str],
                                      pop_file: Path) -> None:
    code, out, _ = run(capsys, "study", str(pop_file), "--sex", "male", "--json")
    s = json.loads(out)
    n_male = int(np.sum(read_population_csv(pop_file).subjects.attrs["sex"] == "male"))
    assert code == 0 and s["population"]["n_subjects"] == n_male
