"""One demo wearer's session: size, measure, adjust, check, adjust again; the truth beside it.

Per wearer (both arms at once, as the shared height axis asks):

1. **Sizing**: the device is set from the wearer's body measurements (the ANSUR model's
   shoulder centres, :mod:`~exodesign.demo.sizing`), as a fitter would before putting it on.
2. **First trials** with the recommended motion, a spiral out to a 50° cap (``field`` errors,
   with one shoulder rhythm per wearer: :func:`wearer_errors`), at that setting; a smaller cap
   only where the ±40 mm slide cannot follow it. Each trial is written as a trial CSV and read
   back and fitted as ``exodesign fit`` would. A fit the tool calls ``unusable`` is repeated
   and the two combined (:mod:`~exodesign.demo.refit`), as its verdict advises.
3. **The first plan** (:func:`~exodesign.adjust.recommend`, bilateral; refused from an
   ``unusable`` fit), from each fit combined with what the sizing knew
   (:func:`sizing_prior`: the model's centre ± :data:`SIZING_SD_MM`); a side's own scales move
   only for an expected gain of at least :data:`~exodesign.adjust.recommend.MIN_GAIN` and
   a chance of at least :data:`~exodesign.adjust.recommend.MIN_CONFIDENCE` of ending better.
4. **The check**: a second trial of each arm at the recommended setting.
5. **The final plan** from every trial of the arm combined, starting at the recommended
   setting.

The simulation knows each shoulder's true centre (its mean over the first trial, the target
the plans aim at), so the true misalignment at every setting is kept beside what the tool saw.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from exodesign.adjust import Adjustment, Cor, recommend
from exodesign.adjust.prior import CorPrior
from exodesign.cor import CorFit, fit_file
from exodesign.demo.examples import example_wearers
from exodesign.demo.refit import Combined, combine_trials
from exodesign.demo.sizing import model_cors, sizing_setting
from exodesign.device import SIDES, Device, Side
from exodesign.exceptions import SimulationError
from exodesign.simulate import csv_truth, simulate_trial
from exodesign.simulate.presets import ERROR_PRESETS
from exodesign.simulate.rhythm import ShoulderRhythm
from exodesign.simulate.simulator import DEFAULT_RATE_HZ
from exodesign.simulate.sources import ErrorModel
from exodesign.trial import Trial, write_trial_csv

PROTOCOL = "spiral"
HALF_ANGLES_DEG = (50.0, 45.0, 40.0, 35.0, 30.0)
"""The spiral's cap: 50° (recommended, docs/cor.md); smaller only where the slide cannot follow."""
ERRORS = "field"
DURATION_S = 30.0
"""Each trial's length, s, at the simulator's 100 Hz: on a worn device soft tissue (a 1 s
correlation time) leaves the COR an SD that falls as 1/√duration: over the seeds of
docs/cli.md (``benchmarks/results/demo_sessions.md``), 30 s trials leave 3 of 97 fits
``unusable`` and 1 ``doubtful`` (the part a repeat narrows above the notch pitch)."""
SIZING_SD_MM = 5.0
"""How well sizing from body measurements places each shoulder centre, SD per axis, mm: the
example wearers' stated scatter about the ANSUR model (``wearers.csv``'s header). The plans
combine every fit with it (:mod:`exodesign.adjust.prior`)."""
STAGES = ("centred", "measured", "recommended", "final")
"""The settings of a session: centred, where the first trials were recorded (centred, or sized
from body measurements), after the first plan, after the final plan."""


@dataclass(frozen=True)
class Recorded:
    """One recorded and fitted trial of one arm.

    Attributes:
        fit: the COR fit of the file as read back.
        trial: the trial as read back from its file.
        truth_kcf: the true COR averaged over the trial, in the KCF at its setting, m.
        half_angle_deg: the spiral's cap.
        setting: the setting it was recorded at, SI.
        file: the trial CSV.
    """

    fit: CorFit
    trial: Trial
    truth_kcf: np.ndarray
    half_angle_deg: float
    setting: dict[str, float]
    file: Path


@dataclass(frozen=True)
class ArmResult:
    """One arm: its trials, their combination, and the truth at every stage.

    Attributes:
        side: the arm.
        cor_torso: the example wearer's COR in the torso frame, m (as listed).
        first: the first trial; ``repeat`` its repeat when its fit was ``unusable``.
        second: the check trial at the recommended setting.
        planned_from: what the first plan used when a repeat was combined in, else ``None``.
        combined: every trial combined in the KCF at the recommended setting.
        true_misalignment: stage (:data:`STAGES`) → distance from the KCF origin to the first
            trial's true centre, m.
    """

    side: Side
    cor_torso: np.ndarray
    first: Recorded
    second: Recorded
    combined: Combined
    true_misalignment: dict[str, float]
    repeat: Recorded | None = None
    planned_from: Combined | None = None

    @property
    def trials(self) -> list[Recorded]:
        """Every trial of the arm in order."""
        return [self.first, *([self.repeat] if self.repeat else []), self.second]


