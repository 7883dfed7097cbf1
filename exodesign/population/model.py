"""The Population: shoulder CORs of a set of people in the torso frame (SI inside).

A population is a list of shoulders, one row per arm of a person: subject id, side and the
glenohumeral centre of rotation (COR) in the ``torso`` frame (X anterior, Y superior, Z right),
plus optional per-subject columns such as ``sex`` or ``weight``. Accommodation is decided per
*subject* (one setting for every listed shoulder of a person), so the population also offers a
per-subject view, :class:`SubjectTable`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import numpy.typing as npt

from exodesign.device import SIDES
from exodesign.exceptions import PopulationError
from exodesign.typing import BoolArray, FloatArray

StrArray = npt.NDArray[np.str_]

WEIGHT_COLUMN = "weight"
MAX_COR_MM = 2000.0
"""Largest shoulder-COR coordinate accepted in the torso frame, mm: a shoulder 2 m from the
torso origin is a unit or frame mistake, and the redesign's search reaches only so far."""


@dataclass(frozen=True, eq=False)
class SubjectTable:
    """A population seen per subject (person).

    Attributes:
        ids: subject ids in order of first appearance, shape (m,).
        cor: COR of each subject's shoulders, torso frame, m, shape (m, 2, 3); index 1 is the
            side in :data:`~exodesign.device.SIDES` order (0 right, 1 left); NaN where absent.
        present: which shoulders are listed, shape (m, 2).
        weight: per-subject weight (1 unless a ``weight`` column says otherwise), shape (m,).
        attrs: per-subject values of the optional columns (text), each shape (m,).
    """

    ids: StrArray
    cor: FloatArray
    present: BoolArray
    weight: FloatArray
    attrs: Mapping[str, StrArray]

    @property
    def n(self) -> int:
        """Number of subjects."""
        return int(self.ids.size)

    def fraction(self, mask: npt.ArrayLike) -> float:
        """Weighted fraction of subjects where ``mask`` is true (0 for an empty table)."""
        m = np.asarray(mask, dtype=bool)
        w = relative_weights(self.weight)
        total = float(w.sum())
        return float(w[m].sum() / total) if total > 0 else 0.0


