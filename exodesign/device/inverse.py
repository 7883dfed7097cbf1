"""The measurement chain inverted: the readings at which the interface reaches given points.

:meth:`exodesign.device.Device.readings` calls :func:`chain_readings`: a closed form for the
geometry of docs/frames.md (joint axes through the KCF origin, the interface on the link axis),
refined by Newton steps on the chain's Jacobian for any other geometry.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from exodesign.device.chain import ArmChain
from exodesign.device.spec import Side
from exodesign.exceptions import DeviceError
from exodesign.typing import FloatArray

_NEWTON_TOL_M = 1e-13


def chain_readings(chain: ArmChain, lim: Mapping[str, tuple[float, float]], side: Side,
                   points: npt.ArrayLike, l_init: float, shift: float
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The readings ``(phi, theta, d_l)`` (rad, rad, m) of ``chain`` that reach ``points`` (m).

    Args:
        chain: the arm's measurement chain.
        lim: its reading limits (``phi``, ``theta`` rad).
        side: the arm (the sign of the closed form, and the messages).
        points: (n, 3) contact points in the KCF, m.
        l_init: the design initial length, m.
        shift: the initial length used minus the design one, m.

    Raises:
        DeviceError: a point that is not finite or that the chain cannot reach.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    if not np.all(np.isfinite(P)):
        raise DeviceError(f"{side} arm: contact points must be finite numbers")
    sign = 1.0 if side == "right" else -1.0
    x = np.stack([
        np.arctan2(P[:, 1], np.hypot(P[:, 0], P[:, 2])),
        np.arctan2(P[:, 0], sign * P[:, 2]),
        np.linalg.norm(P, axis=1) - l_init - shift,
    ], axis=1)
    x, ok = _newton(chain, P, x, shift)
    outside = ((x[:, 0] < lim["phi"][0]) | (x[:, 0] > lim["phi"][1])
               | (x[:, 1] < lim["theta"][0]) | (x[:, 1] > lim["theta"][1]))
    if outside.any():
        # Over the top the same direction is also reached at (pi - phi, theta + pi).
        alt = x[outside].copy()
        alt[:, 0] = np.where(alt[:, 0] >= 0, np.pi, -np.pi) - alt[:, 0]
        alt[:, 1] = np.angle(np.exp(1j * (alt[:, 1] + np.pi)))
        alt, alt_ok = _newton(chain, P[outside], alt, shift)
        better = alt_ok & ((alt[:, 0] >= lim["phi"][0]) & (alt[:, 0] <= lim["phi"][1])
                           & (alt[:, 1] >= lim["theta"][0]) & (alt[:, 1] <= lim["theta"][1]))
        idx = np.flatnonzero(outside)[better]
        x[idx], ok[idx] = alt[better], True
    if not ok.all():
        worst = int(np.flatnonzero(~ok)[0])
        raise DeviceError(f"{side} arm: point #{worst} {np.round(P[worst] * 1e3, 3)} mm "
                          f"cannot be reached by the measurement chain")
    return x[:, 0].copy(), x[:, 1].copy(), x[:, 2].copy()


def _newton(chain: ArmChain, P: FloatArray, x: FloatArray, shift: float
            ) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """Newton steps from readings ``x`` (n, 3) towards points ``P``; returns x, converged."""
    x = x.copy()
    r = P - chain.points(x[:, 0], x[:, 1], x[:, 2] + shift)
    for _ in range(50):
        bad = np.linalg.norm(r, axis=1) > _NEWTON_TOL_M
        if not bad.any():
            break
        xb = x[bad]
        p, J = chain.points_and_jacobian(xb[:, 0], xb[:, 1], xb[:, 2] + shift)
        det = np.abs(np.linalg.det(J))
        solvable = det > 1e-12
        upd = np.zeros_like(xb)
        if solvable.any():
            upd[solvable] = np.linalg.solve(
                J[solvable], (P[bad][solvable] - p[solvable])[:, :, None])[:, :, 0]
        x[bad] += upd
        r = P - chain.points(x[:, 0], x[:, 1], x[:, 2] + shift)
    return x, np.linalg.norm(r, axis=1) <= _NEWTON_TOL_M
