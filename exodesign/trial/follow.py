"""Following a device log while it is written: re-read its complete lines when it grows.

:class:`LogFollower` reads only up to the last newline (a line being written is not read
yet) and only when the file has grown; :func:`follow` refits about once per ``interval`` and
stops when the file has not grown for ``idle`` seconds, or on Ctrl-C. The clock and the sleep
are parameters, so a session can be replayed deterministically in tests.
"""

from __future__ import annotations

import time as _time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from exodesign.device import Device
from exodesign.exceptions import ExodesignError, TrialError
from exodesign.reading import NotRegularFileError, check_regular_file, read_input_bytes
from exodesign.trial.logmap import LogMap, load_log_map, parse_log
from exodesign.trial.model import Trial
from exodesign.trial.read import TrialWarning


class LogFollower:
    """One arm of a growing device log, read through its log map.

    Args:
        path: the log file (it may not exist yet).
        log_map: a :class:`LogMap` or the path of its TOML file.
        side: ``right`` or ``left``.
        device: the device (default: the packaged one).
        drop_invalid: drop rows with an empty or non-numeric used cell.
    """

    def __init__(self, path: str | Path, log_map: LogMap | str | Path, *, side: str,
                 device: Device | None = None, drop_invalid: bool = False) -> None:
        self.path = Path(path)
        self.log_map = log_map if isinstance(log_map, LogMap) else load_log_map(log_map)
        if side not in ("right", "left"):
            raise TrialError(f"side must be 'right' or 'left', got {side!r}")
        self.log_map.columns(side)  # type: ignore[arg-type]  # the map must have this arm
        self.side = side
        self.device = device if device is not None else Device.default()
        self.drop_invalid = drop_invalid
        self.size = -1
        self.warnings: list[str] = []
        """The reader's warnings of the last :meth:`read` (dropped rows, ...)."""
        if self.path.exists():
            self.grown()        # a FIFO or a folder is refused now, before any following
            self.size = -1

    def grown(self) -> bool:
        """Whether the file is larger than when last read (records the new size)."""
        try:
            size = check_regular_file(self.path).st_size
        except NotRegularFileError as exc:
            raise TrialError(f"cannot follow the log ({exc})", path=str(self.path)) from None
        except OSError:
            return False
        if size == self.size:
            return False
        if size < self.size:
            raise TrialError("the log got shorter while being followed (rewritten?)",
                             path=str(self.path))
        self.size = size
        return True

    def read(self) -> Trial:
        """The trial from the log's complete lines so far.

        The reader's warnings are kept in :attr:`warnings` (not shown while following).

        Raises:
            TrialError: as :func:`~exodesign.trial.logmap.read_log` (too few samples yet,
                a bad row, ...).
        """
        try:
            raw = read_input_bytes(self.path)
        except OSError as exc:
            raise TrialError(f"cannot read the log ({exc.strerror or exc})",
                             path=str(self.path)) from None
        end = raw.rfind(b"\n")
        try:
            text = raw[: end + 1].decode("utf-8-sig", errors="strict") if end >= 0 else ""
        except UnicodeDecodeError as exc:
            line = raw[: exc.start].count(b"\n") + 1
            raise TrialError(f"line {line}: not UTF-8 text (byte {raw[exc.start]:#04x})",
                             path=str(self.path)) from None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", TrialWarning)
            trial = parse_log(text, self.log_map, source=str(self.path), side=self.side,
                              device=self.device, drop_invalid=self.drop_invalid)
        self.warnings = [str(w.message) for w in caught if issubclass(w.category, TrialWarning)]
        for w in caught:  # any other warning is not the reader's note: passed on as it came
            if not issubclass(w.category, TrialWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return trial


@dataclass
class Update:
    """One refit during a session: when, how many samples, and the fit (or why none)."""

    elapsed: float
    n_samples: int
    fit: Any | None
    error: str | None


def follow(follower: LogFollower, fit: Callable[[Trial], Any], *, interval: float = 1.0,
           idle: float = 5.0, poll: float = 0.2, on_update: Callable[[Update], None] | None = None,
           clock: Callable[[], float] | None = None,
           sleep: Callable[[float], None] | None = None) -> tuple[Trial | None, bool]:
    """Refit a growing log until it stops growing for ``idle`` s or Ctrl-C.

    Args:
        follower: the log.
        fit: trial → fit result (errors derived from ``ExodesignError`` are reported, not
            raised, while the session runs).
        interval: least time between refits, s.
        idle: stop when the file has not grown for this long, s.
        poll: how often the file's size is checked, s.
        on_update: called with every refit's :class:`Update`.
        clock: seconds, monotonic (default :func:`time.monotonic`).
        sleep: waits the given seconds (default :func:`time.sleep`).

    Returns:
        ``(trial, interrupted)``: the last trial read (``None`` if none could be) and whether
        Ctrl-C ended the session.
    """
    clock = clock if clock is not None else _time.monotonic
    sleep = sleep if sleep is not None else _time.sleep
    start = clock()
    last_growth = start
    last_fit = -float("inf")
    pending = False
    trial: Trial | None = None
    try:
        while True:
            now = clock()
            if follower.grown():
                last_growth = now
                pending = True
            if pending and now - last_fit >= interval:
                pending = False
                last_fit = now
                n, result, error = 0, None, None
                try:
                    trial = follower.read()
                    n = trial.n_samples
                    result = fit(trial)
                except ExodesignError as exc:
                    error = " ".join(str(exc).split())
                if on_update is not None:
                    on_update(Update(now - start, n, result, error))
            if now - last_growth >= idle and not pending:
                return trial, False
            sleep(poll)
    except KeyboardInterrupt:
        return trial, True
