r"""An ANSUR II population model: body dimensions of 6,068 real people → shoulder CORs.

The package ships four columns of the ANSUR II public release (the 2012 U.S. Army
Anthropometric Survey; a U.S. Government work; see ``exodesign/data/ansur2/README.md``).
Each person's glenohumeral (GH) centres are placed in the ``torso`` frame (X anterior,
Y superior, Z right; origin at the back frame's reference point, the posterior midline at
hip-belt level) by

.. math::

    x &= f_x \, \mathrm{chestdepth} \\
    y &= \mathrm{acromialheight} - \mathrm{iliocristaleheight}
         - f_{GH} \, \mathrm{biacromialbreadth} \\
    z &= \pm f_z \, \mathrm{biacromialbreadth} \quad (\text{right } +, \text{ left } -)

with :math:`f_{GH} = 0.17` (Rab, Petuskey & Bagley 2002, *Gait & Posture* 15(2):113–119:
the GH centre lies 0.17 × the biacromial breadth below the acromion), :math:`f_x = 0.5`
(the GH centre in the chest's mid-coronal plane, measured forward of the posterior midline)
and :math:`f_z = 0.5` (the GH centre under each acromion). The iliocristale height is the
hip-belt level, the frame's origin height. The default device's centred KCF origins are the
medians of this model over all 6,068 people, (125.5, 298.3, ±202.0) mm.

What the regression cannot know (posture, soft tissue, how the back frame sits, left/right
asymmetry) can be added as a seeded normal scatter per shoulder. Sampling resamples *real
rows*, so the correlations between the dimensions are kept; filters and weights act by sex.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from exodesign._resources import data_dir
from exodesign.exceptions import PopulationError
from exodesign.limits import BYTES_PER_SUBJECT, check_memory
from exodesign.population.model import WEIGHT_COLUMN, Population
from exodesign.typing import FloatArray

ANSUR_FILE = "ansur2/ansur2_shoulder.csv"
SEXES = ("female", "male")
ANSUR_SOURCE = ("ANSUR II (2012 U.S. Army Anthropometric Survey, public release; "
                "U.S. Government work)")
_DIMENSIONS = ("acromialheight", "biacromialbreadth", "chestdepth", "iliocristaleheight")


@dataclass(frozen=True, eq=False)
class AnsurTable:
    """The shipped ANSUR II columns, one entry per person (lengths in m)."""

    subject: npt.NDArray[np.str_]
    sex: npt.NDArray[np.str_]
    acromialheight: FloatArray
    biacromialbreadth: FloatArray
    chestdepth: FloatArray
    iliocristaleheight: FloatArray

    @property
    def n(self) -> int:
        """Number of people."""
        return int(self.subject.size)

    def take(self, rows: npt.ArrayLike) -> AnsurTable:
        """The people at ``rows`` (indices or a boolean mask), repeats allowed."""
        r = np.asarray(rows)
        return AnsurTable(self.subject[r], self.sex[r], self.acromialheight[r],
                          self.biacromialbreadth[r], self.chestdepth[r],
                          self.iliocristaleheight[r])


@lru_cache(maxsize=1)
def ansur_table() -> AnsurTable:
    """Read the shipped ANSUR II subset (cached; the file is part of the package)."""
    path = data_dir() / ANSUR_FILE
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines()
                 if ln and not ln.startswith("#")]
    except OSError as exc:
        raise PopulationError(f"{path}: the packaged ANSUR II data is missing "
                              f"({exc.strerror}); reinstall exodesign") from exc
    header = lines[0].split(",")
    expected = ["subject", "sex", *(f"{d}_mm" for d in _DIMENSIONS)]
    if header != expected:
        raise PopulationError(f"{path}: header {header} is not {expected}")
    cells = np.array([ln.split(",") for ln in lines[1:]])
    values = cells[:, 2:].astype(float) * 1e-3
    return AnsurTable(cells[:, 0], cells[:, 1], *(values[:, i] for i in range(4)))


@dataclass(frozen=True)
class AnsurShoulderModel:
    """The body-dimension → GH-centre mapping (see the module docstring).

    Attributes:
        gh_below_acromion: GH centre below the acromion, × biacromial breadth (Rab 2002: 0.17).
        depth_fraction: GH centre forward of the posterior midline, × chest depth.
        width_fraction: GH centre lateral of the midline, × biacromial breadth.
        scatter: per-shoulder normal scatter (standard deviation) in x, y, z, m.
    """

    gh_below_acromion: float = 0.17
    depth_fraction: float = 0.5
    width_fraction: float = 0.5
    scatter: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("gh_below_acromion", "depth_fraction", "width_fraction"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise PopulationError(f"ANSUR model: {name} must be in [0, 1], got {v!r}")
        s = tuple(float(v) for v in self.scatter)
        if len(s) != 3 or not all(math.isfinite(v) and 0 <= v <= MAX_SCATTER_MM * 1e-3
                                  for v in s):
            raise PopulationError(f"ANSUR model: scatter must be three finite SDs >= 0 (m), "
                                  f"at most {MAX_SCATTER_MM:g} mm, got {self.scatter!r}")
        object.__setattr__(self, "scatter", s)

    def cors(self, table: AnsurTable, rng: np.random.Generator | None = None) -> FloatArray:
        """GH centres (n, 2, 3) in the torso frame, m; index 1: 0 right, 1 left.

        ``rng`` draws the scatter (right then left, x y z per shoulder); it is only used
        when some scatter is non-zero.
        """
        half = self.width_fraction * table.biacromialbreadth
        x = self.depth_fraction * table.chestdepth
        y = (table.acromialheight - table.iliocristaleheight
             - self.gh_below_acromion * table.biacromialbreadth)
        out = np.empty((table.n, 2, 3))
        out[:, 0] = np.stack([x, y, half], axis=1)
        out[:, 1] = np.stack([x, y, -half], axis=1)
        if any(self.scatter):
            if rng is None:
                raise PopulationError("ANSUR model: a scatter needs a random generator (seed)")
            out += rng.standard_normal((table.n, 2, 3)) * np.array(self.scatter)
        return out


MAX_SCATTER_MM = 1000.0
"""Largest per-shoulder scatter SD accepted, mm: beyond a metre it is no longer a shoulder."""

def _sex_weights(sex: npt.NDArray[np.str_], female_share: float | None) -> FloatArray:
    """Per-person weights giving the female share asked for (mean weight 1)."""
    w = np.ones(sex.size)
    if female_share is None:
        return w
    if not (math.isfinite(female_share) and 0.0 <= female_share <= 1.0):
        raise PopulationError(f"female_share must be in [0, 1], got {female_share!r}")
    female = sex == "female"
    n_f, n_m = int(female.sum()), int((~female).sum())
    if (female_share > 0 and n_f == 0) or (female_share < 1 and n_m == 0):
        raise PopulationError(f"female_share {female_share:g} needs both sexes in the data")
    w[female] = female_share / max(n_f, 1)
    w[~female] = (1.0 - female_share) / max(n_m, 1)
    return w * (sex.size / w.sum())


def ansur_population(*, sex: str | None = None, n: int | None = None, seed: int = 0,
                     female_share: float | None = None, scatter_mm: float | tuple[
                         float, float, float] = 0.0,
                     model: AnsurShoulderModel | None = None) -> Population:
    """A population of shoulder CORs (both sides) from the ANSUR II model.

    Args:
        sex: ``female`` or ``male`` keeps one sex; ``None`` keeps both.
        n: number of people to *resample* (real rows drawn with replacement, so the body
            dimensions keep their correlations); ``None`` takes every person once.
        seed: seed of the resampling and of the scatter (same seed → same population).
        female_share: re-weights the sexes to this female fraction (ANSUR II is 33 % female).
            With ``n`` the rows are drawn with these probabilities; without ``n`` every
            person is kept and a ``weight`` column carries the weights.
        scatter_mm: per-shoulder normal scatter SD, mm (one value for x, y, z or three).
        model: the mapping; default :class:`AnsurShoulderModel` (Rab 2002 etc.), whose own
            scatter is replaced by ``scatter_mm`` when that is non-zero.

    Raises:
        PopulationError: an unknown sex, a bad ``n``, share or scatter.
    """
    table = ansur_table()
    if sex is not None:
        if sex not in SEXES:
            raise PopulationError(f"sex must be one of {', '.join(SEXES)} (or all), got {sex!r}")
        if female_share is not None:
            raise PopulationError("give either a sex filter or a female_share, not both")
        table = table.take(table.sex == sex)
    sc = np.broadcast_to(np.asarray(scatter_mm, dtype=float), (3,)) * 1e-3
    base = model or AnsurShoulderModel()
    if np.any(sc):
        base = AnsurShoulderModel(base.gh_below_acromion, base.depth_fraction,
                                  base.width_fraction, (float(sc[0]), float(sc[1]),
                                                        float(sc[2])))
    rng = np.random.default_rng(seed)
    weights = _sex_weights(table.sex, female_share)
    label = [ANSUR_SOURCE, f"sex={sex or 'all'}"]
    ids = table.subject
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise PopulationError(f"n must be a positive whole number of people, got {n!r}")
        check_memory(float(n) * BYTES_PER_SUBJECT, f"a population of {n} people")
        rows = rng.choice(table.n, size=int(n), replace=True, p=weights / weights.sum())
        table = table.take(rows)
        width = len(str(int(n) - 1))
        ids = np.array([f"{k:0{width}d}-{s}" for k, s in enumerate(table.subject)])
        weights = np.ones(table.n)
        label.append(f"n={n} resampled, seed={seed}")
    if female_share is not None:
        label.append(f"female_share={female_share:g}")
    if np.any(sc):
        label.append(f"scatter_mm={','.join(f'{v * 1e3:g}' for v in sc)}, seed={seed}")
    cors = base.cors(table, rng)
    m = table.n
    columns = {"sex": np.repeat(table.sex, 2), "ansur_subject": np.repeat(table.subject, 2)}
    if female_share is not None and n is None:
        columns[WEIGHT_COLUMN] = np.repeat(np.array([repr(float(w)) for w in weights]), 2)
    return Population(subject=np.repeat(ids, 2), side=np.tile(np.array(["right", "left"]), m),
                      cor=cors.reshape(-1, 3), columns=columns, source=", ".join(label))
