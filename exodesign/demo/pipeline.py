"""The whole exodesign pipeline on packaged example data (``exodesign demo``).

Each example wearer goes through a fitting session (:mod:`~exodesign.demo.session`: trials
with the recommended 50° spiral under ``field`` sensor errors, written as trial CSVs and read
back as a user's files would be; fits with their verdicts; the first plan; a check trial at the
recommended setting; the final plan from every trial combined), with the truth the simulation
knows beside it. Then the ANSUR II accommodation study and the least-travel redesign, figures,
a meshcat scene per wearer, ``report.md`` and ``results.json``.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from exodesign.adjust.recommend import MIN_CONFIDENCE, MIN_GAIN
from exodesign.demo.examples import example_wearers_path
from exodesign.demo.session import (
    ERRORS,
    HALF_ANGLES_DEG,
    PROTOCOL,
    SIZING_SD_MM,
    STAGES,
    ArmResult,
    Recorded,
    WearerResult,
    run_wearers,
)
from exodesign.device import Device
from exodesign.files import Outputs, write_text_atomic
from exodesign.population import ansur_population
from exodesign.redesign.explore import growth_curves, pareto_front
from exodesign.redesign.study import Study, run_study

__all__ = ["ArmResult", "WearerResult", "is_demo_folder", "run_demo", "run_population",
           "run_wearers"]

Progress = Callable[[str], None]

TOLERANCE = 0.010  # m: accommodated within 10 mm
TARGET = 0.95  # accommodation the redesign must reach
PARETO_TARGETS = (0.85, 0.98, 0.99)
"""Pareto-front targets solved here; the study's own redesign (for :data:`TARGET`) joins them."""
WORSE_TOL = 1e-4
"""A true misalignment more than this (m, 0.1 mm: the report's rounding) above the one before
counts as worse."""


def _mm(v: float) -> float:
    return round(float(v) * 1e3, 3) + 0.0


def _vec_mm(v: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(x) else _mm(x) for x in v]


def run_population(device: Device, progress: Progress) -> Study:
    """The ANSUR II accommodation study with the least-travel redesign and its exploration."""
    progress("ANSUR II population: accommodation and least-travel redesign")
    study = run_study(device, ansur_population(), tolerance=TOLERANCE, target=TARGET)
    progress("ANSUR II population: growth curves and Pareto front")
    curves = growth_curves(study.accommodator)
    front = pareto_front(study.accommodator, targets=PARETO_TARGETS)
    designs = sorted([*front.designs, study.design], key=lambda d: (d.cost, d.fraction))
    front = dataclasses.replace(front, designs=tuple(designs))
    return dataclasses.replace(study, curves=curves, front=front)


def _setting_mm(device: Device, setting: dict[str, float]) -> dict[str, float]:
    return {a.name: round(a.to_display(setting[a.name]), 6) + 0.0 for a in device.axes}


def _trial_json(device: Device, t: Recorded, role: str, out: Path) -> dict[str, Any]:
    word, reason = t.fit.quality.verdict() if t.fit.quality is not None else ("good", "")
    return {"role": role, "file": str(t.file.relative_to(out)),
            "setting_mm": _setting_mm(device, t.setting), "protocol": PROTOCOL,
            "half_angle_deg": t.half_angle_deg,
            "true_mean_cor_kcf_mm": _vec_mm(t.truth_kcf), "verdict": word, "reason": reason,
            "fit": t.fit.to_json(), "error_mm": _mm(t.fit.error(t.truth_kcf))}


