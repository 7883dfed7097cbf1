"""Do the uncertainty-aware plans beat the plain one, against the truth? (issues 11 and 21)

Two sets of seeded ``field`` trials (spiral 50°, 2000 samples, right arm, at the centred
setting; a moving shoulder, one person per trial), none of which any part of the code was
tuned on:

- **A, unsized**: misalignment uniform within ±25 mm per axis (``spiral_trials(...,
  rng_seed=12, first_seed=2_000_001)``): a device put on without sizing.
- **B, sized**: misalignment normal with 5 mm SD per axis (``numpy`` rng 13, trials simulated
  from seed 3 000 001): a device first set from body measurements to within 5 mm.

Each set's trials have simulator seeds of their own (their noise and their people): until
2026-12-24 both used 1, 2, ..., the seeds of the COR's tuning field and of
``tune_min_confidence.py``'s trials, the same people at other misalignments.

On each trial the default fit is handed to ``recommend`` once per plan, stepped:
``nominal`` (the baseline; every plan with ``min_gain=0`` and ``min_confidence=0`` unless
named), ``expected`` (minimises the expected true misalignment under the fit's covariance),
``robust, pure percentile`` (minimises its 95th percentile, ``robust_margin=0``), ``robust
(1 mm margin)`` (the default: the percentile's plan only where it lowers the percentile by
1 mm against the expected plan), ``nominal, 1 mm least gain`` (the default ``min_gain``),
``nominal, defaults`` (also the default 75 % ``min_confidence``), and, with the prior the
trials are drawn from (``CorPrior``: 14.4 mm, the SD of the uniform ±25 mm, for A; 5 mm for
B), ``prior``, ``prior, 1 mm least gain`` and ``prior, defaults`` (the default ``adjust
--prior-sd-mm``).
Each plan is followed in simulation and judged by the truth: the true misalignment after the
move (the true time-averaged COR against the KCF origin moved by the plan) — mean, median,
90th and 95th percentile — and how often it is worse than not moving ("stay" is the row of
not moving). Beside those, the promises: how often the truth lies in the plan's predicted
95 % range, and how often within its stated 95th percentile (the robust objective at its
setting). Fits whose verdict is ``unusable`` are refused by ``recommend`` (as ``adjust``
does) and counted. Paired against nominal: the mean difference with its SE, and the 90th and
95th percentiles' differences with a paired bootstrap's 95 % interval (whether a plan buys a
tail, or only seems to in one draw of 200 trials).

Run: ``python benchmarks/bench_adjust_robust.py [--mc N] [--out FILE]`` (N = 600 per set by
default); results in ``benchmarks/results/adjust_robust.md``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
from environment import environment_lines
from monte_carlo_cli import main_mc
from spiral_trials import HALF_ANGLE_DEG, N_SAMPLES, spiral_trials

from exodesign import Device
from exodesign.adjust import Objective, recommend
from exodesign.adjust.prior import CorPrior
from exodesign.adjust.targets import side_targets
from exodesign.cor import fit_trial
from exodesign.exceptions import AdjustmentError, FitError, SimulationError
from exodesign.simulate import simulate_trial
from exodesign.trial import Trial
from exodesign.typing import FloatArray

_EAGER: dict[str, Any] = {"min_gain": 0.0, "min_confidence": 0.0}
PLANS: tuple[tuple[str, dict[str, Any], bool], ...] = (
    ("nominal", {"uncertainty": "nominal", **_EAGER}, False),
    ("expected", {"uncertainty": "expected", **_EAGER}, False),
    ("robust, pure percentile", {"uncertainty": "robust", "robust_margin": 0.0, **_EAGER},
     False),
    ("robust (1 mm margin)", {"uncertainty": "robust", **_EAGER}, False),
    ("nominal, 1 mm least gain", {"uncertainty": "nominal", "min_confidence": 0.0}, False),
    ("nominal, defaults", {"uncertainty": "nominal"}, False),
    ("prior", {"uncertainty": "nominal", **_EAGER}, True),
    ("prior, 1 mm least gain", {"uncertainty": "nominal", "min_confidence": 0.0}, True),
    ("prior, defaults", {"uncertainty": "nominal"}, True),
)
"""Label, ``recommend`` options, whether the trials' own prior is given."""
SIZED_SD = 0.005
UNSIZED_SD = 0.05 / math.sqrt(12.0)


