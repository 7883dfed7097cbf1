"""Output files and folders: checked before anything is written, written whole, never destroying.

The one owner of how exodesign writes (see ``docs/output-policy.md``):

* A file is written to a temporary file beside it, then renamed into place: never half-written.
* Only a missing path or a *regular*, writable file is a valid target. A folder, FIFO, device
  file or socket at the path is refused; so is a read-only file (no write permission bit) or
  a read-only folder, and a path with a control character (a newline, ...) in it.
* A symbolic link is written *through*: the file it points to is the target (same rules), and
  the link stays a link. A link to nothing is refused.
* An existing file is replaced only when the caller says so (``force=True``; the command
  line's ``--force``); it keeps its permission bits.
* A command with several outputs checks every one before writing any (:class:`Outputs`), writes
  them into hidden staging folders and renames them all into place at the end; a folder that
  is itself the output (``demo --out``) is built beside its path and renamed into place whole.
"""

from __future__ import annotations

import errno
import os
import secrets
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from functools import partial
from pathlib import Path

from exodesign.exceptions import ExodesignError, OutputError

STAGING_PREFIX = ".exodesign-"
"""Hidden staging folders start with this (removed on failure)."""


def _no_control(path: Path) -> None:
    text = str(path)
    bad = next((c for c in text if ord(c) < 32 or ord(c) == 127), None)
    if bad is not None:
        raise OutputError(f"{text!r}: the path has a control character ({bad!r}); refused")


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device file"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _read_only(path: Path, st: os.stat_result) -> bool:
    return (st.st_mode & 0o222) == 0 or not os.access(path, os.W_OK)


def _writable_folder(folder: Path, label: Path) -> None:
    try:
        st = folder.stat()
    except OSError:
        raise OutputError(f"{label}: folder {folder} does not exist") from None
    if not stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{label}: {folder} is not a folder")
    if _read_only(folder, st) or not os.access(folder, os.X_OK):
        raise OutputError(f"{label}: folder {folder} is read-only; nothing written")


def check_output_file(path: str | Path, *, force: bool = False) -> Path:
    """The file that writing ``path`` would make or replace, or :class:`OutputError`.

    Args:
        path: the output path as the user gave it.
        force: an existing regular file may be replaced.

    Returns:
        The real target: ``path`` itself, or the file a symbolic link at ``path`` points to.
    """
    given = Path(path)
    _no_control(given)
    target = given
    if given.is_symlink():
        target = Path(os.path.realpath(given))
        if not os.path.lexists(target):
            raise OutputError(f"{given}: is a symbolic link to nothing ({target}); refused")
    if str(target) in ("", ".") or target.name in ("", ".", ".."):
        raise OutputError(f"{given}: expected a file name")
    _writable_folder(target.parent, given)
    try:
        st = target.stat()
    except FileNotFoundError:
        return target
    except OSError as exc:
        raise OutputError(f"{given}: cannot be checked ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(f"{given}: is {_kind(st.st_mode)}, expected a file; not replaced")
    if _read_only(target, st):
        raise OutputError(f"{given}: is read-only; not replaced")
    if not force:
        raise OutputError(f"{given}: exists; not replaced (--force replaces it)")
    return target


def write_atomic(path: str | Path, writer: Callable[[Path], object], *,
                 force: bool = True) -> Path:
    """Make ``path`` by ``writer(tmp)`` on a temporary file beside it, then rename it into place.

    Nothing half-written is ever left at ``path``. A new file gets the usual permissions
    (``0o666`` less the umask), a replaced one keeps its own; a symbolic link is written
    through. The library replaces an existing regular file by default (as ``open(path, "w")``
    would); the command line checks its outputs with ``force=args.force`` first.

    Raises:
        OutputError: the target is refused (see :func:`check_output_file`) or cannot be written.
    """
    target = check_output_file(path, force=force)
    folder = target.parent
    try:
        mode = stat.S_IMODE(target.stat().st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix or ".tmp",
                                    dir=folder)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror})") from exc
    os.close(fd)
    tmp = Path(name)
    try:
        writer(tmp)
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror})") from exc
    finally:
        tmp.unlink(missing_ok=True)
    return Path(path)


def write_text_atomic(path: str | Path, text: str, *, force: bool = True) -> Path:
    """Write UTF-8 text with Unix line ends to ``path`` whole (see :func:`write_atomic`)."""
    return write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8", newline="\n"),
                        force=force)


