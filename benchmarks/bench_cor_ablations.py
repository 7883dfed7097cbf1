"""What limits the COR coverage: the ``field`` errors taken apart, and small circles (issue 11).

1. ``field`` ablations on the benchmark's seeded 50° spirals (:mod:`spiral_trials`): the
   preset as it is, without its random 1° sensor zero offsets, without its soft tissue, and
   without both; each fitted by the default (which takes the zero tolerance a trial states:
   ``field`` draws its zero offsets with a 1° SD and its trials say so), with the zeros
   trusted (``zero_sd_deg=0``, what a trial that states nothing gets) and with a 1° tolerance
   declared by hand (``zero_sd_deg=1``, also where there are no offsets); and white noise
   (``noise``) with ``field``'s zero offsets alone. Coverage of the 95 % ellipsoid, median
   error and median SD.
2. The paper's circle under ``field`` errors at 50°, 30° and 25° (the migration is harder to
   tell from the COR on a small circle): coverage, mean and median error, median SD and how
   many fits the tool refuses (``unusable``, still judged here); beside it, a plain geometric
   fit of the same trials. A fit that determines no COR component is counted apart.
3. The moving shoulder's double count: on the coverage benchmark's tuning draws
   (:mod:`bench_cor_coverage`), the same trials fitted with the block jackknife reading the
   residuals as they are (``sensor_ml.JACKKNIFE_SEES_CONSIDERED = True``) and with the part
   the considered migration terms would explain taken out (``False``, the default): coverage,
   error/SD scale, median SD and refusals.
4. A cuff lag on the worn device: ``field`` errors with the ``cuff-lag`` preset's 50 ms slide
   lag added, on the one-way spiral (which cannot show a lag) and on ``spiral-return`` (which
   measures it), against ``field`` alone, the clean ``cuff-lag`` preset and white noise:
   coverage, error/SD scale, median error and SD, how many fits state the condition ("if the
   slide does not lag the arm") in their verdict, how often ``adjust`` from the fit warns
   that 10 ms of lag could cost its plan a move's worth (:mod:`exodesign.adjust.unseen_lag`),
   and how often that plan ends more than 0.5 mm worse than the plan for the true COR (what
   the errors, the lag among them, cost the wearer).

Run: ``python benchmarks/bench_cor_ablations.py [--mc N] [--out FILE]`` (N = 100 by default);
results in ``benchmarks/results/cor_ablations.md``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np
from bench_cor_coverage import sources
from environment import environment_lines
from monte_carlo_cli import main_mc
from spiral_trials import spiral_trials

from exodesign import Device
from exodesign.adjust import Cor, recommend
from exodesign.cor import fit_trial, sensor_ml
from exodesign.exceptions import FitError, SimulationError
from exodesign.simulate import ERROR_PRESETS, ErrorModel, simulate_trial
from exodesign.simulate.errors import SlideLag

CHI2_95 = {1: 3.841, 2: 5.991, 3: 7.815}
ABLATIONS = (("field", ()), ("without zero offsets", ("zero-offset",)),
             ("without soft tissue", ("soft-tissue",)),
             ("without both", ("zero-offset", "soft-tissue")))
CIRCLES_DEG = (50.0, 30.0, 25.0)


def _inside(fit, truth) -> bool:  # type: ignore[no-untyped-def]
    ok = np.isfinite(fit.centre)
    e = (fit.centre - truth)[ok]
    C = fit.covariance[np.ix_(ok, ok)]
    return bool(e @ np.linalg.solve(C, e) <= CHI2_95[int(ok.sum())])


def _sd(fit) -> float:  # type: ignore[no-untyped-def]
    ok = np.isfinite(fit.centre)
    return math.sqrt(float(np.trace(fit.covariance[np.ix_(ok, ok)]))) * 1e3


def ablations(device: Device, mc: int) -> list[str]:
    lines = ["## 1. `field` taken apart (50° spiral, 2000 samples)", "",
             "| errors | fit | coverage | median error mm | median SD mm | trials |",
             "|---|---|---|---|---|---|"]
    field = ERROR_PRESETS["field"]
    zeros = next(iter(field.of_kind("zero-offset")))
    models = [ErrorModel(f"field-{label}", tuple(s for s in field.sources
                                                 if s.kind not in drop), label)
              for label, drop in ABLATIONS]
    models.append(ERROR_PRESETS["noise"] + zeros)  # white noise and the zeros only
    for model in models:
        label = model.description if model.name.startswith("field-") else \
            "noise + field's zero offsets"
        rows: dict[str, tuple[list[bool], list[float], list[float]]] = {
            "default": ([], [], []), "zero_sd_deg=0": ([], [], []),
            "zero_sd_deg=1": ([], [], [])}
        trials = spiral_trials(device, model, 11)  # type: ignore[arg-type]
        while len(rows["default"][0]) < mc:
            trial, truth = next(trials)
            try:
                fits = {"default": fit_trial(trial, device),
                        "zero_sd_deg=0": fit_trial(trial, device, zero_sd_deg=0.0),
                        "zero_sd_deg=1": fit_trial(trial, device, zero_sd_deg=1.0)}
            except FitError:
                continue
            for name, fit in fits.items():
                rows[name][0].append(_inside(fit, truth))
                rows[name][1].append(float(np.linalg.norm(fit.centre - truth)) * 1e3)
                rows[name][2].append(_sd(fit))
        for name, (hit, err, sd) in rows.items():
            lines.append(f"| {label} | {name} | {100 * np.mean(hit):.1f} % | "
                         f"{np.median(err):.3f} | {np.median(sd):.3f} | {len(hit)} |")
    return lines


def circles(device: Device, mc: int) -> list[str]:
    lines = ["", "## 2. The paper's circle under `field` errors (2000 samples)", "",
             "| half-angle | coverage | mean error mm | median error mm | median SD mm | "
             "refused (unusable) | geometric: mean / median error mm | trials |",
             "|---|---|---|---|---|---|---|---|"]
    for half in CIRCLES_DEG:
        rng = np.random.default_rng(5)
        hit, err, sd, mig, geo = [], [], [], 0, []
        undetermined = 0
        seed = 0
        while len(hit) < mc:
            cor = rng.uniform(-0.025, 0.025, 3)
            seed += 1
            try:
                trial = simulate_trial(device, "right", cor, protocol="paper-circle",
                                       errors="field", seed=seed, n_samples=2000,
                                       half_angle_deg=half)
                fit = fit_trial(trial, device)
                plain = fit_trial(trial, device, method="geometric")
            except (SimulationError, FitError):
                continue
            truth = trial.truth["cor_path_m"].mean(axis=0)
            ok = np.isfinite(fit.centre)
            if not ok.any():  # nothing determined: counted as refused, not judged
                undetermined += 1
                continue
            hit.append(_inside(fit, truth))
            err.append(float(np.linalg.norm((fit.centre - truth)[ok])) * 1e3)
            sd.append(_sd(fit))
            ok_g = np.isfinite(plain.centre)
            geo.append(float(np.linalg.norm((plain.centre - truth)[ok_g])) * 1e3)
            mig += fit.quality is not None and fit.quality.verdict()[0] == "unusable"
        note = f" ({undetermined} with no COR component determined)" if undetermined else ""
        lines.append(f"| {half:g}° | {100 * np.mean(hit):.1f} % | {np.mean(err):.2f} | "
                     f"{np.median(err):.2f} | {np.median(sd):.2f} | {mig} of {len(hit)} | "
                     f"{np.mean(geo):.2f} / {np.median(geo):.2f} | {len(hit)}{note} |")
    return lines


DOUBLE_COUNT_ROWS = ("mock-up `field`, spiral", "mock-up `migration-real`, spiral",
                     "mock-up `migration-real`, spiral-return",
                     "independent: rhythm, Lissajous ±40°",
                     "independent: rhythm, Lissajous ±25°", "mock-up `correlated`, spiral")
"""The coverage benchmark's rows :func:`double_count` fits both ways."""


