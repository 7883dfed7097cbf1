"""The progress bar of the commands that can run past a few seconds (tqdm, on stderr).

Shown only when stderr is a terminal and the command is not under ``--json``, so that logs and
pipes get no control characters and an error stays the one line on stderr; on an error the bar
is erased before the message. The bar counts thousandths of the work; ``what`` is the stage.
A background thread redraws it once a second, so the elapsed time runs on through a long stage
that reports no progress of its own.
"""

from __future__ import annotations

import sys
import threading
from typing import Any

_STEPS = 1000


class ProgressBar:
    """``bar(fraction, what)`` updates; ``bar.close(ok)`` ends (kept on success, erased else).

    Args:
        enabled: whether the caller wants a bar (``not args.json``); it is drawn only if
            stderr is also a terminal.
    """

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self._bar: Any = None
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None

    def _tick(self) -> None:
        while not self._stop.wait(1.0):
            bar = self._bar
            if bar is not None:
                bar.refresh()

    def __call__(self, frac: float, what: str) -> None:
        """Show ``frac`` (0–1) of the work done, at stage ``what``."""
        if not self.enabled:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=_STEPS, file=sys.stderr, leave=True, dynamic_ncols=True,
                             bar_format="{desc} {percentage:3.0f}%|{bar}| {elapsed} elapsed")
            self._ticker = threading.Thread(target=self._tick, daemon=True)
            self._ticker.start()
        n = round(min(max(frac, 0.0), 1.0) * _STEPS)
        self._bar.set_description_str(what[:40], refresh=False)
        self._bar.update(max(0, n - self._bar.n))

    def close(self, ok: bool) -> None:
        """End the bar: left on screen after success, erased after an error."""
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join()
            self._ticker = None
        if self._bar is None:
            return
        if not ok:
            self._bar.leave = False
        self._bar.close()
        self._bar = None