def check_output_folder(path: str | Path, *, force: bool = False,
                        replaceable: Callable[[Path], bool] | None = None) -> Path:
    """The folder that a whole-folder output at ``path`` would make or replace.

    A missing folder (in an existing, writable parent) or an empty one is fine. An existing
    non-empty folder needs ``force`` *and* ``replaceable(folder)`` (e.g. "holds only what the
    demo writes"): ``--force`` never deletes a folder of the user's.
    """
    given = Path(path)
    _no_control(given)
    target = given
    if given.is_symlink():
        target = Path(os.path.realpath(given))
        if not os.path.lexists(target):
            raise OutputError(f"{given}: is a symbolic link to nothing ({target}); refused")
    if target.name in ("", ".", "..") or str(target) in ("", ".", "/"):
        target = Path(os.path.realpath(target))
    if target.parent == target:
        raise OutputError(f"{given}: cannot replace the root folder")
    real, here = Path(os.path.realpath(target)), Path.cwd().resolve()
    if real == here or real in here.parents:
        raise OutputError(f"{given}: is the current folder or holds it; not replaced")
    _writable_folder(target.parent, given)
    try:
        st = target.stat()
    except FileNotFoundError:
        return target
    except OSError as exc:          # a loop of links, ...
        raise OutputError(f"{given}: cannot be checked ({exc.strerror})") from None
    if not stat.S_ISDIR(st.st_mode):
        kind = "a file" if stat.S_ISREG(st.st_mode) else _kind(st.st_mode)
        raise OutputError(f"{given}: is {kind}, expected a folder; not replaced")
    if not any(target.iterdir()):
        return target
    if not force:
        raise OutputError(f"{given}: folder exists; not replaced (--force replaces it)")
    if replaceable is not None and not replaceable(target):
        raise OutputError(f"{given}: holds files exodesign did not write; not replaced, even "
                          f"with --force")
    if _read_only(target, st):
        raise OutputError(f"{given}: folder is read-only; not replaced")
    return target


@contextmanager
def _named(flag: str) -> Iterator[None]:
    try:
        yield
    except OutputError as exc:
        if not flag:
            raise
        raise OutputError(f"{flag} {exc}") from None


