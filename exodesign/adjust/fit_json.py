"""The hand-off from ``exodesign fit --json`` to ``exodesign adjust --fit*``: a fit file as a COR.

``fit --json`` writes the COR in the KCF (``cor_mm``, ``null`` where unobservable), its
covariance (``cor_cov_mm2``), the observable directions and, for trials, the ``side`` and the
``setting_mm`` the trial was recorded at, and its ``quality`` (``verdict``, ``reason``), which
``adjust`` acts on. :func:`read_fit_json` turns such a file back into a
:class:`~exodesign.adjust.cors.Cor` with its covariance, so ``--uncertainty expected|robust``
works from a saved fit exactly as from the trial itself.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exodesign.adjust.cors import VERDICTS, Cor, beyond_sd
from exodesign.exceptions import AdjustmentError
from exodesign.limits import MAX_LENGTH_MM
from exodesign.reading import MAX_DOCUMENT_BYTES, loads_json, read_input_text

_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class FitFile:
    """A fit read back from its JSON file.

    Attributes:
        cor: the COR (SI) with covariance and observable directions.
        side: the arm the file names (``None`` for a points fit or an older file).
        setting_mm: the setting the trial was recorded at, mm/deg per axis, or ``None``.
        data: the whole JSON object (echoed by ``adjust --json`` under ``fit``).
    """

    cor: Cor
    side: str | None
    setting_mm: dict[str, float] | None
    data: dict[str, Any]


@dataclass(frozen=True)
class _FitLike:
    centre: np.ndarray
    covariance: np.ndarray
    observable_basis: np.ndarray
    observable: np.ndarray


def _fail(path: str, field: str, message: str) -> AdjustmentError:
    return AdjustmentError(f"{path}: field {field!r}: {message}")


def _num(value: Any, path: str, field: str, *, nullable: bool = True,
         limit: float = math.inf, unit: str = "") -> float:
    if value is None and nullable:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(path, field, f"expected a number{' or null' if nullable else ''}, got "
                    f"{value!r}"[:120])
    if abs(value) > limit:
        raise _fail(path, field, f"{value:g} {unit} is beyond ±{limit:g} {unit}; a unit "
                    f"mistake?")
    return float(value)


def _vector(value: Any, path: str, field: str, nullable: bool = True,
            limit: float = math.inf, unit: str = "") -> np.ndarray:
    if not isinstance(value, list) or len(value) != 3:
        raise _fail(path, field, f"expected a list of 3 numbers, got {value!r}"[:120])
    return np.array([_num(v, path, f"{field}[{i}]", nullable=nullable, limit=limit, unit=unit)
                     for i, v in enumerate(value)])


def parse_fit_json(text: str, *, source: str = "<fit.json>") -> FitFile:
    """A :class:`FitFile` from the text of ``fit --json`` output (see :func:`read_fit_json`)."""
    try:
        data = loads_json(text)
    except json.JSONDecodeError as exc:
        raise AdjustmentError(f"{source}: line {exc.lineno}: not valid JSON ({exc.msg}); "
                              f"expected the output of 'exodesign fit --json'") from None
    except ValueError as exc:      # nested too deeply, a number too long
        raise AdjustmentError(f"{source}: {exc}; not the output of "
                              f"'exodesign fit --json'") from None
    if not isinstance(data, dict):
        raise AdjustmentError(f"{source}: expected a JSON object (the output of 'exodesign fit "
                              f"--json'), got {type(data).__name__}")
    for key in ("cor_mm", "cor_cov_mm2"):
        if key not in data:
            raise AdjustmentError(f"{source}: no {key!r}: not the output of 'exodesign fit "
                                  f"--json'")
    centre = _vector(data["cor_mm"], source, "cor_mm", limit=MAX_LENGTH_MM, unit="mm") * 1e-3
    raw_cov = data["cor_cov_mm2"]
    if not isinstance(raw_cov, list) or len(raw_cov) != 3:
        raise _fail(source, "cor_cov_mm2", "expected a 3x3 list of lists")
    cov = np.stack([_vector(r, source, f"cor_cov_mm2[{i}]", limit=MAX_LENGTH_MM ** 2,
                            unit="mm2") for i, r in enumerate(raw_cov)])
    cov *= 1e-6
    obs_names = data.get("observable", [a for a, c in zip(_AXES, centre, strict=True)
                                        if math.isfinite(c)])
    if not isinstance(obs_names, list) or any(a not in _AXES for a in obs_names):
        raise _fail(source, "observable", f"expected a list of x, y, z, got {obs_names!r}"[:120])
    mask = np.array([a in obs_names for a in _AXES])
    if np.any(mask & ~np.isfinite(centre)):
        bad = ", ".join(a for a, m, c in zip(_AXES, mask, centre, strict=True)
                        if m and not math.isfinite(c))
        raise _fail(source, "cor_mm", f"component(s) {bad} are null but listed as observable")
    dirs = data.get("observable_directions")
    if dirs is None:
        basis = np.eye(3)[:, mask]
    else:
        if not isinstance(dirs, list):
            raise _fail(source, "observable_directions", "expected a list of 3-vectors")
        cols = [_vector(d, source, f"observable_directions[{i}]", nullable=False)
                for i, d in enumerate(dirs)]
        basis = np.stack(cols, axis=1) if cols else np.zeros((3, 0))
    if basis.shape[1] == 0:
        raise _fail(source, "observable", "no component of the COR is observable")
    side = data.get("side")
    if side is not None and side not in ("right", "left"):
        raise _fail(source, "side", f"expected 'right' or 'left', got {side!r}"[:120])
    setting = data.get("setting_mm")
    if setting is not None:
        if not isinstance(setting, dict):
            raise _fail(source, "setting_mm", "expected an object {axis: value}")
        setting = {str(k): _num(v, source, f"setting_mm.{k}", nullable=False)
                   for k, v in setting.items()}
    verdict, reason = _verdict(data.get("quality"), source)
    label = f"{side + ' ' if side else ''}COR ({source})"
    try:
        cor = Cor.from_fit(_FitLike(centre, cov, basis, mask), label=label)
    except AdjustmentError as exc:
        raise AdjustmentError(f"{source}: {exc}") from None
    cor = dataclasses.replace(cor, verdict=verdict, verdict_reason=reason,
                              unseen_lag=beyond_sd(_unseen_lag(data, source), cor.covariance),
                              **_migration_fields(data, source))
    return FitFile(cor, side, setting, data)


def _unseen_lag(data: dict[str, Any], source: str) -> np.ndarray | None:
    """``quality.unseen_lag_shift_vector_mm`` of a fit file, m (``None``: absent).

    Zeros (not assessed) are returned as they are; :func:`~exodesign.adjust.cors.beyond_sd`
    drops them.
    """
    quality = data.get("quality")
    if not isinstance(quality, dict) or quality.get("unseen_lag_shift_vector_mm") is None:
        return None
    g = _vector(quality["unseen_lag_shift_vector_mm"], source,
                "quality.unseen_lag_shift_vector_mm", nullable=False, limit=MAX_LENGTH_MM,
                unit="mm")
    return g * 1e-3


def _migration_fields(data: dict[str, Any], source: str) -> dict[str, Any]:
    """``elevation_mean``, ``migration``, ``migration_sd`` and ``shoulder`` of a fit file.

    ``trial_elevation_mean_deg`` and ``shoulder`` are written by ``fit --json`` for trials
    (absent in a points fit or an older file: ``None``); the rate is
    ``calibration.migration_mm_per_deg`` (``null`` on the axes the fit did not keep).
    """
    out: dict[str, Any] = {}
    elevation = data.get("trial_elevation_mean_deg")
    if elevation is not None:
        value = _num(elevation, source, "trial_elevation_mean_deg", nullable=False)
        if not 0.0 <= value <= 180.0:
            raise _fail(source, "trial_elevation_mean_deg", f"expected 0-180 degrees, got "
                        f"{value:g}")
        out["elevation_mean"] = math.radians(value)
    shoulder = data.get("shoulder")
    if shoulder is not None:
        if shoulder not in ("human", "rigid"):
            raise _fail(source, "shoulder", f"expected 'human' or 'rigid', got {shoulder!r}"[:120])
        out["shoulder"] = str(shoulder)
    cal = data.get("calibration")
    if isinstance(cal, dict) and cal.get("migration_mm_per_deg") is not None:
        per_deg = 180.0 / math.pi * 1e-3
        rate = _vector(cal["migration_mm_per_deg"], source, "calibration.migration_mm_per_deg")
        sd = _vector(cal.get("migration_sd_mm_per_deg", [None] * 3), source,
                     "calibration.migration_sd_mm_per_deg")
        if np.any(np.isfinite(rate)):
            out["migration"] = np.where(np.isfinite(rate), rate, 0.0) * per_deg
            out["migration_sd"] = np.where(np.isfinite(sd) & np.isfinite(rate), sd, 0.0) * per_deg
    return out


def _verdict(quality: Any, source: str) -> tuple[str | None, str | None]:
    """``quality.verdict`` and ``quality.reason`` of a fit file (``None``: an older file)."""
    if quality is None:
        return None, None
    if not isinstance(quality, dict):
        raise _fail(source, "quality", "expected an object with 'verdict' and 'reason'")
    verdict = quality.get("verdict")
    if verdict is None:
        return None, None
    if verdict not in VERDICTS:
        raise _fail(source, "quality.verdict", f"expected one of {', '.join(VERDICTS)}, got "
                    f"{verdict!r}"[:120])
    reason = quality.get("reason")
    if reason is not None and not isinstance(reason, str):
        raise _fail(source, "quality.reason", f"expected a string, got {reason!r}"[:120])
    return str(verdict), reason


def read_fit_json(path: str | Path) -> FitFile:
    """Read the JSON file that ``exodesign fit --json`` wrote.

    Raises:
        AdjustmentError: unreadable file, invalid JSON (names the line), a missing or malformed
            field (named), an observable component given as ``null``.
    """
    p = Path(path)
    try:
        text = read_input_text(p, max_bytes=MAX_DOCUMENT_BYTES)
    except (OSError, UnicodeDecodeError) as exc:
        raise AdjustmentError(f"{p}: cannot read the fit file ({exc})") from None
    return parse_fit_json(text, source=str(p))
