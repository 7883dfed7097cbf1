r"""Accommodation: one setting within the ranges for every listed shoulder of a person.

For subject :math:`i` with listed shoulders :math:`S_i` (one or both sides) and human CORs
:math:`h_{is}` in the torso frame, the best worst-side misalignment over the ranges
:math:`[L, U]` (and, on stepped axes, the notches) is

.. math::

    m_i = \min_{L \le q \le U} \; \max_{s \in S_i} \lVert o_{0s} + A_s q - h_{is} \rVert ,

and the subject is accommodated when :math:`m_i \le` tolerance. For axis-aligned sliders
(:class:`~exodesign.device.affine.Separable`) the per-side axes decouple into one clip
per coordinate (the nearest notch on a stepped axis), and the one shared axis ``t`` leaves a
1-D problem per person, :math:`\min_t \max_s C_s + (e_s - a_s t)^2`: the maximum of two
parabolas, whose minimiser is a parabola vertex, a crossing point or a bound (a convex
function's best notch is one of the two around it). Evaluating the candidates is exact and
vectorised over people. A general ``A`` goes through :mod:`exodesign.redesign.general`, a device
with rotary axes through adjust's exact notch search (:mod:`exodesign.redesign.rotary`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.device import SIDES, Device
from exodesign.device.affine import AffineKcf, Separable
from exodesign.exceptions import PopulationError
from exodesign.population import Population, SubjectTable, relative_weights
from exodesign.redesign.general import GeneralSolver
from exodesign.redesign.ranges import Ranges, snap
from exodesign.redesign.rotary import RotarySolver
from exodesign.typing import BoolArray, FloatArray

TIE = 1e-12   # m: a misalignment this close above the tolerance still counts as within it
EVALUATIONS_KEPT = 8
"""Accommodations by the last ranges evaluated that :meth:`Accommodator.evaluate` keeps
within :meth:`Accommodator.remembering`."""


@dataclass(frozen=True, eq=False)
class Accommodation:
    """Accommodation of a population by some ranges.

    Attributes:
        ranges: the ranges evaluated.
        tolerance: the allowed misalignment, m.
        misalignment: best worst-side misalignment per subject over the ranges, m, (m,).
        setting: a setting achieving it, per subject, SI, (m, n_axes).
        accommodated: ``misalignment <= tolerance`` per subject, (m,).
        weight: per-subject weights, (m,).
    """

    ranges: Ranges
    tolerance: float
    misalignment: FloatArray
    setting: FloatArray
    accommodated: BoolArray
    weight: FloatArray

    @property
    def fraction(self) -> float:
        """Weighted fraction of subjects accommodated."""
        return fraction(self.accommodated, self.weight)

    @property
    def n_accommodated(self) -> int:
        """Number of subjects accommodated (unweighted)."""
        return int(self.accommodated.sum())


def fraction(mask: BoolArray, weight: FloatArray) -> float:
    """Weighted fraction of ``mask`` (0 for no subjects)."""
    w = relative_weights(weight)
    total = float(w.sum())
    return float(w[mask].sum() / total) if total > 0 else 0.0


class Accommodator:
    """A population against a device: exact, vectorised accommodation for any ranges.

    Args:
        device: the device (or its :class:`AffineKcf`).
        population: the shoulders (or their per-subject table).
        tolerance: allowed misalignment, m (> 0).
    """

    def __init__(self, device: Device | AffineKcf, population: Population | SubjectTable,
                 tolerance: float) -> None:
        rotary = isinstance(device, Device) and not device.is_affine
        self._rotary = RotarySolver(device) if isinstance(device, Device) and rotary else None
        if isinstance(device, AffineKcf):
            self.kcf = device
        else:
            self.kcf = AffineKcf.linearised(device) if rotary else AffineKcf.from_device(device)
        self.subjects = population.subjects if isinstance(population, Population) else population
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise PopulationError(f"tolerance must be a positive length, got {tolerance!r} m")
        if self.subjects.n == 0:
            raise PopulationError("the population has no subjects")
        self.tolerance = float(tolerance)
        self.present = self.subjects.present
        if isinstance(device, Device):
            lacking = [k for k, s in enumerate(SIDES) if not device.has_side(s)
                       and self.present[:, k].any()]
            if lacking:
                side = SIDES[lacking[0]]
                raise PopulationError(
                    f"the population lists {side} shoulders but {device.path} has no {side} "
                    f"arm; keep the device's side (Population.select_sides)")
        #: per-subject weights rescaled to mean 1 (only ratios matter; keeps the MILP's
        #: coefficients and the tie tolerances at the scale of a head count).
        self.weight = relative_weights(self.subjects.weight)
        #: human COR relative to the KCF origin at q = 0, (m, 2, 3); 0 where absent.
        self.target = np.where(self.present[..., None],
                               np.nan_to_num(self.subjects.cor) - self.kcf.origin0, 0.0)
        self._general = None if self.kcf.separable is not None or self._rotary is not None \
            else _general_solver(self)

    @property
    def has_rotary(self) -> bool:
        """Whether the device has rotary axes (solved by adjust's notch search)."""
        return self._rotary is not None

    @property
    def reach(self) -> FloatArray:
        """How far each bound may grow when ranges are "unlimited", SI per axis.

        :data:`~exodesign.redesign.stops.REACH`-like 1 m for affine devices; on a device with
        rotary axes the finite reach of :mod:`~exodesign.redesign.rotary`.
        """
        if self._rotary is not None:
            return self._rotary.reach.copy()
        return np.full(self.kcf.n_axes, 1.0)

    def origins(self, q: npt.ArrayLike) -> FloatArray:
        """Exact KCF origins (m', 2, 3), torso frame, m, for settings (m', n), SI."""
        qa = np.atleast_2d(np.asarray(q, dtype=float))
        if self._rotary is not None:
            return self._rotary.origins(qa)
        return self.kcf.origin(qa)

    @property
    def n(self) -> int:
        """Number of subjects."""
        return self.subjects.n

    def with_cors(self, cor: npt.ArrayLike) -> Accommodator:
        """The same population and device with other COR positions (m, 2, 3), torso frame, m.

        For adjusting to *estimated* CORs (:mod:`~exodesign.redesign.measurement`): absent
        shoulders stay absent whatever ``cor`` holds there.
        """
        c = np.asarray(cor, dtype=float)
        if c.shape != self.target.shape:
            raise PopulationError(f"with_cors: expected shape {self.target.shape}, got {c.shape}")
        other = copy.copy(self)
        other.__dict__.pop("_cache", None)              # answers for the other CORs differ
        other.target = np.where(self.present[..., None], np.nan_to_num(c) - self.kcf.origin0,
                                0.0)
        other._general = None if self.kcf.separable is not None or self._rotary is not None \
            else _general_solver(other)
        return other

    def ranges(self) -> Ranges:
        """The device's own ranges."""
        return Ranges.of(self.kcf)

    def evaluate(self, ranges: Ranges | None = None) -> Accommodation:
        """Accommodation of every subject by ``ranges`` (default: the device's).

        Within :meth:`remembering`, the last few answers are kept (their arrays read-only).
        """
        r = snap(self.kcf, ranges or self.ranges())
        cache: dict[tuple[bytes, bytes], Accommodation] | None = self.__dict__.get("_cache")
        key = (r.lower.tobytes(), r.upper.tobytes())
        if cache is not None and key in cache:
            return cache[key]
        mis, q = self.best(r.lower, r.upper)
        out = Accommodation(ranges=r, tolerance=self.tolerance, misalignment=mis, setting=q,
                            accommodated=mis <= self.tolerance + TIE, weight=self.weight)
        if cache is not None:
            for a in (mis, q, out.accommodated):
                a.setflags(write=False)
            if len(cache) >= EVALUATIONS_KEPT:
                cache.pop(next(iter(cache)))
            cache[key] = out
        return out

    @contextmanager
    def remembering(self) -> Iterator[None]:
        """Within: :meth:`evaluate` keeps its last :data:`EVALUATIONS_KEPT` answers.

        A study asks for the device's ranges (and the unlimited ones) several times over.
        """
        self.__dict__["_cache"] = {}
        try:
            yield
        finally:
            self.__dict__.pop("_cache", None)

    def fraction(self, ranges: Ranges | None = None) -> float:
        """Weighted fraction of subjects accommodated by ``ranges``."""
        return self.evaluate(ranges).fraction

    def accommodated(self, lower: npt.ArrayLike, upper: npt.ArrayLike,
                     rows: npt.ArrayLike | None = None) -> BoolArray:
        """Accommodated flags for bounds (n,) or per subject (m', n) on notches, of ``rows``."""
        mis, _ = self.best(lower, upper, rows, within=self.within)
        return mis <= self.tolerance + TIE

    @property
    def within(self) -> float:
        """The misalignment, m, up to which :meth:`accommodated` needs exact answers."""
        return self.tolerance + 2 * TIE

    def best(self, lower: npt.ArrayLike, upper: npt.ArrayLike,
             rows: npt.ArrayLike | None = None, continuous: bool = False,
             within: float | None = None) -> tuple[FloatArray, FloatArray]:
        """Best worst-side misalignment (m',) and a setting achieving it (m', n).

        Args:
            lower: lower bounds, m, (n,) or per subject (m', n); on the notch grid.
            upper: upper bounds, same shape rules.
            rows: indices (or mask) of the subjects to evaluate; all by default.
            continuous: ignore the notches (every axis continuous); a device with rotary axes
                is always solved on its notches.
            within: only misalignments up to this matter, m: the notch searches of general
                and rotary devices skip every notch worse, and a subject with none gets a
                value above it (``inf`` or ``within`` itself) and an arbitrary setting.
                Exact at and below ``within``.
        """
        idx = np.arange(self.n) if rows is None else np.arange(self.n)[np.asarray(rows)]
        lo = np.asarray(lower, dtype=float)
        hi = np.asarray(upper, dtype=float)
        if self._rotary is not None:
            n = self.kcf.n_axes
            return self._rotary(self.target[idx] + self.kcf.origin0, self.present[idx],
                                np.broadcast_to(lo, (idx.size, n)),
                                np.broadcast_to(hi, (idx.size, n)), within)
        if self._general is not None:
            return self._general(idx, lo, hi, continuous, within)
        assert self.kcf.separable is not None
        step = np.zeros(self.kcf.n_axes) if continuous else self.kcf.step
        return _best_separable(self.target[idx], self.present[idx], lo, hi,
                               self.kcf.separable, step)


def _best_1d(u: FloatArray, lo: FloatArray, hi: FloatArray, step: float) -> FloatArray:
    """The setting in ``[lo, hi]`` (on notches ``lo + k step`` when stepped) nearest ``u``."""
    if step <= 0:
        return np.clip(u, lo, hi)
    k = np.clip(np.rint((u - lo) / step), 0.0, np.rint((hi - lo) / step))
    return lo + k * step


def _best_separable(d: FloatArray, present: BoolArray, lo: FloatArray, hi: FloatArray,
                    sep: Separable, step: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Closed-form exact accommodation for axis-aligned sliders (see the module docstring)."""
    m = d.shape[0]
    n = step.size
    lo = np.broadcast_to(lo, (m, n))
    hi = np.broadcast_to(hi, (m, n))
    q = 0.5 * (lo + hi)
    for j in range(n):                      # a notch nearest the centre for unused axes
        q[:, j] = _best_1d(q[:, j], lo[:, j], hi[:, j], float(step[j]))
    resid = d.copy()                        # per side and coordinate, after per-side axes
    k = sep.shared
    for s in range(2):
        for j in range(n):
            c = int(sep.coord[s, j])
            if c < 0 or j == k:
                continue
            coef = float(sep.coef[s, j])
            qj = _best_1d(d[:, s, c] / coef, lo[:, j], hi[:, j], float(step[j]))
            q[:, j] = np.where(present[:, s], qj, q[:, j])
            resid[:, s, c] -= coef * qj
    if k is None:
        sq = np.where(present, np.einsum("msc,msc->ms", resid, resid), -np.inf)
        return np.sqrt(np.maximum(sq.max(axis=1), 0.0)), q
    cs = sep.coord[:, k]
    a: FloatArray = sep.coef[:, k]
    e = np.stack([d[:, 0, cs[0]], d[:, 1, cs[1]]], axis=1)          # (m, 2)
    for s in range(2):
        resid[:, s, cs[s]] = 0.0
    C = np.einsum("msc,msc->ms", resid, resid)                      # (m, 2)

    def worst(t: FloatArray) -> FloatArray:
        """Maximum over present sides of C_s + (e_s - a_s t)^2, for t of shape (m, K)."""
        terms = C[:, :, None] + (e[:, :, None] - a[None, :, None] * t[:, None, :]) ** 2
        return np.where(present[:, :, None], terms, -np.inf).max(axis=1)

    tl, th = lo[:, k], hi[:, k]
    alpha = a[0] ** 2 - a[1] ** 2
    beta = -2.0 * (a[0] * e[:, 0] - a[1] * e[:, 1])
    gamma = e[:, 0] ** 2 - e[:, 1] ** 2 + C[:, 0] - C[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        if abs(alpha) <= 1e-15:
            roots = [np.where(np.abs(beta) > 0, -gamma / beta, np.nan)]
        else:
            disc = np.sqrt(beta ** 2 - 4 * alpha * gamma)
            roots = [(-beta - disc) / (2 * alpha), (-beta + disc) / (2 * alpha)]
    cand = np.stack([e[:, 0] / a[0], e[:, 1] / a[1], *roots, tl, th], axis=1)
    cand = np.clip(np.where(np.isfinite(cand), cand, tl[:, None]), tl[:, None], th[:, None])
    f = worst(cand)
    best = np.argmin(f, axis=1)
    t = cand[np.arange(m), best]
    if step[k] > 0:
        top = np.rint((th - tl) / step[k])
        kf = np.clip(np.floor((t - tl) / step[k]), 0.0, top)
        pair = tl[:, None] + np.stack([kf, np.minimum(kf + 1.0, top)], axis=1) * step[k]
        f = worst(pair)
        t = pair[np.arange(m), np.argmin(f, axis=1)]
    q[:, k] = t
    fbest = worst(t[:, None])[:, 0]
    return np.sqrt(np.maximum(fbest, 0.0)), q


def _general_solver(acc: Accommodator) -> GeneralSolver:

    return GeneralSolver(acc.kcf, acc.target, acc.present, acc.tolerance)
