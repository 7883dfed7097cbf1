"""Arm directions on the unit sphere: the start frame protocols are written in, and paths.

A protocol describes the human arm's direction ``w`` (unit vector from the shoulder COR to the
contact point, in the arm's KCF) over normalised time ``s`` in [0, 1]. It is written relative to
an :class:`ArmFrame` at the start (calibration) pose:

- ``start`` is the arm direction at the start pose, ``w0 = (P0 - c) / r``;
- ``up`` is the unit tangent at ``w0`` in which the device's ``phi`` (elevation) grows;
- ``forward`` completes the tangent plane, oriented as growing ``theta`` (forward swing);
- ``phi_axis`` is the DOF I axis direction at the start pose (for the planar protocol).

A tangent vector ``a * up + b * forward`` (rad) maps to a direction by the exponential map of
the sphere at ``w0``: ``w = cos(rho) w0 + sin(rho) v / rho`` with ``v = a up + b forward`` and
``rho = |v|`` the angle between ``w`` and ``w0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from exodesign.device.chain import rotate
from exodesign.exceptions import SimulationError
from exodesign.typing import FloatArray, IntArray


def _unit(v: FloatArray, what: str) -> FloatArray:
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-12:
        raise SimulationError(f"{what} is degenerate (zero length)")
    return np.asarray(v, dtype=float) / n


@dataclass(frozen=True)
class ArmFrame:
    """Directions at the start pose, in the KCF (all unit vectors).

    Attributes:
        start: arm direction ``w0`` at the start pose (COR → contact point).
        up: tangent at ``w0`` in which ``phi`` grows (perpendicular to ``start``).
        forward: tangent at ``w0`` completing the frame, oriented as growing ``theta``.
        phi_axis: DOF I rotation axis at the start pose (a positive rotation raises ``phi``).
    """

    start: FloatArray
    up: FloatArray
    forward: FloatArray
    phi_axis: FloatArray

    @classmethod
    def from_tangents(cls, start: npt.ArrayLike, d_phi: npt.ArrayLike, d_theta: npt.ArrayLike,
                      phi_axis: npt.ArrayLike) -> ArmFrame:
        """The frame from the start direction and the device's tangent vectors there.

        Args:
            start: arm direction at the start pose (any length > 0).
            d_phi: derivative of the contact point with respect to ``phi`` (any scale).
            d_theta: derivative with respect to ``theta``; only its sign along ``forward``
                is used (it may vanish at the gimbal poles).
            phi_axis: the DOF I axis direction.
        """
        w0 = _unit(np.asarray(start, float), "the start direction")
        g = np.asarray(d_phi, float)
        up = _unit(g - (g @ w0) * w0, "the elevation tangent at the start pose")
        fwd = np.cross(w0, up)
        if float(np.asarray(d_theta, float) @ fwd) < 0:
            fwd = -fwd
        return cls(start=w0, up=up, forward=fwd,
                   phi_axis=_unit(np.asarray(phi_axis, float), "the DOF I axis"))

    def direction(self, up_rad: npt.ArrayLike, forward_rad: npt.ArrayLike) -> FloatArray:
        """Directions (n, 3) from tangent coordinates (rad) by the exponential map at ``start``."""
        a = np.atleast_1d(np.asarray(up_rad, float))
        b = np.atleast_1d(np.asarray(forward_rad, float))
        a, b = np.broadcast_arrays(a, b)
        v = a[:, None] * self.up + b[:, None] * self.forward
        rho = np.hypot(a, b)
        safe = np.where(rho > 0, rho, 1.0)
        w = np.cos(rho)[:, None] * self.start + (np.sin(rho) / safe)[:, None] * v
        return w / np.linalg.norm(w, axis=1, keepdims=True)

    def polar(self, rho_rad: npt.ArrayLike, psi_rad: npt.ArrayLike) -> FloatArray:
        """Directions at angle ``rho`` from ``start`` and azimuth ``psi`` (rad).

        The azimuth is measured from ``up`` toward ``forward``.
        """
        rho = np.asarray(rho_rad, float)
        psi = np.asarray(psi_rad, float)
        return self.direction(rho * np.cos(psi), rho * np.sin(psi))

    def about_phi_axis(self, angle_rad: npt.ArrayLike) -> FloatArray:
        """``start`` rotated about ``phi_axis`` by ``angle`` (n,) rad: one rotation axis only."""
        ang = np.atleast_1d(np.asarray(angle_rad, float))
        return rotate(self.phi_axis, ang, np.broadcast_to(self.start, (ang.size, 3)).copy())


class Motion(NamedTuple):
    """What a protocol generates: arm directions and the segment each sample belongs to.

    Attributes:
        directions: unit arm directions (n, 3) in the KCF.
        segment: segment index per sample (n,); ``-1`` marks transitions between segments,
            ``0`` everywhere for single-segment protocols.
    """

    directions: FloatArray
    segment: IntArray


def slerp_path(waypoints: FloatArray, s: FloatArray) -> tuple[FloatArray, IntArray]:
    """Directions along great-circle arcs through ``waypoints`` (k, 3) at constant angular speed.

    Args:
        waypoints: unit directions (k >= 2), visited in order.
        s: normalised times in [0, 1] (n,).

    Returns:
        The directions (n, 3) and, per sample, the index of the arc it lies on.
    """
    W = np.asarray(waypoints, float)
    cos = np.clip(np.einsum("ij,ij->i", W[:-1], W[1:]), -1.0, 1.0)
    arc = np.arccos(cos)
    if np.any(np.pi - arc < 1e-9):
        raise SimulationError("two consecutive waypoints are antipodal: the arc is undefined")
    total = float(arc.sum())
    cum = np.concatenate([[0.0], np.cumsum(arc)])
    pos = np.clip(np.asarray(s, float), 0.0, 1.0) * total
    k = np.clip(np.searchsorted(cum, pos, side="right") - 1, 0, len(arc) - 1)
    out = np.empty((pos.size, 3))
    for i in np.unique(k):
        m = k == i
        if arc[i] < 1e-12:
            out[m] = W[i]
            continue
        f = ((pos[m] - cum[i]) / arc[i])[:, None]
        a = arc[i]
        out[m] = (np.sin((1 - f) * a) * W[i] + np.sin(f * a) * W[i + 1]) / np.sin(a)
    return out / np.linalg.norm(out, axis=1, keepdims=True), k.astype(np.int64)
