"""Functional joint centres from marker trajectories: SCoRE, SARA and per-marker spheres.

All three work in the proximal segment's frame (origin O, x towards X, xy-plane through Y),
where the proximal segment stands still and the distal markers move about the joint.

* **SCoRE** (symmetrical centre of rotation estimation, Ehrig et al. 2006, J Biomech 39:2798):
  the point fixed in both segments, ``c ≈ R_t c_d + d_t`` for the distal cluster's poses
  ``(R_t, d_t)``, solved as one linear least-squares problem for ``c`` (proximal) and ``c_d``
  (distal); the centre is the mean of ``c`` and the distal-side estimates ``R_t c_d + d_t``.
* **SARA** (symmetrical axis of rotation approach, Ehrig et al. 2007, J Biomech 40:2150): the
  same system's near-null direction is the functional axis of a hinge-like motion; the centre
  reported is the axis point nearest the distal markers' mean position.
* **sphere**: a sphere fitted to each distal marker's path (algebraic start, then geometric
  least squares); the centre is the mean of the per-marker centres, their scatter is reported.

The uncertainty is a delete-a-block jackknife over :data:`N_BLOCKS` contiguous blocks of
frames, so that time-correlated errors (skin motion) within a block count; systematic errors
that every block shares (a skin-motion bias) are not in it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from exodesign.cor.covariance import block_edges, hotelling_scale
from exodesign.exceptions import MocapError
from exodesign.mocap.frames import cluster_poses
from exodesign.typing import FloatArray, IntArray

METHODS = ("score", "sara", "sphere")
N_BLOCKS = 10
MIN_FRAMES = 3 * N_BLOCKS
MIN_ROTATION_DEG = 10.0
"""Least rotation of the distal cluster (from its mean pose) for a joint centre."""
SINGULAR_RATIO = 1e-6
"""Below this ratio the motion is a pure hinge (or planar paths): no centre, an error."""
SARA_HINGE_RATIO = 0.05
"""SARA warns when that ratio is at least this: the motion is not hinge-like, its smallest
singular direction is no axis (a ball-joint motion determines a centre: SCoRE)."""
HINGE_RATIO = 0.05
"""SCoRE warns when the smallest singular value of its system over the next is below this:
the motion is nearly a hinge and the centre along the axis is poorly determined."""


@dataclass(frozen=True)
class JointCentre:
    """A functional joint centre in the proximal frame (SI).

    Attributes:
        method: ``score``, ``sara`` or ``sphere``.
        centre: (3,) m.
        covariance: (3, 3) m², block-jackknife covariance of ``centre``.
        n_frames: frames used.
        rms_residual: RMS misfit of the method's model, m.
        axis: SARA's axis direction (3,), unit, else ``None``.
        marker_centres: sphere: marker name → its sphere centre (3,) m.
        marker_radii: sphere: marker name → its sphere radius, m.
        warnings: what the user should know.
    """

    method: str
    centre: FloatArray
    covariance: FloatArray
    n_frames: int
    rms_residual: float
    axis: FloatArray | None = None
    marker_centres: dict[str, FloatArray] = field(default_factory=dict)
    marker_radii: dict[str, float] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """The ``mocap --json`` object (mm)."""
        def mm(v: FloatArray) -> list[float]:
            return [round(float(x) * 1e3, 6) + 0.0 for x in v]

        out: dict[str, Any] = {
            "method": self.method,
            "centre_mm": mm(self.centre),
            "centre_cov_mm2": [[round(float(x) * 1e6, 9) + 0.0 for x in row]
                               for row in self.covariance],
            "centre_sd_mm": mm(np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))),
            "n_frames": self.n_frames,
            "rms_residual_mm": round(self.rms_residual * 1e3, 6),
        }
        if self.axis is not None:
            out["axis"] = [round(float(x), 9) + 0.0 for x in self.axis]
        if self.marker_centres:
            cs = np.array(list(self.marker_centres.values()))
            out["marker_centres_mm"] = {k: mm(v) for k, v in self.marker_centres.items()}
            out["marker_radii_mm"] = {k: round(v * 1e3, 6) for k, v in self.marker_radii.items()}
            out["marker_scatter_mm"] = mm(cs.std(axis=0, ddof=1) if len(cs) > 1
                                          else np.zeros(3))
        out["warnings"] = list(self.warnings)
        return out


def _system(R: FloatArray, d: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``[I, -R_t] [c; c_d] = d_t`` stacked over frames: A (3n, 6), b (3n,)."""
    n = R.shape[0]
    A = np.zeros((n, 3, 6))
    A[:, :, :3] = np.eye(3)
    A[:, :, 3:] = -R
    return A.reshape(3 * n, 6), d.reshape(3 * n)


