"""Shared fixtures, and the hypothesis profiles.

Property tests are deterministic by default: the ``ci`` profile derandomises hypothesis (the
examples follow from each test's source, the same on every run and machine), keeps no example
database and sets no per-example deadline (the 2-core machine is shared). ``HYPOTHESIS_PROFILE=
explore`` draws fresh random examples instead, to look for new failures by hand; a failure
found there is kept as an ``@example`` of the test.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from exodesign import Device

settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          print_blob=True)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def device() -> Device:
    """The packaged default device (loaded once)."""
    return Device.default()


@pytest.fixture
def trial_csv(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> Path:
    """A simulated right-arm trial CSV of 60 samples (COR 10, 5, 0 mm)."""
    from exodesign.cli import main

    path = tmp_path / "t.csv"
    assert main(["simulate", "--cor-mm=10,5,0", "--side", "right", "--n-samples", "60",
                 "--out", str(path)]) == 0
    capfd.readouterr()
    return path
