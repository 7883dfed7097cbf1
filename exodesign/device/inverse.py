"""Readings from contact points: the inverse of one arm's measurement chain, within its limits.

A contact point is reached by two branches of the RRP chain (for the geometry of
docs/frames.md, ``(phi, theta)`` and ``(180° - phi, theta + 180°)``, the arm over the top), and
each angle again by whole turns. :func:`invert_chain` starts Newton's method on the chain's
Jacobian from the closed form of docs/frames.md (exact there, a first guess for offset or
non-orthogonal axes) and from the other branch's guess, turns each angle by whole turns into
its joint limits where it can, and returns per sample the branch inside the limits, of two
such the one with the smaller ``|phi|`` (the arm not over the top). A point no branch reaches
within the angle limits is an error naming the sample (or, with ``within_limits=False``, the
primary branch is returned as it is, for a caller that reports it in its own words).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from exodesign.device.chain import ArmChain
from exodesign.exceptions import DeviceError
from exodesign.typing import FloatArray

NEWTON_TOL_M = 1e-13
"""Largest point error of a converged reading, m."""
ANGLE_TOL_RAD = 1e-9
"""Slack on the angle limits (a reading on a limit, up to rounding, is within it)."""
MAX_STEP_RAD = 0.5
MAX_STEP_M = 0.05
_TURN = 2.0 * math.pi
_NEAR = [(p, t) for p in (-0.3, -0.1, 0.1, 0.3) for t in (-1.5, -0.8, -0.3, 0.0, 0.3, 0.8, 1.5)]
"""Offsets (phi, theta), rad, of the starts around a branch whose partner was not found."""


def newton(chain: ArmChain, P: FloatArray, x: FloatArray, shift: float
           ) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """Newton steps from readings ``x`` (n, 3) towards points ``P``; returns x, converged."""
    x = x.copy()
    r = P - chain.points(x[:, 0], x[:, 1], x[:, 2] + shift)
    for _ in range(80):
        bad = np.linalg.norm(r, axis=1) > NEWTON_TOL_M
        if not bad.any():
            break
        xb = x[bad]
        p, J = chain.points_and_jacobian(xb[:, 0], xb[:, 1], xb[:, 2] + shift)
        solvable = np.abs(np.linalg.det(J)) > 1e-12
        upd = np.zeros_like(xb)
        if solvable.any():
            upd[solvable] = np.linalg.solve(
                J[solvable], (P[bad][solvable] - p[solvable])[:, :, None])[:, :, 0]
        # A damped step (at most MAX_STEP_RAD of either angle, MAX_STEP_M of slide) stays on
        # the branch of its start instead of leaping to another one.
        big = np.maximum(np.abs(upd[:, :2]).max(axis=1) / MAX_STEP_RAD,
                         np.abs(upd[:, 2]) / MAX_STEP_M)
        x[bad] += upd / np.maximum(big, 1.0)[:, None]
        r = P - chain.points(x[:, 0], x[:, 1], x[:, 2] + shift)
    return x, np.linalg.norm(r, axis=1) <= NEWTON_TOL_M


def other_branch(chain: ArmChain, P: FloatArray, x: FloatArray, shift: float) -> FloatArray:
    """A guess (n, 3) at the second branch reaching ``P`` (n, 3), given the first, ``x`` (n, 3).

    The position along the DOF II axis does not depend on ``theta``; at the first branch's
    slide reading it is ``A cos(phi) + B sin(phi) + C`` in ``phi``, so the other ``phi`` with
    the same value is ``2 atan2(B, A) - phi``, and ``theta`` turns that pose onto ``P`` about
    the DOF II axis. Exact for intersecting axes with the interface on the link axis (any angle
    between the axes), a close start for Newton otherwise.
    """
    w = chain.A_R @ chain.axis_theta
    o = chain.A_t
    d = x[:, 2] + shift
    zero = np.zeros_like(d)

    def along(phi: FloatArray) -> FloatArray:
        return (chain.points(phi, zero, d) - o) @ w

    h0, h1, h2 = along(zero), along(zero + 0.5 * np.pi), along(zero + np.pi)
    a, c = 0.5 * (h0 - h2), 0.5 * (h0 + h2)
    b = h1 - c
    phi2 = 2.0 * np.arctan2(b, a) - x[:, 0]
    q = chain.points(phi2, zero, d) - o
    t = P - o
    q_perp = q - np.outer(q @ w, w)
    t_perp = t - np.outer(t @ w, w)
    sin = np.cross(q_perp, t_perp) @ w
    theta2 = np.arctan2(sin, np.einsum("ij,ij->i", q_perp, t_perp))
    return np.column_stack([np.angle(np.exp(1j * phi2)), theta2, x[:, 2]])


def into_limits(angle: FloatArray, lo: float, hi: float) -> FloatArray:
    """``angle`` turned by whole turns into ``[lo, hi]`` where it can be, else next to it (rad)."""
    up = lo + np.mod(angle - lo, _TURN)           # the first value >= lo
    down = up - _TURN                             # the last value < lo
    return np.where(up <= hi + ANGLE_TOL_RAD, up,
                    np.where(lo - down < up - hi, down, up))


def _inside(x: FloatArray, limits: dict[str, tuple[float, float]], length: float
            ) -> npt.NDArray[np.bool_]:
    """Which readings are admissible: angles within their limits, ``l_init + d_l > 0``.

    (The link turned round, with a negative length, reaches the same point.)
    """
    (plo, phi_hi), (tlo, thi) = limits["phi"], limits["theta"]
    return ((x[:, 0] >= plo - ANGLE_TOL_RAD) & (x[:, 0] <= phi_hi + ANGLE_TOL_RAD)
            & (x[:, 1] >= tlo - ANGLE_TOL_RAD) & (x[:, 1] <= thi + ANGLE_TOL_RAD)
            & (length + x[:, 2] > 0))


def _wrapped(x: FloatArray, limits: dict[str, tuple[float, float]]) -> FloatArray:
    out = x.copy()
    out[:, 0] = into_limits(x[:, 0], *limits["phi"])
    out[:, 1] = into_limits(x[:, 1], *limits["theta"])
    return out


def _seeds(limits: dict[str, tuple[float, float]], n: int = 5) -> list[FloatArray]:
    """Starting angles ``(phi, theta)`` spread over the limits (for points the guesses miss)."""
    phis = np.linspace(*limits["phi"], n)
    thetas = np.linspace(*limits["theta"], n)
    return [np.array([p, t]) for p in phis for t in thetas]


def _choose(found: list[tuple[FloatArray, npt.NDArray[np.bool_]]],
            limits: dict[str, tuple[float, float]], length: float) -> FloatArray:
    """Per sample, the best converged candidate (n, 3).

    Of the admissible ones, one with the slide within its limits if any, then the smallest
    ``|phi|``; without one, the first converged candidate (the primary branch if converged).
    """
    cands = np.stack([c for c, _ in found])                    # (k, n, 3)
    conv = np.stack([c_ok for _, c_ok in found])               # (k, n)
    inside = conv & np.stack([_inside(c, limits, length) for c, _ in found])
    slo, shi = limits["slide"]
    off_slide = (cands[:, :, 2] < slo - 1e-12) | (cands[:, :, 2] > shi + 1e-12)
    score = np.where(inside, np.abs(cands[:, :, 0]) + 10.0 * off_slide, np.inf)
    best = np.argmin(score, axis=0)          # ties: the earliest (the primary first)
    fallback = np.argmax(conv, axis=0)
    pick = np.where(np.isfinite(score.min(axis=0)), best, fallback)
    return cands[pick, np.arange(cands.shape[1])]


def invert_chain(chain: ArmChain, limits: dict[str, tuple[float, float]], P: FloatArray,
                 guess: FloatArray, shift: float, *, within_limits: bool = True,
                 label: str = "") -> FloatArray:
    """Readings (n, 3) ``(phi, theta, d_l)`` (rad, rad, m) that put the interface at ``P``.

    Args:
        chain: the arm's measurement chain.
        limits: its reading limits (``phi``, ``theta`` rad).
        P: contact points (n, 3) in the KCF, m.
        guess: first readings (n, 3), e.g. the closed form of docs/frames.md.
        shift: ``l_init`` minus the design ``l_init``, m (added to the slide).
        within_limits: refuse a point reached only outside the angle limits.
        label: what to call the arm in messages (``right arm``).

    Raises:
        DeviceError: a point the chain cannot reach; with ``within_limits``, a point reached
            only by angle readings outside the joint limits (names the sample and the point).
    """
    x, ok = newton(chain, P, guess, shift)
    alt, alt_ok = newton(chain, P, other_branch(chain, P, x, shift), shift)
    found = [(_wrapped(x, limits), ok), (_wrapped(alt, limits), alt_ok)]
    length = chain.l_init + shift
    xw, aw = found[0][0], found[1][0]
    adm = [c_ok & _inside(c, limits, length) for c, c_ok in found]
    other = alt_ok & (length + aw[:, 2] > 0) & (np.abs(xw - aw).max(axis=1) > 1e-7)
    # Seed across the limits where neither guess is admissible, or where the second guess
    # found no second branch (near the singular pose it falls back onto the first, or onto
    # the link turned round).
    lost = ~(adm[0] | adm[1]) | ~other
    for seed in _seeds(limits) if lost.any() else []:
        idx = np.flatnonzero(lost)
        start = np.column_stack([np.tile(seed, (idx.size, 1)), guess[idx, 2]])
        more, more_ok = newton(chain, P[idx], start, shift)
        cand, cand_ok = x.copy(), np.zeros_like(ok)
        cand[idx], cand_ok[idx] = _wrapped(more, limits), more_ok
        found.append((cand, cand_ok))
        new = more_ok & _inside(cand[idx], limits, length)
        if adm[0].any():     # a second admissible branch, distinct from the first
            new &= ~adm[0][idx] | (np.abs(cand[idx] - xw[idx]).max(axis=1) > 1e-7)
        lost[idx[new]] = False
        if not lost.any():
            break
    best = _choose(found, limits, length)
    # The chosen branch's partner (a seed may have found the arm over the top first) ...
    partner, partner_ok = newton(chain, P, other_branch(chain, P, best, shift), shift)
    partner = _wrapped(partner, limits)
    found.append((partner, partner_ok))
    # ... and, where that fell back onto the chosen one (near the pose where the two branches
    # meet), starts around it.
    alone = ~(partner_ok & (np.abs(partner - best).max(axis=1) > 1e-7))
    for d_phi, d_theta in _NEAR if alone.any() else []:
        idx = np.flatnonzero(alone)
        more, more_ok = newton(chain, P[idx], best[idx] + [d_phi, d_theta, 0.0], shift)
        cand, cand_ok = best.copy(), np.zeros_like(ok)
        cand[idx], cand_ok[idx] = _wrapped(more, limits), more_ok
        found.append((cand, cand_ok))
        alone[idx[more_ok & (np.abs(cand[idx] - best[idx]).max(axis=1) > 1e-7)]] = False
        if not alone.any():
            break
    x = _choose(found, limits, length)
    reached = np.any([c_ok for _, c_ok in found], axis=0)
    where = f"{label}: " if label else ""
    if not reached.all():
        i = int(np.flatnonzero(~reached)[0])
        raise DeviceError(f"{where}point #{i} {np.round(P[i] * 1e3, 3)} mm cannot be reached by "
                          f"the measurement chain")
    if within_limits:
        outside = ~_inside(x, limits, length)
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            (plo, phi_hi), (tlo, thi) = limits["phi"], limits["theta"]
            raise DeviceError(
                f"{where}point #{i} {np.round(P[i] * 1e3, 3)} mm is reached only at readings "
                f"outside the joint limits (phi {math.degrees(x[i, 0]):.2f} deg, theta "
                f"{math.degrees(x[i, 1]):.2f} deg; limits phi [{math.degrees(plo):.1f}, "
                f"{math.degrees(phi_hi):.1f}], theta [{math.degrees(tlo):.1f}, "
                f"{math.degrees(thi):.1f}] deg)")
    return x