class Outputs:
    """Every output of one command: checked before any is written, renamed in at the end.

    Usage::

        outputs = Outputs(force=args.force)
        csv = outputs.file(args.out)                 # checked now; nothing made yet
        figs = outputs.files_in(args.figures, names)  # a staging folder for those names
        ...                                          # compute
        with outputs:                                # makes the hidden staging folders
            ... write to csv and into figs ...
            outputs.commit()                         # rename everything into place

    Leaving the ``with`` block (an error, Ctrl-C, or after :meth:`commit`) removes the
    staging folders; what was not committed leaves every target as it was.
    """

    def __init__(self, force: bool = False) -> None:
        self.force = force
        self._moves: list[tuple[Path, Path, Path]] = []   # (staged, target, as given)
        self._folders: list[tuple[Path, Path, Path]] = []  # (staged folder, target, as given)
        self._staging: list[Path] = []
        self._by_folder: dict[Path, Path] = {}
        self._new_folders: dict[Path, Path] = {}
        self._check: list[Callable[[], object]] = []
        self._entered = False

    def __exit__(self, kind: object, value: object, tb: object) -> None:
        names = self._user_names()
        self.discard()
        if isinstance(value, OSError) and self._writing(value, names):
            where = self._as_given(str(value.filename), names) if value.filename else None
            reason = value.strerror or str(value)
            raise OutputError(f"{where}: cannot write ({reason}); nothing written" if where
                              else f"cannot write the outputs ({reason}); nothing written"
                              ) from None
        if isinstance(value, ExodesignError):
            text = self._as_given(str(value), names)
            if text != str(value):          # a writer named its staging file, not the user's
                raise OutputError(text) from None

    @staticmethod
    def _writing(exc: OSError, names: list[tuple[str, str]]) -> bool:
        """Whether ``exc`` is a writer's failure in staging (a full disk, a quota...)."""
        if isinstance(exc, BrokenPipeError):
            return False
        if exc.filename:
            return any(str(exc.filename).startswith(staged) for staged, _ in names)
        return exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EROFS)

    def _user_names(self) -> list[tuple[str, str]]:
        """(staged, as the user gave it) for every output, longest staged path first."""
        pairs = [(str(staged), str(given)) for staged, _t, given in self._moves + self._folders]
        pairs += [(str(folder / "files"), str(folder.parent)) for folder in self._staging]
        pairs += [(str(folder), str(folder.parent)) for folder in self._staging]
        return sorted(pairs, key=lambda p: -len(p[0]))

    @staticmethod
    def _as_given(text: str, names: list[tuple[str, str]]) -> str:
        for staged, given in names:
            text = text.replace(staged, given)
        return text

    def __enter__(self) -> Outputs:
        """Make the staging folders (hidden, beside their targets)."""
        try:
            for folder in self._staging:
                folder.mkdir()
            for staged, _target, _given in self._folders:
                staged.mkdir()
            for staged, _target, _given in self._moves:
                staged.parent.mkdir(exist_ok=True)
        except OSError as exc:
            self.discard()
            raise OutputError(f"{exc.filename}: cannot write ({exc.strerror})") from exc
        except BaseException:
            # A signal (Terminated, Ctrl-C) between two folders: ``__exit__`` will not run
            # for a ``with`` whose ``__enter__`` raised, so the first ones go here.
            self.discard()
            raise
        self._entered = True
        return self

    def _stage_in(self, folder: Path) -> Path:
        """A staging folder in ``folder``, named now and made on entering the ``with`` block."""
        key = Path(os.path.realpath(folder))
        if key not in self._by_folder:
            self._by_folder[key] = key / f"{STAGING_PREFIX}{os.getpid()}-{secrets.token_hex(6)}"
            self._staging.append(self._by_folder[key])
        return self._by_folder[key]

    def _claim(self, target: Path, given: Path) -> None:
        real = Path(os.path.realpath(target))
        if any(Path(os.path.realpath(t)) == real for _, t, _ in self._moves + self._folders):
            raise OutputError(f"{given}: named twice as an output")

    def file(self, path: str | Path, flag: str = "") -> Path:
        """Check the output file ``path`` now; returns the staging path to write it at.

        ``flag`` (e.g. ``"--out"``) starts the message of a refusal.
        """
        given = Path(path)
        with _named(flag):
            target = check_output_file(given, force=self.force)
        self._claim(target, given)
        self._check.append(lambda: check_output_file(given, force=self.force))
        staged = self._stage_in(target.parent) / target.name
        self._moves.append((staged, target, given))
        return staged

    def files_in(self, folder: str | Path, names: Iterable[str], flag: str = "") -> Path:
        """Check ``folder/NAME`` for each name now; returns a staging folder to write them in.

        A missing ``folder`` (in an existing parent) is made whole from the staging folder.
        """
        with _named(flag):
            return self._files_in(Path(folder), list(names))

    def _files_in(self, given: Path, names: list[str]) -> Path:
        _no_control(given)
        if given.exists() and not given.is_dir():
            raise OutputError(f"{given}: is a file, expected a folder")
        if not given.exists():
            target = check_output_folder(given, force=False)
            key = Path(os.path.realpath(target))
            if key in self._new_folders:      # e.g. --figures and --export into one new folder
                return self._new_folders[key]
            self._claim(target, given)
            staged = self._stage_in(target.parent) / target.name
            self._folders.append((staged, target, given))
            self._new_folders[key] = staged
            self._check.append(lambda: check_output_folder(given, force=False))
            return staged
        stage = self._stage_in(given) / "files"
        for name in names:
            target = check_output_file(given / name, force=self.force)
            self._claim(target, given / name)
            self._check.append(partial(check_output_file, given / name, force=self.force))
            self._moves.append((stage / name, target, given / name))
        return stage

    def folder(self, path: str | Path, replaceable: Callable[[Path], bool] | None = None,
               flag: str = "") -> Path:
        """Check a whole-folder output now; returns the staging folder to build it in."""
        given = Path(path)
        with _named(flag):
            target = check_output_folder(given, force=self.force, replaceable=replaceable)
        self._claim(target, given)
        self._check.append(lambda: check_output_folder(given, force=self.force,
                                                       replaceable=replaceable))
        staged = self._stage_in(target.parent) / target.name
        self._folders.append((staged, target, given))
        return staged

    def commit(self) -> None:
        """Check the targets again, then rename every staged output into place."""
        if not self._entered:
            raise RuntimeError("Outputs.commit() outside its with block")
        for check in self._check:
            check()
        try:
            for staged, target, _given in self._moves:
                if not staged.is_file():
                    continue        # an optional output the command did not make
                if target.exists():
                    os.chmod(staged, stat.S_IMODE(target.stat().st_mode))
                else:
                    umask = os.umask(0)
                    os.umask(umask)
                    os.chmod(staged, 0o666 & ~umask)
                os.replace(staged, target)
            for staged, target, _given in self._folders:
                if not staged.is_dir():
                    continue
                if target.exists():
                    old = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=target.parent))
                    self._staging.append(old)   # discarded after: the replaced folder goes
                    try:
                        os.replace(target, old / "old")
                        os.replace(staged, target)
                    except BaseException:
                        # A failure or a signal between the two renames: the replaced
                        # folder goes back where it was before anything is discarded.
                        if (old / "old").exists() and not os.path.lexists(target):
                            os.replace(old / "old", target)
                        raise
                else:
                    os.replace(staged, target)
        except OSError as exc:
            raise OutputError(f"cannot write the outputs ({exc.strerror})") from exc
        finally:
            self.discard()

    def discard(self) -> None:
        """Remove the staging folders (what was not committed is lost; targets untouched)."""
        for folder in self._staging:
            shutil.rmtree(folder, ignore_errors=True)
        self._staging.clear()
        self._by_folder.clear()

