"""ROS 2 bags of ``sensor_msgs/msg/JointState``: reading one arm's trial, and writing bags.

A ros2_control robot publishes its joints on ``/joint_states``. The device's URDF names the
measurement joints (``exodesign device --json`` → ``measurement``: ``phi_right``,
``theta_right``, ``slide_right``, ...), so a bag maps onto a trial by joint name: any joint
order, extra joints ignored, SI units as REP 103 says (rad, m). Sample times are the message
header stamps (the recording time is used only when every stamp is zero). Adjustment joints
(``width_right``, ``height``, ...), where the bag has them, give the setting during the trial.

A lab whose driver publishes its own joint names (``r_shoulder_elevation``) or units gives a
map (``--map MAP.toml``, the log-map format of :mod:`exodesign.trial.logmap` with ``column``
naming a JointState joint and ``unit`` SI when left out): the readings are then the mapped
joints, ``raw * scale + offset`` in their units.

Bags are read with ``rosbags`` (pure Python, no ROS installation): a bag folder with sqlite3
or mcap storage, or a bare ``.mcap`` file.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from exodesign import limits
from exodesign.device import Device, Side
from exodesign.exceptions import DeviceError, ResourceError, TrialError
from exodesign.limits import BYTES_PER_INPUT_BYTE, check_memory, check_trial_samples, human_bytes
from exodesign.reading import check_regular_file
from exodesign.trial.logmap import CHANNEL_UNITS, Channel, LogMap, load_log_map
from exodesign.trial.model import Trial
from exodesign.trial.read import MIN_TRIAL_SAMPLES, TrialWarning, _check_limits, _suspicious, _Table

DEFAULT_TOPIC = "/joint_states"
JOINT_STATE = "sensor_msgs/msg/JointState"
SETTING_TOL = 0.5e-3
"""Largest spread of an adjustment joint over a trial, m (rad for rotary axes): the setting
must not change while the trial runs."""
INSTALL_HINT = "reading ROS 2 bags needs rosbags: pip install rosbags"


def is_bag(path: str | Path) -> bool:
    """Whether ``path`` looks like a ROS 2 bag: an ``.mcap`` file, or a bag folder.

    A bag folder has a ``metadata.yaml`` or ``.db3``/``.mcap`` files.
    """
    p = Path(path)
    if p.is_file():
        return p.suffix.lower() == ".mcap"
    if p.is_dir():
        return (p / "metadata.yaml").is_file() or any(p.glob("*.db3")) or any(p.glob("*.mcap"))
    return False


def _rosbags() -> Any:
    try:
        import rosbags.highlevel
        import rosbags.typesys
    except ImportError:  # pragma: no cover - rosbags is a dependency
        raise TrialError(INSTALL_HINT) from None
    return rosbags


def _stamp_ns(msg: Any) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def _check_bag_files(path: Path) -> None:
    """Refuse a bag whose files are not regular files (a FIFO blocks the reader) or too large.

    Raises:
        TrialError: a FIFO, device or folder where a bag file should be, or more bytes than
            the memory available can hold.
    """
    files = [path] if not path.is_dir() else sorted(path.iterdir())
    total = 0
    try:
        for f in files:
            if f.is_dir() and f != path:
                continue            # sub-folders are not read by the bag reader
            total += check_regular_file(f).st_size
        check_memory(float(total) * BYTES_PER_INPUT_BYTE, f"{path}: reading "
                     f"{human_bytes(total)} of bag")
    except OSError as exc:
        raise TrialError(f"cannot read the ROS 2 bag ({exc.filename}: {exc})",
                         path=str(path)) from None


def read_bag_joint_states(path: str | Path, topic: str = DEFAULT_TOPIC
                          ) -> tuple[np.ndarray, np.ndarray, list[dict[str, float]]]:
    """The JointState messages of one topic: stamps, record times (int ns), name → position.

    Raises:
        TrialError: not a readable bag, no such topic, or the topic is not JointState.
    """
    rb = _rosbags()
    p = Path(path)
    store = rb.typesys.get_typestore(rb.typesys.Stores.ROS2_HUMBLE)
    _check_bag_files(p)
    stamps: list[int] = []
    recorded: list[int] = []
    positions: list[dict[str, float]] = []
    try:
        with rb.highlevel.AnyReader([p], default_typestore=store) as reader:
            cons = [c for c in reader.connections if c.topic == topic]
            if not cons:
                have = ", ".join(sorted({f"{c.topic} ({c.msgtype})"
                                         for c in reader.connections})) or "none"
                raise TrialError(f"no topic {topic!r} in the bag (topics: {have}); --topic "
                                 f"names another", path=str(p))
            wrong = [c.msgtype for c in cons if c.msgtype != JOINT_STATE]
            if wrong:
                raise TrialError(f"topic {topic!r} carries {wrong[0]}, expected {JOINT_STATE}",
                                 path=str(p))
            for k, (con, t_rec, raw) in enumerate(reader.messages(connections=cons)):
                msg = reader.deserialize(raw, con.msgtype)
                names = list(msg.name)
                pos = np.asarray(msg.position, dtype=float).reshape(-1)
                if len(names) != pos.size:
                    raise TrialError(f"message {k + 1} on {topic}: {len(names)} joint names but "
                                     f"{pos.size} positions", path=str(p))
                if k >= limits.MAX_TRIAL_SAMPLES:
                    check_trial_samples(k + 1, f"{p}: topic {topic}")
                stamps.append(_stamp_ns(msg))
                recorded.append(int(t_rec))
                positions.append(dict(zip(names, pos.tolist(), strict=True)))
    except (TrialError, ResourceError):
        raise
    except Exception as exc:  # rosbags raises its own errors, plus OSError/KeyError/ValueError
        raise TrialError(f"cannot read the ROS 2 bag ({type(exc).__name__}: {exc})"[:300],
                         path=str(p)) from None
    return (np.array(stamps, dtype=np.int64), np.array(recorded, dtype=np.int64), positions)


def read_bag(path: str | Path, *, side: str, device: Device | None = None,
             l_init: float | None = None, topic: str | None = None,
             log_map: str | Path | LogMap | None = None) -> Trial:
    """One arm's trial from a ROS 2 bag of ``sensor_msgs/msg/JointState``.

    Args:
        path: a bag folder (sqlite3 or mcap storage) or a bare ``.mcap`` file.
        side: ``right`` or ``left``.
        device: the device (default: the packaged one); its measurement joints are looked up
            by name.
        l_init: initial interface length, m (``None``: the device's).
        topic: the JointState topic (default ``/joint_states``).
        log_map: a bag map (its path, or a :class:`~exodesign.trial.logmap.LogMap` parsed
            with ``for_bag=True``): the arm's readings are the joints it names, in its units;
            ``None``: the device's measurement joints, SI.

    Returns:
        The trial (time from 0 s), with ``setting`` from the adjustment joints the bag has
        (axes it lacks are centred; ``None`` when it has none).

    Raises:
        TrialError: unreadable bag, missing topic or joint (named), a non-finite position,
            non-increasing stamps, readings outside the joint limits, an adjustment joint that
            moves during the trial.
    """
    if side not in ("right", "left"):
        raise TrialError(f"side must be 'right' or 'left', got {side!r}", path=str(path))
    arm: Side = side  # type: ignore[assignment]
    dev = device if device is not None else Device.default()
    name = DEFAULT_TOPIC if topic is None else topic
    source = str(path)
    channels, shoulder = _mapped_channels(log_map, arm)
    stamps, recorded, msgs = read_bag_joint_states(path, name)
    if len(msgs) < MIN_TRIAL_SAMPLES:
        raise TrialError(f"too few JointState messages on {name}: {len(msgs)}, need at least "
                         f"{MIN_TRIAL_SAMPLES}", path=source)
    chain = dev.arms[dev.require_side(arm)]
    joints = ({"phi": chain.phi, "theta": chain.theta, "dl": chain.slide} if channels is None
              else {k: c.column for k, c in channels.items()})
    values = {k: np.empty(len(msgs)) for k in joints}
    for i, msg in enumerate(msgs):
        for key, joint in joints.items():
            v = msg.get(joint)
            if v is None:
                via = "" if channels is None else ", as the map says"
                raise TrialError(f"message {i + 1} on {name} has no joint {joint!r} (the "
                                 f"{side} arm's {key}{via}; it has "
                                 f"{', '.join(msg) or 'none'})", path=source)
            if not math.isfinite(v):
                raise TrialError(f"message {i + 1} on {name}: joint {joint!r} position {v!r} "
                                 f"is not finite", path=source)
            values[key][i] = v
    if channels is not None:
        values = {k: channels[k].to_si(v, CHANNEL_UNITS[k][channels[k].unit])
                  for k, v in values.items()}
    ns = stamps if np.any(stamps != 0) else recorded
    t = (ns - ns.min()) * 1e-9
    order = np.argsort(t, kind="stable")
    if np.any(order != np.arange(order.size)):
        warnings.warn(f"{source}: messages on {name} are not in stamp order; sorted by stamp",
                      TrialWarning, stacklevel=2)
        t = t[order]
        values = {k: v[order] for k, v in values.items()}
        msgs = [msgs[i] for i in order]
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise TrialError(f"message {i + 1} on {name}: header stamp {t[i]:.9f} s repeats the "
                         f"previous one", path=source)
    lines = list(range(1, len(msgs) + 1))
    table = _Table({"time_s": t, "phi_deg": np.degrees(values["phi"]),
                    "theta_deg": np.degrees(values["theta"]), "dl_mm": values["dl"] * 1e3},
                   lines, {})
    try:
        _check_limits(table, dev, arm, source)
    except TrialError as exc:  # say "message", not "row"
        raise TrialError(str(exc).replace(f"{source}, row", f"{source}, message")) from None
    _suspicious(table, source)
    return Trial(side=arm, time=t - t[0], phi=values["phi"], theta=values["theta"],
                 d_l=values["dl"], l_init=None if l_init is None else float(l_init),
                 setting=_setting(dev, msgs, source), shoulder=shoulder)


def _mapped_channels(log_map: str | Path | LogMap | None, side: Side
                     ) -> tuple[dict[str, Channel] | None, str | None]:
    """The map's ``phi``/``theta``/``dl`` channels of ``side`` and its ``shoulder``.

    ``(None, None)`` without a map.
    """
    if log_map is None:
        return None, None
    lm = log_map if isinstance(log_map, LogMap) else load_log_map(log_map, for_bag=True)
    if not lm.for_bag:
        raise TrialError("this map was read for a device log; read a bag's map with "
                         "for_bag=True", path=lm.path)
    if side not in lm.arms:
        have = ", ".join(f"[log.{s}]" for s in lm.arms)
        raise TrialError(f"no [log.{side}] table for the {side} arm (the map has {have})",
                         path=lm.path)
    return dict(lm.arms[side]), lm.shoulder


def _setting(device: Device, msgs: Sequence[Mapping[str, float]], source: str
             ) -> dict[str, float] | None:
    found: dict[str, float] = {}
    for axis in device.axes:
        vals = np.array([m[axis.joint] for m in msgs if axis.joint in m], dtype=float)
        if vals.size == 0:
            continue
        if not np.all(np.isfinite(vals)):
            raise TrialError(f"adjustment joint {axis.joint!r} has a non-finite position",
                             path=source)
        if np.ptp(vals) > SETTING_TOL:
            raise TrialError(f"adjustment joint {axis.joint!r} moves during the trial (range "
                             f"{axis.to_display(float(vals.min())):g} to "
                             f"{axis.to_display(float(vals.max())):g} {axis.unit}); a trial "
                             f"must be recorded at one setting", path=source)
        found[axis.name] = float(np.median(vals))
    if not found:
        return None
    try:
        return device.check_setting(found)
    except DeviceError as exc:  # a joint position outside its axis's range
        raise TrialError(f"setting from the adjustment joints: {exc}", path=source) from None


def write_joint_states_bag(path: str | Path, trials: Mapping[str, Trial], *,
                           device: Device | None = None, storage: str = "sqlite3",
                           setting: Mapping[str, float] | None = None,
                           extra_joints: Sequence[str] = (), reverse_order: bool = False,
                           topic: str = DEFAULT_TOPIC, start_s: float = 1.7e9) -> Path:
    """Write trials as a ROS 2 bag of JointState messages (for tests, examples, studies).

    One message per sample (trials of both arms must share their sample times); positions in
    SI. ``storage`` is ``sqlite3``, ``mcap`` (a bag folder) or ``mcap-file`` (the folder's one
    ``.mcap`` file is returned). ``setting`` (axis → SI) adds the adjustment joints;
    ``extra_joints`` adds joints at 0; ``reverse_order`` reverses the joint order.

    Returns:
        The bag folder, or the ``.mcap`` file for ``mcap-file``.
    """
    rb = _rosbags()
    from rosbags.rosbag2 import StoragePlugin, Writer

    dev = device if device is not None else Device.default()
    store = rb.typesys.get_typestore(rb.typesys.Stores.ROS2_HUMBLE)
    JointState = store.types[JOINT_STATE]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP,
              "mcap-file": StoragePlugin.MCAP}[storage]
    arms = list(trials.items())
    time = arms[0][1].time
    for _, tr in arms:
        if tr.time.shape != time.shape or np.any(tr.time != time):
            raise TrialError("the trials of a bag must share their sample times")
    fixed = [(dev.axis(n).joint, float(v)) for n, v in (setting or {}).items()]
    out = Path(path)
    start_ns = round(start_s * 1e9)
    with Writer(out, version=9, storage_plugin=plugin) as writer:
        con = writer.add_connection(topic, JOINT_STATE, typestore=store)
        for k, t in enumerate(time):
            names: list[str] = []
            pos: list[float] = []
            for side, tr in arms:
                ch = dev.arms[side]  # type: ignore[index]
                names += [ch.theta, ch.phi, ch.slide]
                pos += [float(tr.theta[k]), float(tr.phi[k]), float(tr.d_l[k])]
            names += [j for j, _ in fixed] + list(extra_joints)
            pos += [v for _, v in fixed] + [0.0] * len(extra_joints)
            if reverse_order:
                names, pos = names[::-1], pos[::-1]
            stamp_ns = start_ns + round(float(t) * 1e9)
            sec, nanosec = divmod(stamp_ns, 1_000_000_000)
            msg = JointState(header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=""),
                             name=names, position=np.array(pos), velocity=np.zeros(0),
                             effort=np.zeros(0))
            writer.write(con, stamp_ns, store.serialize_cdr(msg, JOINT_STATE))
    if storage == "mcap-file":
        return next(out.glob("*.mcap"))
    return out