def _score(R: FloatArray, d: FloatArray) -> tuple[FloatArray, float, float]:
    A, b = _system(R, d)
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    distal = np.einsum("nij,j->ni", R, x[3:]) + d
    centre = 0.5 * (x[:3] + distal.mean(axis=0))
    sv = np.linalg.svd(A, compute_uv=False)
    rms = float(np.sqrt(np.mean(np.sum((x[:3] - distal) ** 2, axis=1))))
    return centre, rms, float(sv[-1] / sv[-2])


def _sara_ratio(R: FloatArray, d: FloatArray) -> float:
    """Smallest over next-smallest singular value of the system: small for a hinge."""
    sv = np.linalg.svd(_system(R, d)[0], compute_uv=False)
    return float(sv[-1] / sv[-2])


def _sara(R: FloatArray, d: FloatArray, target: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    A, b = _system(R, d)
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = s[:-1]
    x = Vt[:-1].T @ ((U[:, :-1].T @ b) / keep)
    a = Vt[-1, :3]
    if np.linalg.norm(a) < 1e-9:
        raise MocapError("SARA: no axis (the smallest-singular direction does not move the "
                         "proximal point)")
    a = a / np.linalg.norm(a)
    # The axis in the proximal frame passes through x[:3] with direction a (Ehrig 2007).
    p0 = x[:3]
    centre = p0 + a * float(a @ (target - p0))
    if a[np.argmax(np.abs(a))] < 0:
        a = -a
    distal = np.einsum("nij,j->ni", R, x[3:]) + d
    rms = float(np.sqrt(np.mean(np.sum(np.cross(distal - p0, a) ** 2, axis=1))))
    return centre, a, rms


def fit_sphere(points: FloatArray) -> tuple[FloatArray, float, float]:
    """Sphere through points (n, 3), m: ``(centre, radius, rms_residual)``.

    Algebraic (linear) start, then geometric least squares on the distances.
    """
    P = points
    A = np.column_stack([2 * P, np.ones(len(P))])
    sol, *_ = np.linalg.lstsq(A, np.sum(P ** 2, axis=1), rcond=None)
    c0 = sol[:3]
    res = least_squares(lambda c: np.linalg.norm(P - c, axis=1)
                        - np.linalg.norm(P - c, axis=1).mean(), c0, method="lm")
    c = res.x
    r = np.linalg.norm(P - c, axis=1)
    return c, float(r.mean()), float(np.sqrt(np.mean((r - r.mean()) ** 2)))


def _blocks(n: int) -> list[IntArray]:
    edges = block_edges(n, N_BLOCKS)
    return [np.r_[0:edges[b], edges[b + 1]:n] for b in range(N_BLOCKS)]


def _jackknife(estimate: Callable[[IntArray], FloatArray], n: int) -> FloatArray:
    """Delete-a-block jackknife covariance, Hotelling-scaled.

    The factor for its ``N_BLOCKS − 1`` degrees of freedom makes its 95 % χ² ellipsoid mean
    what ``fit``'s does (:func:`exodesign.cor.covariance.hotelling_scale`).
    """
    est = np.array([estimate(keep) for keep in _blocks(n)])
    dev = est - est.mean(axis=0)
    k = est.shape[1] if est.ndim == 2 else 1
    return hotelling_scale(k, N_BLOCKS - 1) * (N_BLOCKS - 1) / N_BLOCKS * dev.T @ dev


def joint_centre(distal: FloatArray, names: tuple[str, ...], method: str = "score"
                 ) -> JointCentre:
    """The functional joint centre of distal markers given in the proximal frame.

    Args:
        distal: distal marker trajectories (n, k, 3), m, in the proximal frame; frames with a
            missing marker must already be removed.
        names: the k marker names.
        method: ``score`` (default), ``sara`` or ``sphere``.

    Raises:
        MocapError: an unknown method, too few frames or markers, too little rotation.
    """
    if method not in METHODS:
        raise MocapError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    n, k = distal.shape[:2]
    if n < MIN_FRAMES:
        raise MocapError(f"too few complete frames: {n}, need at least {MIN_FRAMES}")
    notes: list[str] = []
    if method == "sphere":
        for j in range(k):
            sv = np.linalg.svd(distal[:, j] - distal[:, j].mean(axis=0), compute_uv=False)
            ratio = float(sv[2] / sv[1]) if sv[1] > 0 else 0.0
            if ratio < SINGULAR_RATIO:
                raise MocapError(f"marker {names[j]!r} moves on a plane (a hinge motion): a "
                                 f"sphere has no centre; --method sara gives the axis")
            if ratio < HINGE_RATIO:
                notes.append(f"marker {names[j]!r} moves nearly on a plane (ratio "
                             f"{ratio:.3g}): its sphere centre is poorly determined")
        per = [fit_sphere(distal[:, j]) for j in range(k)]
        centres = {names[j]: per[j][0] for j in range(k)}
        radii = {names[j]: per[j][1] for j in range(k)}
        centre = np.mean([p[0] for p in per], axis=0)
        cov = _jackknife(lambda keep: np.mean([fit_sphere(distal[keep, j])[0]
                                               for j in range(k)], axis=0), n)
        rms = float(np.sqrt(np.mean([p[2] ** 2 for p in per])))
        return JointCentre("sphere", centre, cov, n, rms, marker_centres=centres,
                           marker_radii=radii, warnings=tuple(notes))
    R, d, _ = cluster_poses(distal)
    angles = np.degrees(np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    if float(angles.max()) < MIN_ROTATION_DEG:
        raise MocapError(f"the distal markers rotate by at most {angles.max():.1f} deg from "
                         f"their mean pose; a joint centre needs at least "
                         f"{MIN_ROTATION_DEG:g} deg of motion")
    if method == "score":
        centre, rms, ratio = _score(R, d)
        if ratio < SINGULAR_RATIO:
            raise MocapError("the motion is a pure hinge: SCoRE has no centre (any point on "
                             "the axis fits); --method sara gives the axis")
        if ratio < HINGE_RATIO:
            notes.append(f"the motion is close to a hinge (singular value ratio {ratio:.3g}): "
                         f"the centre along the axis is poorly determined; --method sara gives "
                         f"the axis")
        cov = _jackknife(lambda keep: _score(R[keep], d[keep])[0], n)
        return JointCentre("score", centre, cov, n, rms, warnings=tuple(notes))
    ratio = _sara_ratio(R, d)
    if ratio >= SARA_HINGE_RATIO:
        notes.append(f"the motion is not hinge-like (singular value ratio {ratio:.3g} >= "
                     f"{SARA_HINGE_RATIO:g}): SARA's axis is not determined and its centre is "
                     f"arbitrary along it; use --method score for a ball-joint motion")
    target = distal.reshape(-1, 3).mean(axis=0)
    centre, axis, rms = _sara(R, d, target)
    cov = _jackknife(lambda keep: _sara(R[keep], d[keep], target)[0], n)
    return JointCentre("sara", centre, cov, n, rms, axis=axis, warnings=tuple(notes))
