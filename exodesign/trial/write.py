"""Writing trial CSV files (docs/formats.md: ``time_s, phi_deg, theta_deg, dl_mm``)."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from exodesign.exceptions import TrialError
from exodesign.files import write_text_atomic
from exodesign.limits import MAX_LENGTH_MM
from exodesign.trial.model import Trial


def _json_value(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def trial_csv_text(trial: Trial, comments: dict[str, Any] | None = None) -> str:
    """The trial as CSV text: ``#`` header lines (metadata, ground truth), then the samples.

    Header lines are ``# key: value`` with JSON values; they are comments to any CSV reader.
    Values are written with 9 decimals (mm, degrees), so a round trip is exact to 1e-9.
    """
    buf = io.StringIO()
    buf.write("# exodesign trial\n")
    meta: dict[str, Any] = {"side": trial.side}
    if trial.l_init is not None:
        meta["l_init_mm"] = trial.l_init * 1e3
    if trial.setting is not None:
        meta["setting_si"] = dict(trial.setting)
    if trial.zero_sd is not None:
        meta["zero_sd_deg"] = round(math.degrees(trial.zero_sd), 9)
    if trial.shoulder is not None:
        meta["shoulder"] = trial.shoulder
    for key, value in {**meta, **(comments or {})}.items():
        buf.write(f"# {key}: {json.dumps(_json_value(value), sort_keys=True)}\n")
    for key, value in trial.truth.items():
        buf.write(f"# truth.{key}: {json.dumps(_json_value(value), sort_keys=True)}\n")
    buf.write("time_s,phi_deg,theta_deg,dl_mm\n")
    data = np.stack([trial.time, np.degrees(trial.phi), np.degrees(trial.theta),
                     trial.d_l * 1e3], axis=1)
    rows = [",".join(f"{v:.9f}" for v in row) for row in data]
    _check_round_trip(rows, data)
    buf.write("\n".join(rows))
    if rows:
        buf.write("\n")
    return buf.getvalue()


def _check_round_trip(rows: list[str], data: np.ndarray) -> None:
    """The written samples must be ones the reader accepts: never write what it refuses."""
    if not np.all(np.isfinite(data)):
        raise TrialError("a sample is not finite; not written", column="time_s")
    big = np.abs(data[:, 1:]) > MAX_LENGTH_MM
    if np.any(big):
        i, j = np.argwhere(big)[0]
        raise TrialError(f"sample {i + 1}: {data[i, j + 1]:g} is beyond ±{MAX_LENGTH_MM:g} (mm "
                         f"or degrees); not written", column=("phi_deg", "theta_deg", "dl_mm")[j])
    written = np.array([float(r.partition(",")[0]) for r in rows])
    back = np.flatnonzero(np.diff(written) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise TrialError(f"samples {i} and {i + 1} get the same time stamp {rows[i].split(',')[0]}"
                         f" s at the file's 1e-9 s resolution; not written", column="time_s")


def write_trial_csv(trial: Trial, path: str | Path, comments: dict[str, Any] | None = None) -> Path:
    """Write a trial CSV atomically (a temporary file renamed into place: never half-written)."""
    return write_text_atomic(path, trial_csv_text(trial, comments))
