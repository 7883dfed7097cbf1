"""The error-source interface, the values sources act on, and composite error models.

A simulated trial passes through four stages, and every error source acts on one of them:

1. ``calibration`` — what the trial *states* versus the truth (the true ``l_init``);
2. ``human`` — the shoulder's motion: COR migration, soft tissue (:class:`HumanMotion`);
3. ``mechanism`` — the device between the contact point and its sensors (backlash, play);
4. ``sensor`` — the readings themselves (zero offsets, noise, ADC quantisation).

Sources are applied in the order of their class attribute ``order`` (stage by stage, then as
listed). Each source draws from its own random stream, derived from the trial seed, the
source's ``kind`` and its occurrence, so adding a source to a model does not change the
realisation of the others (a study can switch backlash on and keep the same noise).
"""

from __future__ import annotations

import zlib
from abc import ABC
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np

from exodesign.exceptions import SimulationError
from exodesign.typing import FloatArray

Stage = Literal["calibration", "human", "mechanism", "sensor"]


class Readings(NamedTuple):
    """Joint readings over a trial: ``phi``, ``theta`` (rad) and ``d_l`` (m), each (n,)."""

    phi: FloatArray
    theta: FloatArray
    d_l: FloatArray


@dataclass(frozen=True)
class HumanMotion:
    """The human side over a trial, in the arm's KCF (SI).

    Attributes:
        time: sample times (n,), s.
        directions: unit arm directions (n, 3), COR → contact point.
        cor: the COR at every sample (n, 3), m (constant unless it migrates).
        radius: COR-to-contact distance at every sample (n,), m (constant unless tissue
            yields or the contact slips).
        torso_to_kcf: rotation (3, 3) taking torso-frame vectors into the KCF.
        side: ``right`` or ``left`` (``lateral`` is +Z on the right, -Z on the left).
        start: the arm direction at the start (calibration) pose (3,).
    """

    time: FloatArray
    directions: FloatArray
    cor: FloatArray
    radius: FloatArray
    torso_to_kcf: FloatArray
    side: str
    start: FloatArray

    @property
    def contact(self) -> FloatArray:
        """Contact points (n, 3), m: ``cor + radius × direction``."""
        return self.cor + self.radius[:, None] * self.directions

    def anatomical(self, anterior: float, superior: float, lateral: float) -> FloatArray:
        """A torso-frame vector given as (anterior, superior, lateral) parts, in the KCF."""
        sign = 1.0 if self.side == "right" else -1.0
        return self.torso_to_kcf @ np.array([anterior, superior, sign * lateral])


@dataclass(frozen=True)
class ErrorSource(ABC):
    """One source of error, with named magnitudes in display units (degrees, mm).

    Subclasses override the hook of their stage; the others leave the trial unchanged.
    Realised random values (a drawn offset, the true ``l_init``) go into ``notes`` and end up
    in the trial's ground truth.
    """

    kind: ClassVar[str]
    order: ClassVar[int]
    stage: ClassVar[Stage]

    def true_l_init(self, l_init: float, rng: np.random.Generator, notes: dict[str, Any]
                    ) -> float:
        """The true initial length (m) given the stated one (calibration stage)."""
        return l_init

    def perturb_human(self, motion: HumanMotion, rng: np.random.Generator,
                      notes: dict[str, Any]) -> HumanMotion:
        """The human motion with this source's effect (human stage)."""
        return motion

    def perturb_readings(self, readings: Readings, time: FloatArray, rng: np.random.Generator,
                         notes: dict[str, Any]) -> Readings:
        """The readings with this source's effect (mechanism and sensor stages)."""
        return readings

    def params(self) -> dict[str, Any]:
        """This source's kind and magnitudes (display units), for the ground truth."""
        return {"kind": self.kind, **asdict(self)}

    def stated_zero_sd_deg(self) -> float | None:
        """The sensor zero tolerance (SD, degrees) a trial record states for this source.

        ``None`` for sources that say nothing about the zeros. A lab knows how well it set
        the zeros, not the offset itself; the simulator writes what the sources state into the
        trial (:attr:`~exodesign.trial.Trial.zero_sd`), as such a record would.
        """
        return None


def check_magnitude(source: str, name: str, value: float, *, signed: bool = False) -> None:
    """Raise unless ``value`` is a finite number (and >= 0 unless ``signed``)."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and np.isfinite(value)
    if not ok or (not signed and value < 0):
        want = "a finite number" if signed else "a finite number >= 0"
        raise SimulationError(f"error source {source!r}: {name} must be {want}, got {value!r}")


def check_positive(source: str, name: str, value: float) -> None:
    """Raise unless ``value`` is a finite number > 0 (a time constant, a duration)."""
    check_magnitude(source, name, value)
    if value <= 0:
        raise SimulationError(f"error source {source!r}: {name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class ErrorModel:
    """A named composition of error sources.

    Attributes:
        name: the model's name (a preset name, or a composition such as ``noise+backlash``).
        sources: the sources, in any order (they are applied by stage, see the module doc).
        description: one line saying what it models.
    """

    name: str
    sources: tuple[ErrorSource, ...] = ()
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        for s in self.sources:
            if not isinstance(s, ErrorSource):
                raise SimulationError(f"error model {self.name!r}: {s!r} is not an error source")
        object.__setattr__(self, "sources", tuple(self.sources))

    def __add__(self, other: ErrorModel | ErrorSource) -> ErrorModel:
        """This model with more sources (another model's, or one source)."""
        extra = other.sources if isinstance(other, ErrorModel) else (other,)
        label = other.name if isinstance(other, ErrorModel) else other.kind
        return ErrorModel(f"{self.name}+{label}", self.sources + tuple(extra),
                          f"{self.description} + {label}".strip(" +"))

    def ordered(self) -> list[ErrorSource]:
        """The sources in application order (by stage, then as listed)."""
        return sorted(self.sources, key=lambda s: s.order)

    def streams(self, seed: int) -> list[tuple[ErrorSource, np.random.Generator]]:
        """The sources in application order, each with its own random stream for ``seed``."""
        seen: dict[str, int] = {}
        out = []
        for s in self.sources:
            k = seen.get(s.kind, 0)
            seen[s.kind] = k + 1
            ss = np.random.SeedSequence([int(seed), zlib.crc32(s.kind.encode()), k])
            out.append((s, np.random.default_rng(ss)))
        out.sort(key=lambda pair: pair[0].order)
        return out

    def params(self) -> list[dict[str, Any]]:
        """Every source's parameters, in application order."""
        return [s.params() for s in self.ordered()]

    def stated_zero_sd_deg(self) -> float | None:
        """The zero tolerance the sources state, degrees (root sum of squares), or ``None``."""
        stated = [v for v in (s.stated_zero_sd_deg() for s in self.sources) if v is not None]
        return float(np.hypot.reduce(stated)) if stated else None

    def moves_centre(self) -> bool:
        """Whether a source moves the COR (a migrating human shoulder, not a rigid mock-up)."""
        return any(s.kind in ("migration", "shoulder-rhythm") for s in self.sources)

    def of_kind(self, kind: str) -> Iterable[ErrorSource]:
        """The sources of one kind."""
        return (s for s in self.sources if s.kind == kind)