def _row(name: str, after: np.ndarray, before: np.ndarray, extra: dict[str, list[float]]
         ) -> str:
    worse = float(np.mean(after > before + 1e-6))
    inside = float(np.mean(extra["inside"])) if extra["inside"] else math.nan
    stated = np.array(extra["p95"]) if extra["p95"] else np.full(1, math.nan)
    kept = float(np.mean(after <= stated)) if extra["p95"] else math.nan
    stay = float(np.mean(extra["none"])) if extra["none"] else math.nan

    def pct(v: float) -> str:
        return "–" if math.isnan(v) else f"{100 * v:.1f} %"

    return (f"| {name} | {after.mean() * 1e3:.2f} | {np.median(after) * 1e3:.2f} | "
            f"{np.quantile(after, 0.9) * 1e3:.2f} | {np.quantile(after, 0.95) * 1e3:.2f} | "
            f"{pct(worse)} | {pct(stay)} | {pct(inside)} | "
            f"{'–' if math.isnan(float(np.median(stated))) else f'{np.median(stated) * 1e3:.2f}'}"
            f" | {pct(kept)} |")


def sized_trials(device: Device, rng_seed: int, first_seed: int = 1
                 ) -> Iterator[tuple[Trial, FloatArray]]:
    """Trials whose misalignment is normal with :data:`SIZED_SD` per axis (as spiral_trials)."""
    rng = np.random.default_rng(rng_seed)
    seed = first_seed - 1
    while True:
        cor = rng.normal(0.0, SIZED_SD, 3)
        seed += 1
        try:
            trial = simulate_trial(device, "right", cor, protocol="spiral", errors="field",
                                   seed=seed, n_samples=N_SAMPLES, half_angle_deg=HALF_ANGLE_DEG)
        except SimulationError:
            continue
        yield trial, trial.truth["cor_path_m"].mean(axis=0)


BOOTSTRAP = 2000
"""Resamples of the paired bootstrap of the tails' differences."""


def _tail_difference(plan: list[float], nominal: list[float], q: float) -> str:
    """``+0.29 [−0.51, +1.10]``: the q-th percentile of ``plan`` less ``nominal``'s (mm), with
    the 95 % interval of a paired bootstrap over the trials (seeded: the same bytes each run)."""
    a, b = np.asarray(plan) * 1e3, np.asarray(nominal) * 1e3
    rng = np.random.default_rng(0)
    idx = rng.integers(0, a.size, (BOOTSTRAP, a.size))
    boot = np.percentile(a[idx], q, axis=1) - np.percentile(b[idx], q, axis=1)
    low, high = np.percentile(boot, [2.5, 97.5])
    return f"{np.percentile(a, q) - np.percentile(b, q):+.2f} [{low:+.2f}, {high:+.2f}]"