@dataclass(frozen=True, eq=False)
class Population:
    """Shoulder CORs, one row per shoulder (one arm of one person).

    Attributes:
        subject: subject id per shoulder, shape (n,).
        side: ``right`` or ``left`` per shoulder, shape (n,).
        cor: COR in the torso frame, m, shape (n, 3).
        columns: optional columns (``sex``, ``weight``, ...) per shoulder as text, each (n,);
            values must agree between the shoulders of one subject.
        source: where the population came from (a file path, ``ANSUR II model ...``).
    """

    subject: StrArray
    side: StrArray
    cor: FloatArray
    columns: Mapping[str, StrArray] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self) -> None:
        subject = np.asarray(self.subject).astype(str).reshape(-1)
        side = np.asarray(self.side).astype(str).reshape(-1)
        cor = np.asarray(self.cor, dtype=float)
        n = subject.size
        if cor.shape != (n, 3):
            raise PopulationError(f"{self._where()}cor must have shape ({n}, 3), got {cor.shape}")
        if side.shape != (n,):
            raise PopulationError(f"{self._where()}side must have {n} entries, got {side.size}")
        bad = ~np.isin(side, SIDES)
        if bad.any():
            i = int(np.argmax(bad))
            raise PopulationError(f"{self._where()}shoulder #{i + 1}: side must be 'right' or "
                                  f"'left', got {side[i]!r}")
        if not np.all(np.isfinite(cor)):
            i = int(np.argmax(~np.all(np.isfinite(cor), axis=1)))
            raise PopulationError(f"{self._where()}shoulder #{i + 1}: COR is not finite")
        if np.any(np.abs(cor) > MAX_COR_MM * 1e-3):
            i = int(np.argmax(np.any(np.abs(cor) > MAX_COR_MM * 1e-3, axis=1)))
            raise PopulationError(f"{self._where()}shoulder #{i + 1}: COR "
                                  f"{np.round(cor[i] * 1e3, 3).tolist()} mm is beyond "
                                  f"±{MAX_COR_MM:g} mm of the torso origin")
        empty = np.char.str_len(subject) == 0
        if empty.any():
            raise PopulationError(f"{self._where()}shoulder #{int(np.argmax(empty)) + 1}: "
                                  f"empty subject id")
        keys = np.char.add(np.char.add(subject, "\x1f"), side)
        uniq, _, counts = np.unique(keys, return_index=True, return_counts=True)
        if (counts > 1).any():
            k = uniq[counts > 1][0]
            s, sd = str(k).split("\x1f")
            raise PopulationError(f"{self._where()}subject {s!r} has more than one {sd} shoulder")
        cols = {}
        for name, values in self.columns.items():
            v = np.asarray(values).astype(str).reshape(-1)
            if v.shape != (n,):
                raise PopulationError(f"{self._where()}column {name!r} must have {n} entries, "
                                      f"got {v.size}")
            cols[str(name)] = v
        object.__setattr__(self, "subject", subject)
        object.__setattr__(self, "side", side)
        object.__setattr__(self, "cor", cor)
        object.__setattr__(self, "columns", cols)
        if WEIGHT_COLUMN in cols:
            _parse_weights(cols[WEIGHT_COLUMN], self._where())
        self._check_subject_columns()

    def _where(self) -> str:
        return f"{self.source}: " if self.source else ""

    def _check_subject_columns(self) -> None:
        _, inverse = np.unique(self.subject, return_inverse=True)
        for name, v in self.columns.items():
            first: dict[int, str] = {}
            for i, (k, value) in enumerate(zip(inverse.tolist(), v.tolist(), strict=True)):
                if first.setdefault(k, value) != value:
                    raise PopulationError(
                        f"{self._where()}subject {self.subject[i]!r}: column {name!r} is "
                        f"{first[k]!r} on one shoulder and {value!r} on the other")

    @property
    def n_shoulders(self) -> int:
        """Number of shoulders (rows)."""
        return int(self.subject.size)

    @property
    def n_subjects(self) -> int:
        """Number of subjects (people)."""
        return self.subjects.n

    @cached_property
    def subjects(self) -> SubjectTable:
        """The per-subject view (ids in order of first appearance)."""
        ids, first, inverse = np.unique(self.subject, return_index=True, return_inverse=True)
        order = np.argsort(first, kind="stable")
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        k = rank[inverse]                       # subject index of each shoulder
        m = ids.size
        cor = np.full((m, 2, 3), np.nan)
        present = np.zeros((m, 2), dtype=bool)
        s = (self.side == SIDES[1]).astype(int)
        cor[k, s] = self.cor
        present[k, s] = True
        rows = first[order]                     # a representative row per subject
        attrs = {name: v[rows] for name, v in self.columns.items()}
        weight = (_parse_weights(attrs[WEIGHT_COLUMN], self._where())
                  if WEIGHT_COLUMN in attrs else np.ones(m))
        return SubjectTable(ids=ids[order], cor=cor, present=present, weight=weight,
                            attrs={n: v for n, v in attrs.items() if n != WEIGHT_COLUMN})

    def select_subjects(self, mask: npt.ArrayLike, source: str | None = None) -> Population:
        """The population restricted to the subjects where ``mask`` (shape (m,)) is true."""
        keep_ids = self.subjects.ids[np.asarray(mask, dtype=bool)]
        rows = np.isin(self.subject, keep_ids)
        return Population(subject=self.subject[rows], side=self.side[rows], cor=self.cor[rows],
                          columns={n: v[rows] for n, v in self.columns.items()},
                          source=self.source if source is None else source)

    def select_sides(self, sides: tuple[str, ...]) -> Population:
        """The shoulder rows of ``sides`` only (subjects left with no row drop out)."""
        rows = np.isin(self.side, sides)
        return Population(subject=self.subject[rows], side=self.side[rows], cor=self.cor[rows],
                          columns={n: v[rows] for n, v in self.columns.items()},
                          source=self.source)

    def where(self, column: str, value: str) -> Population:
        """The subjects whose optional ``column`` equals ``value`` (e.g. ``sex`` = ``female``)."""
        if column not in self.subjects.attrs:
            raise PopulationError(f"{self._where()}no column {column!r}; optional columns are "
                                  f"{', '.join(sorted(self.subjects.attrs)) or 'none'}")
        return self.select_subjects(self.subjects.attrs[column] == value,
                                    source=f"{self.source} [{column}={value}]")


def relative_weights(weight: npt.ArrayLike) -> FloatArray:
    """Per-subject weights rescaled to a mean of 1: only their ratios mean anything.

    A weight column of ``1e-9`` or ``1e100`` everywhere is the same population as no weights
    at all; rescaling (by the largest weight first, so that nothing overflows) keeps sums,
    tie tolerances and solver coefficients at the scale of a head count.
    """
    w = np.asarray(weight, dtype=float)
    if w.size == 0:
        return w.copy()
    top = float(np.max(w))
    if not (math.isfinite(top) and top > 0):
        return w.copy()
    w = w / top
    return w / float(np.mean(w))


def _parse_weights(values: StrArray, where: str) -> FloatArray:
    out = np.empty(values.size)
    for i, text in enumerate(values.tolist()):
        try:
            w = float(text)
        except ValueError:
            raise PopulationError(f"{where}column {WEIGHT_COLUMN!r}: {text!r} is not a "
                                  f"number") from None
        if not (math.isfinite(w) and w > 0):
            raise PopulationError(f"{where}column {WEIGHT_COLUMN!r}: weights must be finite "
                                  f"and > 0, got {text!r}")
        out[i] = w
    return out