@dataclass(frozen=True)
class WearerResult:
    """One wearer: both arms, the plans, the notes (reader warnings, sizing, smaller caps)."""

    subject: str
    sex: str
    arms: dict[Side, ArmResult]
    measured_setting: dict[str, float]
    sized: bool
    adjustment: Adjustment
    final: Adjustment
    notes: tuple[str, ...] = ()


def wearer_errors(seed: int, errors: str = ERRORS) -> ErrorModel:
    """The preset ``errors`` (default :data:`ERRORS`) with one person's shoulder, from ``seed``.

    The preset draws a new person's scapulohumeral rhythm per trial; a wearer's trials must
    share theirs (the same shoulder measured twice), so the rhythm is drawn here, per wearer,
    from the preset's ranges (:data:`~exodesign.simulate.rhythm.SPREAD`).
    """
    model = ERROR_PRESETS[errors]
    rng = np.random.default_rng(seed)
    sources = tuple(dataclasses.replace(s, random=False, **s.person(rng))
                    if isinstance(s, ShoulderRhythm) and s.random else s
                    for s in model.sources)
    return ErrorModel(model.name, sources, f"{model.description}; one person per wearer")


def record(device: Device, side: Side, cor_torso: np.ndarray, setting: dict[str, float],
           seed: int, path: Path, notes: list[str],
           half_angles: tuple[float, ...] = HALF_ANGLES_DEG,
           errors: ErrorModel | str = ERRORS, protocol: str = PROTOCOL) -> Recorded:
    """Simulate a trial, write it, read it back and fit it (as ``exodesign fit`` does).

    The spiral's cap is the largest of ``half_angles`` the slide can follow; ``errors`` the
    error model (a wearer's: :func:`wearer_errors`); ``protocol`` the motion (a spiral).

    Raises:
        SimulationError: the slide cannot follow even the smallest cap.
    """
    for half_angle in half_angles:
        try:
            simulated = simulate_trial(device, side, cor_torso=cor_torso, protocol=protocol,
                                       errors=errors, seed=seed, setting=setting,
                                       half_angle_deg=half_angle,
                                       n_samples=round(DURATION_S * DEFAULT_RATE_HZ))
            break
        except SimulationError:
            if half_angle == half_angles[-1]:
                raise
    if half_angle != HALF_ANGLES_DEG[0]:
        notes.append(f"{path.name}: the slide cannot follow a {HALF_ANGLES_DEG[0]:g}° spiral "
                     f"here; measured with {half_angle:g}°")
    write_trial_csv(replace(simulated, truth=csv_truth(simulated.truth)), path)
    result = fit_file(path, device=device)
    # The reader names the file by its path, here inside the output's staging directory (a
    # name that changes from run to run and is gone once the output is in place): by its name.
    notes.extend(f"{path.name}: " + w.removeprefix(f"{path}: ").replace(str(path), path.name)
                 for w in result.reader_warnings)
    assert result.trial is not None  # the demo wrote a trial CSV
    # With COR migration the COR moves during the trial: the alignment target is its mean.
    truth = np.asarray(simulated.truth["cor_path_m"], dtype=float).mean(axis=0)
    return Recorded(result.fit, result.trial, truth, half_angle, dict(setting), path)


def _verdict(fit: CorFit) -> str:
    return fit.quality.verdict()[0] if fit.quality is not None else "good"


def _cor_verdict(c: CorFit | Cor) -> str | None:
    if isinstance(c, Cor):
        return c.verdict
    return _verdict(c)


def _plan(device: Device, cors: dict[str, CorFit | Cor], setting: dict[str, float],
          notes: list[str], what: str, prior: CorPrior) -> Adjustment:
    """The recommendation, never from an ``unusable`` COR.

    An arm whose COR stays ``unusable`` (its trial and repeat combined, or every trial) gets
    no instructions: its own axes and the shared ones are held and the other arm is planned
    alone; with no usable arm every axis is held (no change).
    """
    bad = [s for s, c in cors.items() if _cor_verdict(c) == "unusable"]
    if not bad:
        return recommend(device, cors, setting, prior=prior)
    notes.append(f"{what}: the {' and '.join(bad)} COR is still 'unusable': no instructions "
                 f"from it; its axes and the shared ones stay where they are")
    usable = {s: c for s, c in cors.items() if s not in bad}
    held = [a.name for a in device.axes if a.scope == "shared" or a.scope in bad]
    if usable:
        return recommend(device, usable, setting, lock=held, prior=prior)
    return recommend(device, cors, setting, lock=[a.name for a in device.axes],
                     accept_unusable=True)


def _true_misalignment(device: Device, side: Side, trial: Recorded,
                       settings: dict[str, dict[str, float]]) -> dict[str, float]:
    pose = device.kcf_pose(trial.setting)[side]
    target = np.asarray(pose.translation) + np.asarray(pose.rotation) @ trial.truth_kcf
    return {stage: float(np.linalg.norm(target - device.kcf_origin(q)[side]))
            for stage, q in settings.items()}


