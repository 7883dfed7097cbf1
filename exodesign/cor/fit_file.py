"""Sniff, read, fit: the COR of a file, the one way every command does it.

``fit_file(path)`` decides from the header whether ``path`` is a trial CSV or a points CSV
(``docs/formats.md``), reads it through :func:`exodesign.trial.read_trial` or
:func:`exodesign.trial.read_points_csv`, fits it with :func:`~exodesign.cor.fit_trial` or
:func:`~exodesign.cor.fit_points`, and returns the fit with the trial and the reader's
warnings. ``exodesign fit``, ``view`` and ``adjust --trial`` all call it, so a file means the
same to every command.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from exodesign.exceptions import TrialError

if TYPE_CHECKING:
    from exodesign.cor.options import TrialFitOptions
    from exodesign.cor.result import CorFit
    from exodesign.device import Device, Side
    from exodesign.trial import Trial

FileKind = Literal["trial", "points"]


@dataclass(frozen=True)
class FileFit:
    """The COR fit of one file, with what was read.

    Attributes:
        path: the file.
        kind: ``trial`` or ``points``.
        fit: the COR fit (in the arm's KCF for a trial, in the points' frame for points).
        trial: the trial that was fitted; ``None`` for a points file.
        side: the arm: the trial's, or for points the side the caller named (the points are
            then in that arm's KCF); ``None`` for points without a side.
        reader_warnings: what the reader found suspicious (time gaps, stuck readings, a side
            that contradicts the file, duplicated points), one line each.
    """

    path: Path
    kind: FileKind
    fit: CorFit
    trial: Trial | None
    side: Side | None
    reader_warnings: tuple[str, ...]

    @property
    def setting(self) -> Mapping[str, float] | None:
        """The adjustment setting the trial file records (SI), ``None`` when it does not."""
        return None if self.trial is None else self.trial.setting

    @property
    def warnings(self) -> tuple[str, ...]:
        """The reader's warnings, then the fit's."""
        return self.reader_warnings + tuple(self.fit.warnings)

    def to_json(self) -> dict[str, Any]:
        """The ``fit`` JSON object (``docs/cli.md``) with the reader's warnings first."""
        out = self.fit.to_json()
        out["warnings"] = list(self.warnings)
        return out


def fit_file(path: str | Path, *, device: Device | None = None, side: str | None = None,
             l_init: float | None = None, method: str | None = None,
             log_map: str | Path | None = None, topic: str | None = None,
             drop_invalid: bool = False, options: TrialFitOptions | None = None) -> FileFit:
    """Read the trial or points file ``path`` and fit its COR.

    Args:
        path: a trial CSV or a points CSV (the header says which), or a source that
            :func:`exodesign.trial.read_trial` reads with ``log_map`` / ``topic``.
        device: the device of a trial (``None``: the packaged one; unused for points).
        side: ``right`` or ``left``. Trials: the arm (``None`` = the file's ``# side:``).
            Points: names the arm whose KCF the points are in (recorded, not used by the fit).
        l_init: initial interface length of a trial, m (``None`` = the file's, else the
            device's).
        method: the estimator (a key of ``exodesign.cor.METHODS``; default per kind).
        log_map: a DAQ log's column map (passed to :func:`~exodesign.trial.read_trial`).
        topic: a ROS 2 bag's ``JointState`` topic (passed to ``read_trial``).
        drop_invalid: drop invalid log rows with a warning (passed to ``read_trial``).
        options: the trial fit's options (:class:`~exodesign.cor.options.TrialFitOptions`;
            default: all defaults). Those that change a trial fit (the zero and lag tolerances,
            keeping all blocks) are refused for a points file.

    Returns:
        The :class:`FileFit`.

    Raises:
        TrialError: unreadable or invalid file, or an option that does not apply to a points
            file (``l_init``).
        FitError: data from which no COR can be fitted, or an unknown method.
    """
    from exodesign.cor.fit import fit_points, fit_trial
    from exodesign.cor.options import TrialFitOptions
    from exodesign.trial.read import TrialWarning, read_points_csv, sniff_csv_kind
    from exodesign.trial.sources import read_trial, trial_source_kind

    opt = options if options is not None else TrialFitOptions()
    source = Path(path)
    kind: FileKind = "trial"
    if log_map is None and topic is None and trial_source_kind(source) == "csv":
        kind = "trial" if sniff_csv_kind(source) == "trial" else "points"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TrialWarning)
        trial: Trial | None = None
        if kind == "trial":
            trial = read_trial(source, side=side, device=device, l_init=l_init,
                               log_map=log_map, topic=topic, drop_invalid=drop_invalid)
            fit = fit_trial(trial, device, method=method, options=opt)
            arm: Side | None = trial.side
        else:
            given = [what for what, on in (("the initial interface length (--l-init-mm)",
                                            l_init is not None),
                                           ("--drop-invalid", drop_invalid),
                                           ("the zero tolerance (--zero-sd-deg)",
                                            bool(opt.zero_sd_deg)),
                                           ("the lag tolerance (--lag-sd-ms)",
                                            opt.lag_sd_ms > 0),
                                           ("--keep-all-blocks", not opt.reject_blocks),
                                           ("--shoulder", opt.shoulder is not None)) if on]
            if given:
                raise TrialError(f"{' and '.join(given)} applies to trial files, this is a "
                                 f"points file", path=str(source))
            arm = _points_side(side, source)
            fit = fit_points(read_points_csv(source), method=method)
    notes = tuple(str(w.message) for w in caught if issubclass(w.category, TrialWarning))
    return FileFit(path=source, kind=kind, fit=fit, trial=trial, side=arm,
                   reader_warnings=notes)


def _points_side(side: str | None, source: Path) -> Side | None:
    from exodesign.device import SIDES

    if side is None:
        return None
    if side not in SIDES:
        raise TrialError(f"side must be 'right' or 'left', got {side!r}", path=str(source))
    return side
