"""What a committed benchmark result was measured with: package versions, Python, machine.

``environment_lines()`` gives Markdown lines to put under a result table, so that a figure can
be traced to the software that produced it. Versions come from the installed distributions'
metadata (nothing is imported to read them).
"""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGES = ("exodesign", "numpy", "scipy", "cvxpy", "clarabel", "pin", "yourdfpy", "meshcat",
            "matplotlib")


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def _commit() -> str:
    root = Path(__file__).resolve().parents[1]
    try:
        done = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                "exodesign", "benchmarks/*.py"],
                               capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return done.stdout.strip() + (" with uncommitted changes" if dirty.stdout.strip() else "")


def environment_lines() -> list[str]:
    """Markdown lines: the package versions, Python, the machine and the commit measured."""
    versions = ", ".join(f"{n} {_version(n)}" for n in PACKAGES)
    return [f"Packages: {versions}.",
            f"Python {platform.python_version()} on {platform.system()} {platform.machine()}, "
            f"{os.cpu_count()} CPUs; load average at the end "
            f"{', '.join(f'{v:.1f}' for v in os.getloadavg())}; commit {_commit()}."]