def double_count(device: Device, mc: int) -> list[str]:
    lines = ["", "## 3. The jackknife and the considered migration terms (tuning draws)", "",
             "| trials | jackknife reads | coverage | error/SD scale | median SD mm | "
             "refused (unusable) |", "|---|---|---|---|---|---|"]
    for label, make, options in sources(device, "tuning"):
        if label not in DOUBLE_COUNT_ROWS:
            continue
        trials = make()
        pairs = [next(trials) for _ in range(mc)]
        before = sensor_ml.JACKKNIFE_SEES_CONSIDERED
        for sees, name in ((True, "the residuals"),
                           (False, "the residuals less the considered terms' part")):
            name += " (default)" if sees == before else ""
            sensor_ml.JACKKNIFE_SEES_CONSIDERED = sees
            q, sd, refused = [], [], 0
            try:
                for trial, truth in pairs:
                    try:
                        fit = fit_trial(trial, device, **options)  # type: ignore[arg-type]
                    except FitError:
                        refused += 1
                        continue
                    assert fit.quality is not None
                    if fit.quality.verdict()[0] == "unusable" or \
                            not np.all(np.isfinite(fit.covariance)):
                        refused += 1
                        continue
                    e = fit.centre - truth
                    q.append(float(e @ np.linalg.solve(fit.covariance, e)))
                    sd.append(_sd(fit))
            finally:
                sensor_ml.JACKKNIFE_SEES_CONSIDERED = before
            qa = np.asarray(q)
            lines.append(f"| {label} | {name} | {100 * np.mean(qa <= CHI2_95[3]):.1f} % | "
                         f"{math.sqrt(float(np.mean(qa)) / 3):.2f} | {np.median(sd):.2f} | "
                         f"{refused} of {mc} |")
    return lines


