import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exodesign import Device
from exodesign.exceptions import TrialError
from exodesign.trial import (
    Trial,
    TrialWarning,
    parse_points_csv,
    parse_trial_csv,
    read_points_csv,
    read_trial_csv,
    trial_csv_text,
)

DEVICE = Device.default()
GOOD = ("# side: \"right\"\ntime_s,phi_deg,theta_deg,dl_mm\n"
        + "".join(f"{0.01 * i:.2f},{5 * i},{3 * i},{0.1 * i}\n" for i in range(8)))


def _trial(n=8):
    return Trial(side="left", time=np.arange(n) * 0.01, phi=np.radians(np.arange(n) * 4.0),
                 theta=np.radians(np.arange(n) * 2.0), d_l=np.arange(n) * 1e-4, l_init=0.19,
                 truth={"cor_kcf_mm": [1.0, 2.0, 3.0]})


def test_round_trip_keeps_readings_and_metadata(tmp_path: Path):
    t = _trial()
    path = tmp_path / "t.csv"
    path.write_text(trial_csv_text(t))
    back = read_trial_csv(path, device=DEVICE)
    assert back.side == "left" and back.l_init == pytest.approx(0.19)
    np.testing.assert_allclose(back.readings, t.readings, atol=1e-11)
    assert back.truth["cor_kcf_mm"] == [1.0, 2.0, 3.0]
    assert back.zero_sd is None


def test_zero_tolerance_round_trips_and_is_checked(tmp_path: Path):
    t = dataclasses.replace(_trial(), zero_sd=np.radians(0.5))
    text = trial_csv_text(t)
    assert "# zero_sd_deg: 0.5\n" in text
    assert parse_trial_csv(text, device=DEVICE).zero_sd == pytest.approx(np.radians(0.5),
                                                                         rel=1e-12)
    for bad in (-0.1, np.radians(11.0), float("nan"), True):
        with pytest.raises(TrialError, match="zero_sd"):
            dataclasses.replace(_trial(), zero_sd=bad)


def test_shoulder_statement_round_trips_and_is_checked():
    for shoulder in ("human", "rigid"):
        text = trial_csv_text(dataclasses.replace(_trial(), shoulder=shoulder))
        assert f'# shoulder: "{shoulder}"\n' in text
        assert parse_trial_csv(text, device=DEVICE).shoulder == shoulder
    assert parse_trial_csv(trial_csv_text(_trial()), device=DEVICE).shoulder is None
    with pytest.raises(TrialError, match="shoulder must be one of human, rigid"):
        dataclasses.replace(_trial(), shoulder="robot")


def test_columns_in_any_order_and_extra_columns_ignored():
    text = "dl_mm,extra,time_s,theta_deg,phi_deg\n" + "".join(
        f"{0.1 * i},x,{i},{2 * i},{3 * i}\n" for i in range(6))
    t = parse_trial_csv(text, side="right", device=DEVICE)
    np.testing.assert_allclose(np.degrees(t.phi), 3.0 * np.arange(6))
    np.testing.assert_allclose(t.d_l, 1e-4 * np.arange(6))


