"""Shared by the hostile-input tests: what is at a path, and a clean one-line refusal."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from exodesign.cli import main
from exodesign.files import STAGING_PREFIX


def _state(path: Path) -> object:
    """What is at ``path``: kind, mode, bytes or link target (folders: recursively)."""
    if not os.path.lexists(path):
        return None
    st_ = os.lstat(path)
    if stat.S_ISLNK(st_.st_mode):
        try:
            return ("link", os.readlink(path), _state(path.resolve()))
        except (RuntimeError, OSError):     # a loop of links
            return ("link", os.readlink(path), "loop")
    if stat.S_ISDIR(st_.st_mode):
        return ("dir", stat.S_IMODE(st_.st_mode),
                {p.name: _state(p) for p in sorted(path.iterdir())})
    if stat.S_ISREG(st_.st_mode):
        return ("file", stat.S_IMODE(st_.st_mode), path.read_bytes())
    return ("special", stat.S_IFMT(st_.st_mode), stat.S_IMODE(st_.st_mode))


def refused(capfd: pytest.CaptureFixture[str], argv: list[str], *watch: Path,
            words: str = "") -> str:
    """Run ``argv``; assert a clean refusal that left every ``watch`` path as it was."""
    before = [_state(p) for p in watch]
    folders = {p.parent for p in watch} | {Path.cwd()}
    code = main(argv)
    err = capfd.readouterr().err
    assert code == 2, (argv, err)
    lines = err.splitlines()
    assert len(lines) == 1, (argv, err)
    assert lines[0].startswith("exodesign: error: "), err
    assert "internal error" not in err and "Traceback" not in err
    assert words.lower() in err.lower(), err
    assert [_state(p) for p in watch] == before, argv
    for folder in folders:
        if folder.is_dir():
            assert not [p for p in folder.iterdir() if p.name.startswith(STAGING_PREFIX)]
    return lines[0]
