"""Does ``fit --repeat`` cover the truth when trials disagree? (issue 21)

Synthetic repeated fits (``combine`` only; no trial is simulated): each trial's COR is
``μ + b_i + ε_i`` with a between-trial spread ``b_i`` (isotropic, or mostly along x) and the
trial's own error ``ε_i ~ N(0, C_i)``, ``C_i`` diagonal with SDs uniform in 0.5–1.5 mm, and
``μ`` the truth. Reported: how often the combined 95 % ellipsoid holds ``μ`` (target 95 %),
the mean of ``e' C⁻¹ e`` (3 when calibrated), and how often the trials were found to disagree,
for 2, 3 and 5 trials. ``numpy.random.default_rng(seed)`` per cell.

Then repeats of one moving shoulder, simulated (:data:`REPEATS`): one person's shoulder
rhythm (:func:`exodesign.demo.session.wearer_errors`) measured two or three times with the
recommended 50° spiral at one setting, each trial fitted, the fits combined; against the
mean of the trials' time-averaged true centres: coverage and the error/SD scale of the first
trial alone and of the combination, their median SDs, and how often the trials were found to
disagree. The person's migration is the same in every repeat, so the combination must keep
what the trials share (the migration's considered terms) and average down only the rest.
The `field` triples are also run without the cuff's slip (a random walk of the contact radius,
``SoftTissue.slip_mm``) and on the spiral out and back, and one trial of the worn device on a
rigid shoulder (``--shoulder rigid``) with and without the slip on both motions: on a one-way
spiral a slow slip is, to first order, the COR moved along the arm, which a trial cannot see.

Run: ``python benchmarks/bench_combine_coverage.py [--mc N] [--out FILE]`` (N = 1000 per cell
by default, a fifth of it shoulders per repeat row); results in
``benchmarks/results/combine_coverage.md``.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from environment import environment_lines
from monte_carlo_cli import main_mc

from exodesign import Device
from exodesign.cor import fit_trial
from exodesign.cor.combine import combine
from exodesign.demo.session import wearer_errors
from exodesign.exceptions import FitError, SimulationError
from exodesign.simulate import simulate_trial
from exodesign.simulate.presets import WORN_DEVICE
from exodesign.simulate.shoulder import SoftTissue
from exodesign.simulate.sources import ErrorModel

CHI2_3_95 = 7.814727903251178
SPREADS = {"none": np.zeros(3), "2 mm isotropic": np.full(3, 0.002),
           "10 mm isotropic": np.full(3, 0.010),
           "mostly along x (17, 3, 3 mm)": np.array([0.017, 0.003, 0.003])}


def run(mc: int) -> str:
    device = Device.default()
    template = dataclasses.replace(
        fit_trial(simulate_trial(device, "right", np.array([0.01, 0.0, 0.005]), seed=1,
                                 n_samples=300), device), systematic={}, warnings=())
    t0 = time.perf_counter()
    lines = [f"# Combining repeated trials: coverage ({mc} repetitions per cell)", "",
             "| between-trial spread | trials | coverage of the truth | mean e'C⁻¹e | "
             "found to disagree |", "|---|---|---|---|---|"]
    for k, (name, spread) in enumerate(SPREADS.items()):
        for m in (2, 3, 5):
            rng = np.random.default_rng(100 * k + m)
            hits, d2s, disagree = 0, [], 0
            for _ in range(mc):
                mu = rng.normal(size=3) * 0.01
                fits = []
                for _ in range(m):
                    sd = rng.uniform(0.5, 1.5, 3) * 1e-3
                    c = mu + rng.normal(size=3) * spread + rng.normal(size=3) * sd
                    fits.append(dataclasses.replace(template, centre=c,
                                                    covariance=np.diag(sd**2)))
                fit, test = combine(fits)
                e = fit.centre - mu
                d2 = float(e @ np.linalg.solve(fit.covariance, e))
                hits += d2 <= CHI2_3_95
                d2s.append(d2)
                disagree += not test.consistent
            lines.append(f"| {name} | {m} | {100 * hits / mc:.1f} % | {np.mean(d2s):.2f} | "
                         f"{100 * disagree / mc:.1f} % |")
    lines += repeats(device, max(mc // 5, 20))
    lines += rigid_worn(device, max(mc // 5, 20))
    lines += ["", f"Run time {time.perf_counter() - t0:.0f} s.", "", *environment_lines()]
    return "\n".join(lines) + "\n"


REPEATS = (("migration-real", 2, "spiral", True), ("field", 2, "spiral", True),
           ("field", 3, "spiral", True), ("field", 3, "spiral", False),
           ("field", 3, "spiral-return", True))
"""``(errors, trials, motion, cuff slip)`` of the simulated repeats of one moving shoulder
(without the slip: the preset's soft tissue with ``slip_mm`` 0)."""


def _d2(fit, truth) -> float:  # type: ignore[no-untyped-def]
    e = fit.centre - truth
    return float(e @ np.linalg.solve(fit.covariance, e))


def _cell(d2: list[float]) -> str:
    a = np.asarray(d2)
    return f"{100 * np.mean(a <= CHI2_3_95):.1f} %, {np.sqrt(np.mean(a) / 3):.2f}"


def _without_slip(model: ErrorModel) -> ErrorModel:
    sources = tuple(dataclasses.replace(s, slip_mm=0.0) if isinstance(s, SoftTissue) else s
                    for s in model.sources)
    return ErrorModel(f"{model.name} without slip", sources, model.description)


def repeats(device: Device, shoulders: int) -> list[str]:
    lines = ["", f"## Repeats of one moving shoulder ({shoulders} shoulders per row, 50° "
             f"spirals of 2000 samples)", "",
             "| errors | trials | motion | cuff slip | one trial: coverage, scale | combined: "
             "coverage, scale | median SD mm: one / combined | found to disagree | shoulders "
             "with an unusable trial (left out) |", "|---|---|---|---|---|---|---|---|---|"]
    for errors, m, motion, slip in REPEATS:
        one, both, sd_one, sd_both = [], [], [], []
        disagree = refused = 0
        seed = 30_000
        while len(both) < shoulders:
            seed += 1
            # The COR and the person from separate streams (wearer_errors draws from seed).
            cor = np.random.default_rng([seed, 1]).uniform(-0.012, 0.012, 3)
            person = wearer_errors(seed, errors)
            if not slip:
                person = _without_slip(person)
            try:
                trials = [simulate_trial(device, "right", cor, protocol=motion, errors=person,
                                         seed=10 * seed + j, n_samples=2000,
                                         half_angle_deg=50.0) for j in range(m)]
                fits = [fit_trial(t, device) for t in trials]
            except (SimulationError, FitError):
                continue
            if any(f.quality is None or f.quality.verdict()[0] == "unusable" for f in fits):
                refused += 1
                continue
            truths = [np.asarray(t.truth["cor_path_m"]).mean(axis=0) for t in trials]
            fit, test = combine(fits)
            one.append(_d2(fits[0], truths[0]))
            both.append(_d2(fit, np.mean(truths, axis=0)))
            sd_one.append(float(np.sqrt(np.trace(fits[0].covariance))) * 1e3)
            sd_both.append(float(np.sqrt(np.trace(fit.covariance))) * 1e3)
            disagree += not test.consistent
        lines.append(f"| {errors} | {m} | {motion} | {'yes' if slip else 'no'} | {_cell(one)} "
                     f"| {_cell(both)} | {np.median(sd_one):.2f} / {np.median(sd_both):.2f} | "
                     f"{100 * disagree / shoulders:.1f} % | {refused} |")
    return lines


def rigid_worn(device: Device, trials: int) -> list[str]:
    """One trial of the worn device on a rigid shoulder (``--shoulder rigid``) per row."""
    lines = ["", f"## The worn device on a rigid shoulder: one trial ({trials} trials per row, "
             f"fitted with `--shoulder rigid`)", "",
             "| motion | cuff slip | coverage, scale | median error mm | median SD mm |",
             "|---|---|---|---|---|"]
    worn = ErrorModel("worn", WORN_DEVICE, "the worn device on a rigid shoulder")
    for motion in ("spiral", "spiral-return"):
        for slip in (True, False):
            model = worn if slip else _without_slip(worn)
            d2: list[float] = []
            errs: list[float] = []
            sds: list[float] = []
            seed = 60_000
            while len(d2) < trials:
                seed += 1
                cor = np.random.default_rng([seed, 1]).uniform(-0.012, 0.012, 3)
                try:
                    trial = simulate_trial(device, "right", cor, protocol=motion, errors=model,
                                           seed=seed, n_samples=2000, half_angle_deg=50.0)
                    fit = fit_trial(trial, device, shoulder="rigid")
                except (SimulationError, FitError):
                    continue
                if fit.quality is None or fit.quality.verdict()[0] == "unusable":
                    continue
                truth = np.asarray(trial.truth["cor_path_m"]).mean(axis=0)
                d2.append(_d2(fit, truth))
                errs.append(float(np.linalg.norm(fit.centre - truth)) * 1e3)
                sds.append(float(np.sqrt(np.trace(fit.covariance))) * 1e3)
            lines.append(f"| {motion} | {'yes' if slip else 'no'} | {_cell(d2)} | "
                         f"{np.median(errs):.2f} | {np.median(sds):.2f} |")
    return lines


def main() -> None:
    main_mc(__doc__, run, 1000, "combine_coverage.md")


if __name__ == "__main__":
    main()
