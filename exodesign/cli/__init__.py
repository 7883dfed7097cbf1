"""The ``exodesign`` command: ``main(argv) -> int``, testable in-process.

Each subcommand lives in a module ``cmd_<name>.py`` of this package that defines
``register(subparsers)``; ``register`` adds the subparser and sets ``func(args) -> int``.
Bad input (any :class:`~exodesign.exceptions.ExodesignError`, or a bad flag) prints one line on
stderr and returns exit status 2.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
import traceback
from collections.abc import Sequence

from exodesign import __version__
from exodesign.cli._common import CommandLineError, Parser
from exodesign.cli._guards import (
    GuardedStdout,
    Terminated,
    drop_warnings,
    flush_warnings,
    signals_raise,
    silence_stdout,
    warnings_held,
)
from exodesign.exceptions import ExodesignError

ORDER = ("device", "simulate", "fit", "bounds", "mocap", "adjust", "session", "study", "view",
         "demo")


def _command_modules() -> list[str]:
    found = [m.name[4:] for m in pkgutil.iter_modules(__path__) if m.name.startswith("cmd_")]
    return sorted(found, key=lambda n: (ORDER.index(n) if n in ORDER else len(ORDER), n))


def build_parser() -> Parser:
    """The argument parser with every available subcommand."""
    parser = Parser(prog="exodesign", description="Optimisation-based design tool for "
                    "shoulder-exoskeleton adjustment.")
    parser.add_argument("--version", action="version", version=f"exodesign {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="show tracebacks of internal errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name in _command_modules():
        importlib.import_module(f"exodesign.cli.cmd_{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 2 bad input, 1 internal error).

    SIGTERM and SIGHUP end a command as Ctrl-C does (cleanups run; status 128 + the signal);
    a full or closed standard output is a one-line error (status 2); warnings are held until
    the command ends (:mod:`exodesign.cli._guards`).
    """
    args_list = list(sys.argv[1:] if argv is None else argv)
    drop_warnings()
    saved = sys.stdout
    guarded = GuardedStdout(saved)
    sys.stdout = guarded
    try:
        with signals_raise(), warnings_held():
            code = _dispatch(args_list)
            if code == 0:
                flush_warnings()
            drop_warnings()
    finally:
        sys.stdout = saved
        if guarded.failed:
            silence_stdout()
    return code


def _refuse(message: str) -> int:
    n = drop_warnings()
    note = f" ({n} earlier warning{'s' if n > 1 else ''} not shown)" if n else ""
    print(f"exodesign: error: {_one_line(message)}{note}", file=sys.stderr)
    return 2


def _dispatch(args_list: list[str]) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(args_list)
        if not getattr(args, "func", None):
            parser.print_help(sys.stderr)
            return 2
        code = int(args.func(args))
        sys.stdout.flush()      # a full disk shows here, not at the interpreter's exit
        return code
    except (CommandLineError, ExodesignError) as exc:
        return _refuse(str(exc))
    except KeyboardInterrupt:
        drop_warnings()
        print("exodesign: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        drop_warnings()
        print(f"exodesign: terminated ({exc}); nothing half-written left", file=sys.stderr)
        return 128 + exc.signum
    except BrokenPipeError:
        # The reader of stdout went away (``exodesign ... | head``): not an error of ours.
        # Point stdout at /dev/null so that the interpreter's final flush stays quiet.
        drop_warnings()
        silence_stdout()
        return 141
    except SystemExit as exc:  # --version, --help
        return int(exc.code or 0)
    except Exception as exc:
        drop_warnings()
        if "-v" in args_list or "--verbose" in args_list:
            traceback.print_exc()
        print(f"exodesign: internal error: {type(exc).__name__}: {_one_line(str(exc))} "
              f"(please report it; -v shows the traceback)", file=sys.stderr)
        return 1


def _one_line(text: str) -> str:
    return " ".join(text.split())


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())
