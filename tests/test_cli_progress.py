"""Answers in the text (issue 21): study shares and what-ifs, the tqdm progress bar."""

from __future__ import annotations

import io
import json

import pytest

from exodesign.cli import main
from exodesign.cli.progress import ProgressBar


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_only_on_a_terminal_and_erased_on_error(monkeypatch):
    term = _Terminal()
    monkeypatch.setattr("sys.stderr", term)
    bar = ProgressBar(enabled=True)
    bar(0.25, "redesign")
    bar(1.0, "figures")
    bar.close(True)
    text = term.getvalue()
    assert "100%" in text and "figures" in text and text.endswith("\n")
    term2 = _Terminal()
    monkeypatch.setattr("sys.stderr", term2)
    failed = ProgressBar(enabled=True)
    failed(0.5, "redesign")
    failed.close(False)
    assert not term2.getvalue().endswith("\n")  # erased: the error line comes next
    for enabled, stream in ((False, _Terminal()), (True, io.StringIO())):  # --json, a pipe
        monkeypatch.setattr("sys.stderr", stream)
        quiet = ProgressBar(enabled=enabled)
        quiet(0.5, "x")
        quiet.close(True)
        assert stream.getvalue() == ""


@pytest.fixture(scope="module")
def study_text():
    import contextlib

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["study", "--ansur", "--n", "300", "--step-mm", "width_right=2.5",
                     "--on-body", "height", "--range-mm", "depth_right=-30:30"])
    assert code == 0
    return out.getvalue()


def test_study_text_gives_both_plans_for_both_ranges(study_text, capsys):
    assert main(["study", "--ansur", "--n", "300", "--step-mm", "width_right=2.5", "--on-body",
                 "height", "--range-mm", "depth_right=-30:30", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    now = next(x for x in study_text.splitlines() if x.startswith("current ranges:"))
    new = next(x for x in study_text.splitlines() if x.startswith("redesigned ranges:"))
    for line, suffix in ((now, ""), (new, "_redesign")):
        assert f"{100 * s['accommodated_fraction' + suffix]:.1f} % with the full plan" in line
        assert f"{100 * s['accommodated_fraction_on_body' + suffix]:.1f} % with the on-body" \
            in line
        assert f"{100 * s['needs_doffing_fraction' + suffix]:.1f} % need the device" in line
    assert "misalignment after adjustment (worse shoulder), redesigned:" in study_text


def test_what_ifs_are_sentences(study_text):
    line = next(x for x in study_text.splitlines() if x.startswith("what-if:"))
    assert "{" not in line and "'" not in line
    assert "width_right in notches of 2.5 mm" in line
    assert "height adjustable while the device is worn" in line
    assert "depth_right ranging from -30 to +30 mm" in line