@pytest.mark.parametrize(("text", "row", "column", "words"), [
    ("", None, None, "empty file"),
    ("# only a comment\n", None, None, "empty file"),
    ("time_s,phi_deg,theta_deg\n1,2,3\n", 1, None, "dl_mm"),
    ("time_s,phi_deg,phi_deg,theta_deg,dl_mm\n", 1, "phi_deg", "twice"),
    (GOOD.replace("0.03,15,9", "0.03,abc,9"), 6, "phi_deg", "not a number"),
    (GOOD.replace("0.03,15,9", "0.03,nan,9"), 6, "phi_deg", "finite"),
    (GOOD.replace("0.03,15,9", "0.03,inf,9"), 6, "phi_deg", "finite"),
    (GOOD.replace("0.03,15,9,0.30000000000000004", "0.03,15,9"), 6, None, "fields"),
    (GOOD.replace("0.03,", "0.01,"), 6, "time_s", "does not increase"),
    (GOOD.replace("0.03,15,9", "0.03,150,9"), 6, "phi_deg", "outside"),
    (GOOD.replace(",0.30000000000000004", ",55"), 6, "dl_mm", "outside"),
    ("time_s,phi_deg,theta_deg,dl_mm\n0,0,0,0\n1,1,1,0\n", None, None, "too few"),
    (GOOD.replace('"right"', '"up"'), None, None, "side"),
    ("# zero_sd_deg: -1\n" + GOOD, None, None, "zero_sd_deg"),
    ("# zero_sd_deg: 12\n" + GOOD, None, None, "from 0 to 10"),
    ("# zero_sd_deg: true\n" + GOOD, None, None, "zero_sd_deg"),
    ('# zero_sd_deg: "1"\n' + GOOD, None, None, "zero_sd_deg"),
    ('# shoulder: "robot"\n' + GOOD, None, None, "shoulder must be one of human, rigid"),
    ("# shoulder: 1\n" + GOOD, None, None, "shoulder"),
])
def test_bad_trial_text_names_row_and_column(text, row, column, words):
    with pytest.raises(TrialError) as err:
        parse_trial_csv(text, source="f.csv", device=DEVICE)
    e = err.value
    assert words in str(e) and "f.csv" in str(e) and "\n" not in str(e)
    assert e.row == row and e.column == column


def test_side_needed_when_file_does_not_say():
    with pytest.raises(TrialError, match="side"):
        parse_trial_csv(GOOD.replace('# side: "right"\n', ""), device=DEVICE)


def test_suspicious_things_warn_not_fail():
    text = GOOD.replace("0.07,35,21", "5.00,35,21")  # a long time gap
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parse_trial_csv(text, device=DEVICE)
    assert any(issubclass(w.category, TrialWarning) and "gap" in str(w.message) for w in caught)


def test_unreadable_and_binary_files(tmp_path: Path):
    with pytest.raises(TrialError, match="cannot read"):
        read_trial_csv(tmp_path / "missing.csv")
    (tmp_path / "b.csv").write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(TrialError, match="UTF-8"):
        read_points_csv(tmp_path / "b.csv")


def test_points_reader():
    text = "x_mm,y_mm,z_mm\n" + "".join(f"{i},{2 * i},{i * i}\n" for i in range(5))
    P = parse_points_csv(text)
    assert P.shape == (5, 3)
    assert P[4, 2] == pytest.approx(0.016)
    with pytest.raises(TrialError, match="too few points"):
        parse_points_csv("x_mm,y_mm,z_mm\n1,2,3\n")
    with pytest.raises(TrialError) as err:
        parse_points_csv(text.replace("3,6,9", "3,6,"))
    assert err.value.row == 5 and err.value.column == "z_mm"


def _clean_or_trial_error(text):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for parse in (lambda s: parse_trial_csv(s, side="right", device=DEVICE),
                      parse_points_csv):
            try:
                out = parse(text)
            except TrialError as exc:
                assert "\n" not in str(exc)
            else:
                arr = out.readings if isinstance(out, Trial) else out
                assert np.all(np.isfinite(arr))


FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(st.binary(max_size=300))
def test_random_bytes_never_crash(data):
    _clean_or_trial_error(data.decode("utf-8", errors="replace"))


CELL = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                 st.integers(-200, 200).map(str), st.text(max_size=4))


@FAST
@given(st.lists(st.lists(CELL, min_size=0, max_size=5), max_size=12))
def test_random_rows_never_crash(rows):
    header = "time_s,phi_deg,theta_deg,dl_mm\n"
    _clean_or_trial_error(header + "\n".join(",".join(r) for r in rows))
    _clean_or_trial_error("x_mm,y_mm,z_mm\n" + "\n".join(",".join(r) for r in rows))


@FAST
@given(st.integers(0, len(GOOD) - 1), st.integers(0, 8), st.text(max_size=3))
def test_mutations_of_a_valid_file_never_crash(pos, cut, insert):
    _clean_or_trial_error(GOOD[:pos] + insert + GOOD[pos + cut:])