def run_set(device: Device, trials: Iterator[tuple[Trial, FloatArray]], prior_sd: float,
            mc: int) -> tuple[list[str], int]:
    """The table rows of one set of trials and how many fits were refused."""
    centred = {a.name: 0.0 for a in device.axes}
    o0 = device.kcf_origin(centred)["right"]
    names = [p[0] for p in PLANS]
    after: dict[str, list[float]] = {p: [] for p in names}
    extra: dict[str, dict[str, list[float]]] = {p: {"inside": [], "p95": [], "none": []}
                                                for p in names}
    as_expected: dict[str, list[bool]] = {p: [] for p in names}
    percentile = Objective("rms", "robust", 0.95)
    prior = CorPrior(prior_sd)
    before: list[float] = []
    refused = 0
    while len(before) < mc:
        trial, truth = next(trials)
        try:
            fit = fit_trial(trial, device)
        except FitError:
            continue
        try:
            adj = {name: recommend(device, {"right": fit}, centred,
                                   prior=prior if use_prior else None, **options)
                   for name, options, use_prior in PLANS}
        except AdjustmentError:
            refused += 1  # an unusable fit: no instructions
            continue
        before.append(float(np.linalg.norm(truth)))
        for p, a in adj.items():
            as_expected[p].append(a.plan.setting == adj["expected"].plan.setting)
            moved = device.kcf_origin(a.plan.setting)["right"] - o0
            true_after = float(np.linalg.norm(truth - moved))
            after[p].append(true_after)
            pred = a.plan.prediction["right"]
            assert pred.low is not None and pred.high is not None
            extra[p]["inside"].append(float(pred.low <= true_after <= pred.high))
            extra[p]["none"].append(float(all(v == centred[k]
                                              for k, v in a.plan.setting.items())))
            # the plan's stated 95th percentile: the robust objective at its setting
            origin = device.kcf_origin(a.plan.setting)["right"]
            t = side_targets(device, "right", a.cors["right"], centred)
            extra[p]["p95"].append(float(percentile.cor_values(origin[None], t)[0, 0, 0]))
    b = np.array(before)
    rows = [_row("stay (no move)", b, b, {"inside": [], "p95": [], "none": []})]
    rows += [_row(p, np.array(after[p]), b, extra[p]) for p in names]
    diff = {p: (np.array(after[p]) - np.array(after["nominal"])) * 1e3 for p in names[1:]}
    rows += ["", "Paired against nominal (mm, plan minus nominal; negative is better): "
             + "; ".join(
        f"{p} mean {d.mean():+.3f} ± {d.std(ddof=1) / np.sqrt(d.size):.3f}, better in "
        f"{100 * np.mean(d < -1e-6):.1f} %, worse in {100 * np.mean(d > 1e-6):.1f} %"
        for p, d in diff.items()) + "."]
    rows += ["", f"Tails against nominal (mm, plan minus nominal, the 90th and 95th percentiles "
             f"over the trials; a paired bootstrap of the trials, {BOOTSTRAP} resamples, gives "
             f"the 95 % interval): " + "; ".join(
                 f"{p} p90 {_tail_difference(after[p], after['nominal'], 90)}, p95 "
                 f"{_tail_difference(after[p], after['nominal'], 95)}" for p in names[1:]) + "."]
    rows += ["", "Same setting as the expected plan: " + "; ".join(
        f"{p} {100 * np.mean(as_expected[p]):.1f} %" for p in names
        if p.startswith("robust")) + "."]
    return rows, refused


def run(mc: int) -> str:
    device = Device.default()
    t0 = time.perf_counter()
    lines = [f"# Plans judged by the truth on field trials ({mc} trials per set)", "",
             "The same held-out trials per set, each plan followed in simulation and judged by "
             "the true misalignment after the move (mm; mean, median, 90th and 95th "
             "percentile over the trials). Nominal is the baseline; 'stay' is not moving. "
             "'no move' is how often the plan left every scale where it was. Beside them, the "
             "promises under the COR's covariance (the fit's, or the posterior's with a "
             "prior): 'in 95 % range', the truth within the plan's predicted central 95 % "
             "range; 'stated p95', the median over trials of the plan's predicted 95th "
             "percentile (what `robust` minimises); 'promise kept', the truth within it "
             "(target 95 %). Module docstring: the two sets and the plans.", ""]
    header = ["| plan | mean | median | p90 | p95 | worse than not moving | no move | "
              "in 95 % range | stated p95 | promise kept |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for title, trials, sd in (
            ("A, unsized: misalignment uniform within ±25 mm per axis",
             spiral_trials(device, "field", 12, first_seed=2_000_001), UNSIZED_SD),
            ("B, sized from body measurements: misalignment 5 mm SD per axis",
             sized_trials(device, 13, first_seed=3_000_001), SIZED_SD)):
        rows, refused = run_set(device, trials, sd, mc)
        lines += [f"## {title}", "", f"Prior given to the 'prior' plans: {sd * 1e3:.1f} mm "
                  f"SD per axis. Fits refused as unusable (not counted): {refused}.", "",
                  *header, *rows, ""]
        print(f"{title}: done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    lines += [f"Run time {time.perf_counter() - t0:.0f} s.", "", *environment_lines()]
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 600, "adjust_robust.md")


if __name__ == "__main__":
    main()
