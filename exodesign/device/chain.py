"""The measurement chain of one arm (DOF II, DOF I, DOF A), vectorised over samples.

The fixed placements and joint axes are read from the Pinocchio model, so forward kinematics
here is Pinocchio's kinematics evaluated for many samples at once (tests check it against
``pinocchio.forwardKinematics``). A device with offset axes or an interface off the link axis
works unchanged.

For a reading ``(phi, theta, d)`` the interface position in the KCF is

    p = A0 [R_t(theta) (B_t + B_R R_p(phi) (C_t + C_R (a_s d + D_t)))] + a0

with ``A0, a0`` the KCF → DOF II placement, ``B`` DOF II → DOF I, ``C`` DOF I → DOF A,
``D`` DOF A → interface, and ``R_t``, ``R_p`` rotations about the joint axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exodesign.typing import FloatArray


def skew(axis: FloatArray) -> FloatArray:
    """The matrix ``K`` with ``K v = axis × v``."""
    return np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])


def rotate(axis: FloatArray, angle: FloatArray, v: FloatArray) -> FloatArray:
    """Rotate vectors ``v`` (n, 3) about a unit ``axis`` (3,) by ``angle`` (n,) rad (Rodrigues).

    Written out per component (the cross and dot products with a constant axis), which is
    faster than the matrix form for many samples.
    """
    c = np.cos(angle)
    s = np.sin(angle)
    x, y, z = np.ascontiguousarray(np.broadcast_to(v, (c.size, 3)).T)
    a0, a1, a2 = (float(a) for a in axis)
    k = (a0 * x + a1 * y + a2 * z) * (1.0 - c)
    out = np.empty((c.size, 3))
    out[:, 0] = x * c + (a1 * z - a2 * y) * s + a0 * k
    out[:, 1] = y * c + (a2 * x - a0 * z) * s + a1 * k
    out[:, 2] = z * c + (a0 * y - a1 * x) * s + a2 * k
    return out


@dataclass(frozen=True)
class ArmChain:
    """Fixed geometry of one arm's RRP chain, expressed from the KCF frame (SI).

    Attributes:
        A_R, A_t: KCF → DOF II joint frame placement.
        axis_theta: DOF II axis in its joint frame (unit).
        B_R, B_t: DOF II → DOF I joint frame placement.
        axis_phi: DOF I axis in its joint frame (unit).
        C_R, C_t: DOF I → DOF A joint frame placement.
        axis_slide: DOF A axis in its joint frame (unit).
        D_t: DOF A joint frame → interface frame origin.
        l_init: design initial length, m (the slide reading offset that ``l_init`` shifts).
    """

    A_R: FloatArray
    A_t: FloatArray
    axis_theta: FloatArray
    B_R: FloatArray
    B_t: FloatArray
    axis_phi: FloatArray
    C_R: FloatArray
    C_t: FloatArray
    axis_slide: FloatArray
    D_t: FloatArray
    l_init: float

    def points(self, phi: FloatArray, theta: FloatArray, d_l: FloatArray) -> FloatArray:
        """Interface positions (n, 3) in the KCF for readings (rad, rad, m)."""
        v = np.outer(d_l, self.axis_slide) + self.D_t
        v = v @ self.C_R.T + self.C_t
        v = rotate(self.axis_phi, phi, v)
        v = v @ self.B_R.T + self.B_t
        v = rotate(self.axis_theta, theta, v)
        return v @ self.A_R.T + self.A_t

    def points_and_jacobian(
        self, phi: FloatArray, theta: FloatArray, d_l: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Interface positions (n, 3) and their Jacobian (n, 3, 3) in the KCF.

        The Jacobian's columns are the derivatives with respect to ``phi`` (m/rad),
        ``theta`` (m/rad) and ``d_l`` (m/m), in that order: ``w × (p − o)`` for the revolute
        joints (axis ``w`` through ``o``), the slide's axis for DOF A.
        """
        n = phi.shape[0]

        def through_theta(v: FloatArray) -> FloatArray:
            """Vectors (n, 3) in the DOF II child frame → KCF."""
            return rotate(self.axis_theta, theta, v) @ self.A_R.T

        slide_in_phi = rotate(self.axis_phi, phi, np.broadcast_to(self.C_R @ self.axis_slide,
                                                                 (n, 3)))
        local = np.outer(d_l, self.axis_slide) + self.D_t
        in_phi = rotate(self.axis_phi, phi, local @ self.C_R.T + self.C_t)
        o_phi = through_theta(np.broadcast_to(self.B_t, (n, 3))) + self.A_t
        p = through_theta(in_phi @ self.B_R.T + self.B_t) + self.A_t
        w_phi = through_theta(np.broadcast_to(self.B_R @ self.axis_phi, (n, 3)))
        w_theta = self.A_R @ self.axis_theta
        jac = np.empty((n, 3, 3))
        jac[:, :, 0] = np.cross(w_phi, p - o_phi)
        jac[:, :, 1] = (p - self.A_t) @ skew(w_theta).T
        jac[:, :, 2] = through_theta(slide_in_phi @ self.B_R.T)
        return p, jac
