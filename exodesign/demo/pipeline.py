"""The whole exodesign pipeline on packaged example data (``exodesign demo``).

For each example wearer and arm: a simulated first trial at the centred setting (the paper's
circular motion, ``field`` sensor errors) written as a trial CSV and read back as a user's file
would be; a COR fit with its uncertainty; a bilateral recommendation (on-body and full plans);
a second, simulated trial at the recommended setting to check it (the paper's two-trial
procedure). Then the ANSUR II accommodation study and the least-travel redesign, figures,
a meshcat scene, ``report.md`` and ``results.json``.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from exodesign.adjust import Adjustment, recommend
from exodesign.cor import CorFit, fit_file
from exodesign.cor.segments import fit_segments
from exodesign.demo.examples import example_wearers, example_wearers_path
from exodesign.device import SIDES, Device, Side
from exodesign.exceptions import SimulationError
from exodesign.files import Outputs, write_text_atomic
from exodesign.population import ansur_population
from exodesign.redesign.explore import growth_curves, pareto_front
from exodesign.redesign.study import Study, run_study
from exodesign.simulate import csv_truth, simulate_trial
from exodesign.trial import write_trial_csv

Progress = Callable[[str], None]

PROTOCOL = "paper-circle"
# The paper's 100 deg sector (half-angle 50 deg) where the +-40 mm interface slide can follow it;
# at larger misalignments the wearer is asked for a smaller circle, as a fitter would.
HALF_ANGLES_DEG = (50.0, 40.0, 30.0, 25.0, 20.0)
ERRORS = "field"
TOLERANCE = 0.010  # m: accommodated within 10 mm
TARGET = 0.95  # accommodation the redesign must reach
PARETO_TARGETS = (0.85, 0.90, 0.95, 0.98, 0.99)


@dataclass(frozen=True)
class ArmResult:
    """One arm of one wearer: truth, the two trials' fits and the files written."""

    side: Side
    cor_torso: np.ndarray
    first: CorFit
    second: CorFit
    first_truth_kcf: np.ndarray
    second_truth_kcf: np.ndarray
    segments_first: np.ndarray
    segments_second: np.ndarray
    trial_files: tuple[Path, Path]


@dataclass(frozen=True)
class WearerResult:
    """One wearer: both arms, the bilateral recommendation, the trial reader's warnings."""

    subject: str
    sex: str
    arms: dict[Side, ArmResult]
    adjustment: Adjustment
    notes: tuple[str, ...] = ()


def _mm(v: float) -> float:
    return round(float(v) * 1e3, 3) + 0.0


def _vec_mm(v: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(x) else _mm(x) for x in v]


def _trial(device: Device, side: Side, cor_torso: np.ndarray, setting: dict[str, float],
           seed: int, path: Path, notes: list[str]) -> tuple[CorFit, np.ndarray, np.ndarray]:
    """Simulate, write, read back and fit one trial.

    Returns the fit, the true COR (its mean over the trial, KCF, m) and the segment CORs.
    """
    for half_angle in HALF_ANGLES_DEG:
        try:
            simulated = simulate_trial(device, side, cor_torso=cor_torso, protocol=PROTOCOL,
                                       errors=ERRORS, seed=seed, setting=setting,
                                       half_angle_deg=half_angle)
            break
        except SimulationError:
            if half_angle == HALF_ANGLES_DEG[-1]:
                raise
    if half_angle != HALF_ANGLES_DEG[0]:
        notes.append(f"{path.name}: the slide cannot follow a {HALF_ANGLES_DEG[0]:g}° circle; "
                     f"measured with {half_angle:g}°")
    write_trial_csv(replace(simulated, truth=csv_truth(simulated.truth)), path)
    result = fit_file(path, device=device)  # what `exodesign fit` does with the file
    notes.extend(f"{path.name}: {w}" for w in result.reader_warnings)
    fit, trial = result.fit, result.trial
    assert trial is not None  # the demo wrote a trial CSV
    segments = fit_segments(trial, device)
    # With COR migration the COR moves during the trial: the alignment target is its mean.
    truth = np.asarray(simulated.truth["cor_path_m"], dtype=float).mean(axis=0)
    return fit, truth, np.asarray(segments.centres, dtype=float)


