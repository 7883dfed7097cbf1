"""One reader for every trial source: a trial CSV, a device log with its map, a ROS 2 bag."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from exodesign.exceptions import TrialError
from exodesign.trial.model import Trial

if TYPE_CHECKING:
    from exodesign.device import Device


def trial_source_kind(path: str | Path, *, log_map: str | Path | None = None) -> str:
    """``bag`` (a ROS 2 bag folder or ``.mcap`` file), ``log`` (a map is given) or ``csv``."""
    from exodesign.trial.rosbag import is_bag

    if is_bag(path):
        return "bag"
    return "log" if log_map is not None else "csv"


def read_trial(path: str | Path, *, side: str | None, device: Device | None,
               l_init: float | None = None, log_map: str | Path | None = None,
               topic: str | None = None, drop_invalid: bool = False) -> Trial:
    """Read one arm's trial from any supported source.

    * ``path`` a ROS 2 bag folder or ``.mcap`` file: ``sensor_msgs/msg/JointState`` on
      ``topic`` (:func:`exodesign.trial.rosbag.read_bag`), its joints and units through
      ``log_map`` when one is given (a bag's map);
    * ``log_map`` given: a device log read through that TOML map
      (:func:`exodesign.trial.logmap.read_log`);
    * otherwise a trial CSV (:func:`exodesign.trial.read_trial_csv`).

    Args:
        path: the file or bag folder.
        side: ``right`` or ``left`` (a trial CSV may say it in a ``# side:`` comment; logs and
            bags need it).
        device: the device (``None``: the packaged one).
        l_init: initial interface length, m (``None``: the file's, else the device's).
        log_map: the log map file, for a device log or a bag.
        topic: the JointState topic of a bag (default ``/joint_states``).
        drop_invalid: drop log rows with an empty or non-numeric used cell (logs only).

    Raises:
        TrialError: an unreadable or invalid source, or an option that does not apply to it.
    """
    kind = trial_source_kind(path, log_map=log_map)
    if kind != "bag" and topic is not None:
        raise TrialError("--topic applies to ROS 2 bags; this is not a bag folder or .mcap "
                         "file", path=str(path))
    if kind != "log" and drop_invalid:
        raise TrialError("--drop-invalid applies to device logs read with --map MAP.toml",
                         path=str(path))
    if kind != "csv" and side is None:
        raise TrialError("the arm is not known: give the side (--side right|left)",
                         path=str(path))
    if kind == "log":
        from exodesign.trial.logmap import read_log

        assert log_map is not None and side is not None
        return read_log(path, log_map, side=side, device=device, l_init=l_init,
                        drop_invalid=drop_invalid)
    if kind == "bag":
        from exodesign.trial.rosbag import read_bag

        assert side is not None
        return read_bag(path, side=side, device=device, l_init=l_init, topic=topic,
                        log_map=log_map)
    from exodesign.trial.read import read_trial_csv

    return read_trial_csv(path, side=side, device=device, l_init=l_init)
