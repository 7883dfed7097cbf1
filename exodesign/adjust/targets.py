"""The targets of an adjustment: the human CORs moved into the torso frame.

A fit gives each COR in its side's KCF at the current setting ``q0``. The KCF pose at ``q0``
(Pinocchio forward kinematics, :meth:`Device.kcf_pose`) takes it to the torso frame, where it
stays put while the device is adjusted:

    h = o(q0) + R(q0) c,    Σ_torso = R Σ Rᵀ,    observable directions R B.

The KCF is parallel to the torso for the default device (``R = I``), not for a device with a
rotary adjustment. The misalignment after a new setting ``q`` is ``o(q) - h``; its norm does not
depend on the frame it is expressed in.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.adjust.cors import Cor
from exodesign.device import Device, Side
from exodesign.typing import FloatArray


@dataclass(frozen=True)
class SideTargets:
    """The CORs of one side in the torso frame, for ``n`` shoulders at once (SI).

    Attributes:
        side: ``right`` or ``left``.
        h: (n, k, 3) COR positions in the torso frame, m (``n = 1`` for one recommendation).
        proj: (k, 3, 3) projector onto each COR's observable directions (torso frame).
        hold: (k, 3, 3) projector onto each COR's unobservable directions (zero when none).
        cov: (k, 3, 3) covariances in the torso frame, m², or ``None`` when a COR lacks one.
        labels: what messages call each COR.
    """

    side: Side
    h: FloatArray
    proj: FloatArray
    hold: FloatArray
    cov: FloatArray | None
    labels: tuple[str, ...]

    @property
    def n_cors(self) -> int:
        """Number of CORs of this side (``k``)."""
        return int(self.h.shape[1])

    @property
    def partial(self) -> bool:
        """Whether some COR of this side is only partly observable."""
        return bool(np.any(np.abs(self.hold) > 0))

    @classmethod
    def from_torso(cls, side: Side, h: npt.ArrayLike) -> SideTargets:
        """Fully observable targets without covariance from torso-frame CORs (n, 3) or (n, k, 3)."""
        arr = np.asarray(h, dtype=float)
        if arr.ndim == 2:
            arr = arr[:, None, :]
        k = arr.shape[1]
        return cls(side=side, h=arr, proj=np.broadcast_to(np.eye(3), (k, 3, 3)).copy(),
                   hold=np.zeros((k, 3, 3)), cov=None,
                   labels=tuple(f"{side} COR #{i + 1}" for i in range(k)))


def side_targets(device: Device, side: Side, cors: tuple[Cor, ...],
                 setting: Mapping[str, float]) -> SideTargets:
    """Targets of one side from CORs given in its KCF at the (validated, SI) ``setting``."""
    pose = device.kcf_pose(setting)[device.require_side(side)]
    R = np.asarray(pose.rotation)
    o = np.asarray(pose.translation)
    h = np.stack([o + R @ c.position for c in cors])[None]
    proj = np.empty((len(cors), 3, 3))
    hold = np.zeros((len(cors), 3, 3))
    for i, c in enumerate(cors):
        if c.observable is None:
            proj[i] = np.eye(3)
        else:
            b = R @ c.observable
            proj[i] = b @ b.T
            hold[i] = np.eye(3) - proj[i]
    cov = None
    if all(c.covariance is not None for c in cors):
        cov = np.stack([R @ np.asarray(c.covariance) @ R.T for c in cors])
    return SideTargets(side=side, h=h, proj=proj, hold=hold, cov=cov,
                       labels=tuple(c.label for c in cors))
