"""Start-up: the command line and the package import what they use when they use it."""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import exodesign

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("cvxpy", "scipy.stats", "yourdfpy", "pinocchio", "matplotlib", "meshcat")


def _loaded_after(code: str) -> list[str]:
    """The heavy modules loaded by ``code`` in a fresh interpreter using this checkout."""
    probe = (f"{code}\nimport sys, json\n"
             f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          env=env, cwd=ROOT, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_import_cli_loads_no_solver_stats_or_urdf_library() -> None:
    assert _loaded_after("import exodesign.cli") == []


def test_help_of_every_command_builds_without_heavy_modules() -> None:
    # build_parser() is what --help runs: every subcommand registers its flags.
    assert _loaded_after("from exodesign.cli import build_parser\nbuild_parser()") == []


def test_a_command_loads_its_own_modules() -> None:
    # The probe is meaningful: using the device's Pinocchio model does load Pinocchio (and only
    # then; the packaged device's chains come from its cache, exodesign/device/cache.py).
    assert _loaded_after("import exodesign\nexodesign.Device.default()") == []
    assert _loaded_after("import exodesign\nexodesign.Device.default().kcf_origin()") \
        == ["pinocchio"]


@pytest.mark.parametrize("package", ["exodesign", "exodesign.device", "exodesign.simulate",
                                     "exodesign.cor", "exodesign.trial", "exodesign.adjust"])
def test_every_public_name_imports(package: str) -> None:
    module = importlib.import_module(package)
    for name in module.__all__:
        assert getattr(module, name) is not None, f"{package}.{name}"
    assert set(module.__all__) <= set(dir(module))


def test_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'Devise'"):
        exodesign.Devise  # noqa: B018


def test_readme_api_names_import() -> None:
    """Every ``exodesign.<package>.<name>`` the README names, and the names listed after it on
    a ``Python:`` line, import from that package."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    named: list[tuple[str, str]] = []
    for line in re.findall(r"Python: (.*)", text):
        first = re.search(r"`(exodesign(?:\.[a-z_]+)+)\.([A-Za-z_]+)", line)
        assert first, line
        package = first.group(1)
        named.append((package, first.group(2)))
        named += [(package, n) for n in re.findall(r"`([a-z_]+)`", line)]
    named += re.findall(r"`(exodesign\.[a-z_]+)\.([A-Za-z_]+)[`(]", text)
    assert ("exodesign.cor", "fit_segments") in named and ("exodesign.cor", "kcr_bound") in named
    for package, name in named:
        module = importlib.import_module(package)
        # a name, or a submodule (``exodesign.adjust.fit_json``), whatever ran before
        assert hasattr(module, name) or importlib.util.find_spec(f"{package}.{name}"), \
            f"{package}.{name}"


def test_property_tests_are_derandomised() -> None:
    """The hypothesis profile tests/conftest.py loads: the same examples on every run."""
    import os

    from hypothesis import settings

    if os.environ.get("HYPOTHESIS_PROFILE", "ci") == "ci":
        assert settings().derandomize and settings().database is None
