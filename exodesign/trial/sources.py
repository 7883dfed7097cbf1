"""One reader for every source of device readings: ``read_trial(path, ...) -> Trial``.

Today's source is the native trial CSV (``docs/formats.md``); a DAQ log with its column map
(``log_map``) and a ROS 2 bag (``topic``) are the other sources this function is the entry
point for. Callers that only want "the trial in this file" call :func:`read_trial` and never
the format readers themselves.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from exodesign.exceptions import TrialError
from exodesign.trial.model import Trial
from exodesign.trial.read import read_trial_csv

if TYPE_CHECKING:
    from exodesign.device import Device


def read_trial(path: str | Path, *, side: str | None, device: Device | None,
               l_init: float | None = None, log_map: str | Path | None = None,
               topic: str | None = None, drop_invalid: bool = False) -> Trial:
    """The trial in ``path``, validated against ``device``.

    Args:
        path: the file (a trial CSV).
        side: ``right`` or ``left``; ``None`` = what the file says (a CSV's ``# side:``).
        device: the device whose joint limits the readings must respect (``None``: the
            packaged one).
        l_init: initial interface length, m; ``None`` = the file's, else the device's.
        log_map: a log map (TOML) that describes a DAQ log's columns and units.
        topic: the ``sensor_msgs/JointState`` topic of a ROS 2 bag.
        drop_invalid: drop rows with an empty or non-numeric used cell (log maps) instead of
            refusing the file.

    Returns:
        The trial in SI (rad, m). Reader warnings (time gaps, stuck readings, a side that
        contradicts the file) are issued as :class:`~exodesign.trial.read.TrialWarning`.

    Raises:
        TrialError: unreadable or invalid file (names the row and column), or a source this
            version cannot read.
    """
    if log_map is not None:
        raise TrialError("DAQ logs with a log map (--map) are not supported by this version; "
                         "convert the log to a trial CSV (docs/formats.md)", path=str(path))
    if topic is not None:
        raise TrialError("ROS 2 bags (--topic) are not supported by this version; convert the "
                         "bag to a trial CSV (docs/formats.md)", path=str(path))
    if drop_invalid:
        raise TrialError("drop_invalid (--drop-invalid) applies to DAQ logs read with a log map; "
                         "a trial CSV must be valid in every row", path=str(path))
    return read_trial_csv(path, side=side, device=device, l_init=l_init)
