"""What the command line guards around a command: signals, standard output and warnings.

* **Signals.** SIGTERM and SIGHUP raise :class:`Terminated` in the main thread, as Ctrl-C
  raises ``KeyboardInterrupt``: every ``with outputs:`` block and ``finally`` clause runs on
  the way out, so staging folders and temporary files are removed (docs/output-policy.md).
* **Standard output.** A write or flush that fails (a full disk, ``> /dev/full``; a closed
  descriptor, ``>&-``) becomes one :class:`~exodesign.exceptions.OutputError` line instead of
  an internal error; a reader that went away (``| head``) stays the quiet ``BrokenPipeError``.
* **Warnings.** A command's warnings (:func:`warn`, and any Python warning the library lets
  through) are held until the command ends: shown one line each when it succeeds, counted in
  the error line when it fails. Numpy's floating-point ``RuntimeWarning`` never reaches
  stderr: every answer is checked for finiteness where it is made (``emit_json`` refuses NaN).
"""

from __future__ import annotations

import os
import signal
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any, TextIO

from exodesign.exceptions import OutputError

_PENDING: list[str] = []


class Terminated(BaseException):
    """SIGTERM or SIGHUP arrived; raised like ``KeyboardInterrupt`` so cleanups run.

    Attributes:
        signum: the signal's number (the exit status is ``128 + signum``).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def signals_raise() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise :class:`Terminated` (main thread only)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    raised = False

    def handler(signum: int, frame: FrameType | None) -> None:
        nonlocal raised
        if raised:          # a second signal while cleaning up: let the cleanup finish
            return
        raised = True
        raise Terminated(signum)

    kinds = [s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None))
             if s is not None]
    saved = {s: signal.signal(s, handler) for s in kinds}
    try:
        yield
    finally:
        for s, old in saved.items():
            signal.signal(s, old)


def _stdout_error(exc: OSError | None) -> OutputError:
    reason = "it is closed" if exc is None else (exc.strerror or str(exc))
    return OutputError(f"standard output: cannot write ({reason}); the answer is incomplete")


class GuardedStdout:
    """``sys.stdout`` for the length of a command: failed writes become :class:`OutputError`."""

    def __init__(self, stream: TextIO | None) -> None:
        self._stream = stream
        self.failed = False

    def write(self, text: str) -> int:
        """Write ``text``; a full or closed output raises :class:`OutputError`."""
        if self._stream is None:
            self.failed = True
            raise _stdout_error(None)
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise
        except (OSError, ValueError) as exc:     # ValueError: the stream was closed
            self.failed = True
            raise _stdout_error(exc if isinstance(exc, OSError) else None) from None

    def flush(self) -> None:
        """Flush; as :meth:`write`."""
        if self._stream is None:
            return
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise
        except (OSError, ValueError) as exc:
            self.failed = True
            raise _stdout_error(exc if isinstance(exc, OSError) else None) from None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def silence_stdout() -> None:
    """Point file descriptor 1 at ``/dev/null`` so the interpreter's last flush stays quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    except OSError:
        pass


def warn(message: str) -> None:
    """Hold a one-line warning until the command ends (see the module docstring)."""
    _PENDING.append(" ".join(message.split()))


def flush_warnings() -> None:
    """Print the held warnings now, one ``warning:`` line each (before serving, say)."""
    while _PENDING:
        print(f"warning: {_PENDING.pop(0)}", file=sys.stderr)


def drop_warnings() -> int:
    """Forget the held warnings (the command failed); returns how many there were."""
    n = len(_PENDING)
    _PENDING.clear()
    return n


def _show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
          file: TextIO | None = None, line: str | None = None) -> None:
    if issubclass(category, RuntimeWarning) and " encountered in " in str(message):
        return              # numpy's floating-point noise; answers are checked where made
    warn(str(message))


@contextmanager
def warnings_held() -> Iterator[None]:
    """Within the block, Python warnings become held one-line warnings (:func:`warn`)."""
    with warnings.catch_warnings():
        warnings.showwarning = _show
        yield
