"""What Pinocchio derives from a device's URDF, cached beside the spec for a fast start-up.

Building a :class:`~exodesign.device.Device` imports Pinocchio, parses the URDF and checks the
chains (``docs/frames.md``); a trial fit then needs only the result: the adjustment axes, each
arm's measurement chain (:class:`~exodesign.device.chain.ArmChain`, the closed-form kinematics
the fit evaluates) and its reading limits. ``NAME.kinematics.json`` beside ``NAME.toml`` holds
that result, written by :func:`write_cache` from a full Pinocchio build, with a fingerprint of
the spec's and the URDF's bytes. :func:`read_cache` returns it only when both files still have
those bytes; otherwise (an edited URDF, another device) the device is built by Pinocchio as
before. Pinocchio stays the model of record: the cache is its output, a test rebuilds it and
compares every number (``tests/test_device_cache.py``), and anything that needs the full
model (KCF poses, Jacobians, the 3-D view) loads Pinocchio when first asked.

Regenerate after editing a packaged device: ``python -m exodesign.device.cache``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from exodesign.device.chain import ArmChain
from exodesign.device.spec import SIDES, AdjustmentAxis, DeviceSpec, Side
from exodesign.exceptions import DeviceError

if TYPE_CHECKING:
    from exodesign.device.model import Device

CACHE_FORMAT = 1
_CHAIN_ARRAYS = ("A_R", "A_t", "axis_theta", "B_R", "B_t", "axis_phi", "C_R", "C_t",
                 "axis_slide", "D_t")


@dataclass(frozen=True)
class DerivedGeometry:
    """What a Pinocchio build of a device derives (SI; indices into the Pinocchio model).

    Attributes:
        axes: the adjustment axes, in spec order.
        axis_q: each axis's index in the configuration vector.
        axis_v: each axis's index in the velocity vector.
        chains: each arm's measurement chain.
        reading_limits: each arm's joint limits of ``phi``, ``theta`` (rad) and ``slide`` (m).
        kcf_frame_id: each arm's KCF frame index.
    """

    axes: tuple[AdjustmentAxis, ...]
    axis_q: tuple[int, ...]
    axis_v: tuple[int, ...]
    chains: dict[Side, ArmChain]
    reading_limits: dict[Side, dict[str, tuple[float, float]]]
    kcf_frame_id: dict[Side, int]


def cache_path(spec_path: Path) -> Path:
    """Where the cache of the spec ``spec_path`` lives: ``NAME.kinematics.json`` beside it."""
    return spec_path.with_name(spec_path.stem + ".kinematics.json")


def fingerprint(spec: DeviceSpec) -> str:
    """SHA-256 over the spec's and the URDF's bytes (hex)."""
    digest = hashlib.sha256()
    for path in (spec.path, spec.urdf):
        data = Path(path).read_bytes()
        digest.update(len(data).to_bytes(8, "little"))
        digest.update(data)
    return digest.hexdigest()


def geometry_json(device: Device, spec: DeviceSpec) -> dict[str, Any]:
    """The cache document of a device built by Pinocchio (floats kept exactly by ``repr``)."""
    return {
        "format": CACHE_FORMAT,
        "fingerprint": fingerprint(spec),
        "axes": [{"name": a.name, "joint": a.joint, "label": a.label, "positive": a.positive,
                  "kind": a.kind, "lower": a.lower, "upper": a.upper, "step": a.step,
                  "scope": a.scope, "on_body": a.on_body} for a in device.axes],
        "axis_q": [int(i) for i in device._axis_q],
        "axis_v": [int(i) for i in device._axis_v],
        "chains": {s: {**{k: np.asarray(getattr(device.chain(s), k)).tolist()
                          for k in _CHAIN_ARRAYS},
                       "l_init": device.chain(s).l_init} for s in SIDES},
        "reading_limits": {s: {k: list(v) for k, v in device.reading_limits(s).items()}
                           for s in SIDES},
        "kcf_frame_id": {s: int(device._kcf_frame_id[s]) for s in SIDES},
    }


def _geometry(doc: dict[str, Any]) -> DerivedGeometry:
    chains = {s: ArmChain(**{k: np.array(doc["chains"][s][k], dtype=float)
                             for k in _CHAIN_ARRAYS},
                          l_init=float(doc["chains"][s]["l_init"])) for s in SIDES}
    return DerivedGeometry(
        axes=tuple(AdjustmentAxis(**a) for a in doc["axes"]),
        axis_q=tuple(int(i) for i in doc["axis_q"]), axis_v=tuple(int(i) for i in doc["axis_v"]),
        chains=chains,
        reading_limits={s: {k: (float(v[0]), float(v[1]))
                            for k, v in doc["reading_limits"][s].items()} for s in SIDES},
        kcf_frame_id={s: int(doc["kcf_frame_id"][s]) for s in SIDES})


def read_cache(spec: DeviceSpec) -> DerivedGeometry | None:
    """The cached geometry of ``spec``, or ``None`` (no cache, another format, changed files)."""
    path = cache_path(spec.path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("format") != CACHE_FORMAT or doc.get("fingerprint") != fingerprint(spec):
            return None
        return _geometry(doc)
    except (OSError, ValueError, KeyError, TypeError, AttributeError, DeviceError):
        return None  # unreadable or malformed: build with Pinocchio instead


def write_cache(spec_path: Path) -> Path:
    """Build the device of ``spec_path`` with Pinocchio and write its cache; returns the path."""
    from exodesign.device.model import Device
    from exodesign.device.spec import read_spec

    spec = read_spec(spec_path)
    device = Device(spec, use_cache=False)
    out = cache_path(spec.path)
    out.write_text(json.dumps(geometry_json(device, spec), indent=1) + "\n", encoding="utf-8")
    return out


if __name__ == "__main__":  # pragma: no cover - the maintainer's regeneration step
    from exodesign._resources import urdf_dir

    for toml in sorted(urdf_dir().glob("*.toml")):
        print(f"wrote {write_cache(toml)}")
