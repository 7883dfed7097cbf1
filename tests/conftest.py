"""Shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

from exodesign import Device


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