def wearer_json(device: Device, w: WearerResult, out: Path) -> dict[str, Any]:
    """One wearer's part of ``results.json`` (mm)."""
    arms = {}
    for side, a in w.arms.items():
        trials = [_trial_json(device, a.first, "first", out)]
        if a.repeat is not None:
            trials.append(_trial_json(device, a.repeat, "repeat", out))
        trials.append(_trial_json(device, a.second, "check", out))
        c = a.combined
        true = {stage: _mm(a.true_misalignment[stage]) for stage in STAGES}
        arms[side] = {
            "cor_torso_mm": _vec_mm(a.cor_torso),
            "first_trial": trials[0], "second_trial": trials[-1], "trials": trials,
            "combined": {"cor_mm": _vec_mm(c.fit.centre),
                         "cor_sd_mm": _vec_mm(np.sqrt(np.diag(c.fit.covariance))),
                         "verdict": c.verdict[0], "reason": c.verdict[1],
                         "consistency": c.consistency.to_json(),
                         "in_kcf_at": "recommended setting"},
            "true_misalignment_mm": true,
            "truly_worse_after_final": bool(a.true_misalignment["final"]
                                            > a.true_misalignment["measured"] + WORSE_TOL),
            "truly_worse_after_first_plan": bool(a.true_misalignment["recommended"]
                                                 > a.true_misalignment["measured"] + WORSE_TOL),
        }
    return {"subject": w.subject, "sex": w.sex, "sized_from_body_measurements": w.sized,
            "measured_setting_mm": _setting_mm(device, w.measured_setting), "arms": arms,
            "adjustment": w.adjustment.to_json(), "final_adjustment": w.final.to_json(),
            "reader_warnings": list(w.notes)}


DEMO_ENTRIES = frozenset({"trials", "figures", "scenes", "report.md", "results.json"})
"""What a demo folder holds: ``--force`` replaces a folder that holds nothing else."""


def is_demo_folder(folder: Path) -> bool:
    """Whether ``folder`` holds only what :func:`run_demo` writes (``--force`` may replace it)."""
    return all(p.name in DEMO_ENTRIES for p in folder.iterdir())


def run_demo(out_dir: str | Path = "exodesign-demo", *, device: Device | None = None,
             seed: int = 2025, progress: Progress | None = None,
             force: bool = False) -> dict[str, Any]:
    """Run the whole pipeline into ``out_dir``; returns the ``results.json`` object.

    Writes ``trials/*.csv``, ``figures/*.png``, ``scenes/<wearer>.html``, ``report.md`` and
    ``results.json``. The folder is built beside ``out_dir`` and renamed into place whole
    at the end (an interrupted run leaves ``out_dir`` as it was). An existing non-empty
    ``out_dir`` is refused unless ``force`` and it holds only what a demo writes.

    Raises:
        OutputError: ``out_dir`` is refused (see :mod:`exodesign.files`).
    """
    say = progress or (lambda message: None)
    dev = device or Device.default()
    outputs = Outputs(force=force)
    out = outputs.folder(out_dir, replaceable=is_demo_folder, flag="--out")
    with outputs:
        results = _run_into(dev, out, seed, say)
        outputs.commit()
    say(f"done: {Path(out_dir) / 'report.md'}")
    return results


def _run_into(dev: Device, out: Path, seed: int, say: Progress) -> dict[str, Any]:
    from exodesign.demo.outputs import write_figures, write_scenes
    from exodesign.demo.report import report_markdown

    wearers = run_wearers(dev, out, seed, say)
    study = run_population(dev, say)
    say("figures and the 3D scene")
    figures = write_figures(dev, wearers, study, out / "figures")
    scenes = write_scenes(dev, wearers, out / "scenes")
    results: dict[str, Any] = {
        "device": dev.to_json(),
        "example_wearers": str(example_wearers_path().name),
        "protocol": PROTOCOL,
        "protocol_half_angles_deg": list(HALF_ANGLES_DEG),
        "errors": ERRORS,
        "sizing_sd_mm": SIZING_SD_MM,
        "min_gain_mm": MIN_GAIN * 1e3,
        "min_confidence": MIN_CONFIDENCE,
        "seed": seed,
        "wearers": [wearer_json(dev, w, out) for w in wearers],
        "population": study.to_json(),
        "files": {"scenes": [str(p.relative_to(out)) for p in scenes],
                  "figures": [str(p.relative_to(out)) for p in figures],
                  "report": "report.md"},
    }
    write_text_atomic(out / "report.md", report_markdown(results))
    write_text_atomic(out / "results.json",
                      json.dumps(results, allow_nan=False, indent=2, sort_keys=False) + "\n")
    return results