def _first_trials(device: Device, subject: str, ansur_subject: str,
                  cors: dict[Side, np.ndarray], seeds: dict[Side, int], folder: Path,
                  notes: list[str], errors: ErrorModel, protocol: str
                  ) -> tuple[dict[str, float], dict[Side, Recorded]]:
    """The first trials, at the setting sized from the body measurements, with ``protocol``."""
    start = sizing_setting(device, ansur_subject)
    return start, {s: record(device, s, c, start, seeds[s], folder / f"{subject}_{s}_1.csv",
                             notes, errors=errors, protocol=protocol)
                   for s, c in cors.items()}


def sizing_prior(device: Device, ansur_subject: str, setting: dict[str, float]) -> CorPrior:
    """Where the sizing expects each centre, in the KCF at ``setting``, ± :data:`SIZING_SD_MM`.

    The body-measurement model's centres (:func:`~exodesign.demo.sizing.model_cors`) moved into
    each side's KCF; the sized setting is on the notches, so they are near, not at, its origin.
    """
    poses = device.kcf_pose(setting)
    mean = {side: np.asarray(poses[side].rotation).T @ (c - np.asarray(poses[side].translation))
            for side, c in model_cors(ansur_subject).items()}
    return CorPrior(SIZING_SD_MM * 1e-3, mean)


def run_session(device: Device, k: int, subj: Any, folder: Path, seed: int,
                progress: Any, protocol: str = PROTOCOL) -> WearerResult:
    """The fitting session of example wearer ``k`` (see the module), with ``protocol``."""
    subject = str(subj.ids[k])
    cors = {s: subj.cor[k, j] for j, s in enumerate(SIDES) if subj.present[k, j]}
    seeds = {s: seed + 10 * k + j for j, s in enumerate(SIDES)}
    notes: list[str] = []
    errors = wearer_errors(seed + 10 * k + 7)
    progress(f"wearer {subject}: first trials, fits")
    ansur_subject = str(subj.attrs["ansur_subject"][k])
    start, first = _first_trials(device, subject, ansur_subject, cors, seeds, folder, notes,
                                 errors, protocol)
    sized = True
    repeats: dict[Side, Recorded] = {}
    planned: dict[Side, Combined] = {}
    for side, t in first.items():
        if _verdict(t.fit) == "unusable":  # no instructions from it: repeat and combine
            repeats[side] = record(device, side, cors[side], start, seeds[side] + 3,
                                   folder / f"{subject}_{side}_1b.csv", notes, errors=errors,
                                   protocol=protocol)
            planned[side] = combine_trials(device, side, [(t.fit, start),
                                                          (repeats[side].fit, start)],
                                           start, "trial 1 and its repeat")
            notes.append(f"{t.file.name}: fit verdict 'unusable'; repeated "
                         f"({repeats[side].file.name}) and the two combined")
    adjustment = _plan(device, {s: planned[s].cor if s in planned else t.fit
                                for s, t in first.items()}, start, notes, "first plan",
                       sizing_prior(device, ansur_subject, start))
    progress(f"wearer {subject}: check trials at the recommended setting, final plan")
    second = {s: record(device, s, c, adjustment.setting, seeds[s] + 5,
                        folder / f"{subject}_{s}_2.csv", notes, errors=errors,
                        protocol=protocol)
              for s, c in cors.items()}
    combined = {}
    for side in cors:
        done = [first[side], *([repeats[side]] if side in repeats else []), second[side]]
        combined[side] = combine_trials(device, side, [(t.fit, t.setting) for t in done],
                                        adjustment.setting, "every trial")
    final = _plan(device, {s: c.cor for s, c in combined.items()}, adjustment.setting, notes,
                  "final plan", sizing_prior(device, ansur_subject, adjustment.setting))
    settings = {"centred": device.centred_setting(), "measured": start,
                "recommended": adjustment.setting, "final": final.setting}
    arms = {s: ArmResult(side=s, cor_torso=cors[s], first=first[s], second=second[s],
                         combined=combined[s],
                         true_misalignment=_true_misalignment(device, s, first[s], settings),
                         repeat=repeats.get(s), planned_from=planned.get(s)) for s in cors}
    return WearerResult(subject=subject, sex=str(subj.attrs["sex"][k]), arms=arms,
                        measured_setting=start, sized=sized, adjustment=adjustment,
                        final=final, notes=tuple(notes))


def run_wearers(device: Device, out: Path, seed: int, progress: Any,
                protocol: str = PROTOCOL) -> list[WearerResult]:
    """The fitting session of every example wearer with ``protocol``; CSVs into ``out/trials``.

    ``benchmarks/bench_demo_sessions.py`` runs it over seeds and motions against the truth.
    """
    subj = example_wearers().subjects
    folder = out / "trials"
    folder.mkdir(parents=True, exist_ok=True)
    return [run_session(device, k, subj, folder, seed, progress, protocol)
            for k in range(subj.n)]