def _true_misalignment(device: Device, trial, cor_kcf, setting) -> float:  # type: ignore[no-untyped-def]
    """The distance (m) from the right KCF origin at ``setting`` to a COR given in the KCF of
    the trial's setting."""
    pose = device.kcf_pose(trial.setting)["right"]
    c = np.asarray(pose.translation) + np.asarray(pose.rotation) @ cor_kcf
    return float(np.linalg.norm(c - device.kcf_origin(setting)["right"]))


LAG_ROWS = (("noise", "spiral"), ("field", "spiral"), ("field + 50 ms lag", "spiral"),
            ("cuff-lag", "spiral"), ("noise", "spiral-return"), ("field", "spiral-return"),
            ("field + 50 ms lag", "spiral-return"), ("cuff-lag", "spiral-return"))
"""``(errors, motion)`` of :func:`worn_lag`."""


def worn_lag(device: Device, mc: int) -> list[str]:
    lines = ["", "## 4. A cuff lag on the worn device (50° spirals, 2000 samples)", "",
             "| errors | motion | coverage | error/SD scale | median error mm | median SD mm | "
             "verdict states the condition | `adjust` warns of the lag | plan > 0.5 mm worse "
             "than the truth's | refused (unusable) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    lag = next(iter(ERROR_PRESETS["cuff-lag"].of_kind("slide-lag")))
    assert isinstance(lag, SlideLag)
    models = {"field": ERROR_PRESETS["field"], "field + 50 ms lag": ERROR_PRESETS["field"] + lag,
              "cuff-lag": ERROR_PRESETS["cuff-lag"], "noise": ERROR_PRESETS["noise"]}
    for name, protocol in LAG_ROWS:
        trials = spiral_trials(device, models[name], 11, protocol)  # type: ignore[arg-type]
        q, err, sd = [], [], []
        warned = stated = refused = worse = 0
        for _ in range(mc):
            trial, truth = next(trials)
            try:
                fit = fit_trial(trial, device)
            except FitError:
                refused += 1
                continue
            assert fit.quality is not None
            word, why = fit.quality.verdict()
            stated += "does not lag" in why
            if word == "unusable" or not np.all(np.isfinite(fit.covariance)):
                refused += 1
                continue
            measured = Cor.from_fit(fit, setting=trial.setting)
            adj = recommend(device, {"right": measured})
            warned += any(w.startswith("a slide lag the trials'") for w in adj.warnings)
            best = recommend(device, {"right": dataclasses.replace(
                measured, position=truth, unseen_lag=None)})
            worse += _true_misalignment(device, trial, truth, adj.setting) > \
                _true_misalignment(device, trial, truth, best.setting) + 0.5e-3
            e = fit.centre - truth
            q.append(float(e @ np.linalg.solve(fit.covariance, e)))
            err.append(float(np.linalg.norm(e)) * 1e3)
            sd.append(_sd(fit))
        qa = np.asarray(q)
        lines.append(f"| {name} | {protocol} | {100 * np.mean(qa <= CHI2_95[3]):.1f} % | "
                     f"{math.sqrt(float(np.mean(qa)) / 3):.2f} | {np.median(err):.3f} | "
                     f"{np.median(sd):.3f} | {stated} of {mc} | {warned} of {len(q)} | "
                     f"{worse} of {len(q)} | {refused} of {mc} |")
    return lines


def run(mc: int) -> str:
    device = Device.default()
    t0 = time.perf_counter()
    lines = [f"# What limits the COR coverage ({mc} trials per row)", "",
             *ablations(device, mc), *circles(device, mc), *double_count(device, mc),
             *worn_lag(device, mc), "",
             f"Run time {time.perf_counter() - t0:.0f} s.", "", *environment_lines()]
    print(f"done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 100, "cor_ablations.md")


if __name__ == "__main__":
    main()