def run_wearers(device: Device, out: Path, seed: int, progress: Progress) -> list[WearerResult]:
    """Both trials, fits and recommendations for every example wearer."""
    wearers = example_wearers()
    trials_dir = out / "trials"
    trials_dir.mkdir(parents=True, exist_ok=True)
    subj = wearers.subjects
    centred = device.centred_setting()
    results = []
    for k, subject in enumerate(subj.ids.tolist()):
        progress(f"wearer {subject}: first trial at the centred setting, fits")
        cors = {s: subj.cor[k, j] for j, s in enumerate(SIDES) if subj.present[k, j]}
        notes: list[str] = []
        first: dict[Side, tuple[CorFit, np.ndarray, np.ndarray]] = {}
        for j, side in enumerate(SIDES):
            if side in cors:
                first[side] = _trial(device, side, cors[side], centred, seed + 10 * k + j,
                                     trials_dir / f"{subject}_{side}_1.csv", notes)
        # accept_unusable: the demo follows every plan to show its second trial; a fit the
        # tool rejects is named in the adjustment's warnings (issue 21, item 4 reworks this).
        adjustment = recommend(device, {s: f[0] for s, f in first.items()}, centred,
                               accept_unusable=True)
        progress(f"wearer {subject}: second trial at the recommended setting")
        arms = {}
        for j, side in enumerate(SIDES):
            if side not in cors:
                continue
            second = _trial(device, side, cors[side], adjustment.setting,
                            seed + 10 * k + j + 5, trials_dir / f"{subject}_{side}_2.csv", notes)
            arms[side] = ArmResult(
                side=side, cor_torso=cors[side], first=first[side][0], second=second[0],
                first_truth_kcf=first[side][1], second_truth_kcf=second[1],
                segments_first=first[side][2], segments_second=second[2],
                trial_files=(trials_dir / f"{subject}_{side}_1.csv",
                             trials_dir / f"{subject}_{side}_2.csv"))
        results.append(WearerResult(subject=subject, sex=str(subj.attrs["sex"][k]),
                                    arms=arms, adjustment=adjustment, notes=tuple(notes)))
    return results


def run_population(device: Device, progress: Progress) -> Study:
    """The ANSUR II accommodation study with the least-travel redesign and its exploration."""
    progress("ANSUR II population: accommodation and least-travel redesign")
    study = run_study(device, ansur_population(), tolerance=TOLERANCE, target=TARGET)
    progress("ANSUR II population: growth curves and Pareto front")
    curves = growth_curves(study.accommodator)
    front = pareto_front(study.accommodator, targets=PARETO_TARGETS)
    return dataclasses.replace(study, curves=curves, front=front)


def wearer_json(device: Device, w: WearerResult, out: Path) -> dict[str, Any]:
    """One wearer's part of ``results.json`` (mm)."""
    arms = {}
    for side, a in w.arms.items():
        arms[side] = {
            "cor_torso_mm": _vec_mm(a.cor_torso),
            "first_trial": {"file": str(a.trial_files[0].relative_to(out)),
                            "true_mean_cor_kcf_mm": _vec_mm(a.first_truth_kcf),
                            "fit": a.first.to_json(),
                            "error_mm": _mm(a.first.error(a.first_truth_kcf))},
            "second_trial": {"file": str(a.trial_files[1].relative_to(out)),
                             "true_mean_cor_kcf_mm": _vec_mm(a.second_truth_kcf),
                             "fit": a.second.to_json(),
                             "error_mm": _mm(a.second.error(a.second_truth_kcf))},
        }
    return {"subject": w.subject, "sex": w.sex, "arms": arms,
            "adjustment": w.adjustment.to_json(), "reader_warnings": list(w.notes)}


DEMO_ENTRIES = frozenset({"trials", "figures", "scene.html", "report.md", "results.json"})
"""What a demo folder holds: ``--force`` replaces a folder that holds nothing else."""


def is_demo_folder(folder: Path) -> bool:
    """Whether ``folder`` holds only what :func:`run_demo` writes (``--force`` may replace it)."""
    return all(p.name in DEMO_ENTRIES for p in folder.iterdir())


def run_demo(out_dir: str | Path = "exodesign-demo", *, device: Device | None = None,
             seed: int = 2025, progress: Progress | None = None,
             force: bool = False) -> dict[str, Any]:
    """Run the whole pipeline into ``out_dir``; returns the ``results.json`` object.

    Writes ``trials/*.csv``, ``figures/*.png``, ``scene.html``, ``report.md`` and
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
    from exodesign.demo.outputs import write_figures, write_scene
    from exodesign.demo.report import report_markdown

    wearers = run_wearers(dev, out, seed, say)
    study = run_population(dev, say)
    say("figures and the 3D scene")
    figures = write_figures(dev, wearers, study, out / "figures")
    scene = write_scene(dev, wearers[0], out / "scene.html")
    results: dict[str, Any] = {
        "device": dev.to_json(),
        "example_wearers": str(example_wearers_path().name),
        "protocol": PROTOCOL,
        "protocol_half_angles_deg": list(HALF_ANGLES_DEG),
        "errors": ERRORS,
        "seed": seed,
        "wearers": [wearer_json(dev, w, out) for w in wearers],
        "population": study.to_json(),
        "files": {"scene": str(scene.relative_to(out)),
                  "figures": [str(p.relative_to(out)) for p in figures],
                  "report": "report.md"},
    }
    write_text_atomic(out / "report.md", report_markdown(results))
    write_text_atomic(out / "results.json",
                      json.dumps(results, allow_nan=False, indent=2, sort_keys=False) + "\n")
    return results
