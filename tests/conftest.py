"""Shared fixtures, and the hypothesis profiles.

Property tests are deterministic by default: the ``ci`` profile derandomises hypothesis (the
examples follow from each test's source, the same on every run and machine), keeps no example
database and sets no per-example deadline (the 2-core machine is shared). ``HYPOTHESIS_PROFILE=
explore`` draws fresh random examples instead, to look for new failures by hand; a failure
found there is kept as an ``@example`` of the test.
"""

from __future__ import annotations

import os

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
