"""Do the uncertainty-aware plans beat the plain one, against the truth? (issues 11 and 21)

For N seeded ``field`` trials (spiral 50°, 2000 samples, right arm, misalignment uniform within
±25 mm; ``spiral_trials(..., rng_seed=12)``, trials no part of the code was tuned on) the
default fit is handed to ``recommend`` three times, stepped, on the same trial:
``nominal`` (the baseline), ``expected`` (minimises the expected true misalignment under the
fit's covariance) and ``robust`` (minimises its 95th percentile). Each plan is followed in
simulation and judged by the truth: the true misalignment after the move (the true
time-averaged COR against the KCF origin moved by the plan) — mean, median, 90th percentile —
and how often it is worse than not moving. Beside those, the promises: how often the truth
lies in the plan's predicted 95 % range, and (``robust``) how often it is within the stated
95th percentile. Fits whose verdict is ``unusable`` are refused by ``recommend`` (as ``adjust``
does) and counted.

Run: ``python benchmarks/bench_adjust_robust.py [--mc N] [--out FILE]`` (N = 200 by default);
results in ``benchmarks/results/adjust_robust.md``.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from environment import environment_lines
from monte_carlo_cli import main_mc
from spiral_trials import spiral_trials

from exodesign import Device
from exodesign.adjust import Objective, recommend
from exodesign.adjust.targets import side_targets
from exodesign.cor import fit_trial
from exodesign.exceptions import AdjustmentError, FitError

PLANS = ("nominal", "expected", "robust")


def _row(name: str, after: np.ndarray, before: np.ndarray, extra: dict[str, list[float]]
         ) -> str:
    worse = float(np.mean(after > before + 1e-6))
    inside = float(np.mean(extra["inside"]))
    stated = np.array(extra["p95"])
    kept = float(np.mean(after <= stated))
    stay = float(np.mean(extra["none"]))
    return (f"| {name} | {after.mean() * 1e3:.2f} | {np.median(after) * 1e3:.2f} | "
            f"{np.quantile(after, 0.9) * 1e3:.2f} | {np.quantile(after, 0.95) * 1e3:.2f} | "
            f"{100 * worse:.1f} % | {100 * stay:.1f} % | {100 * inside:.1f} % | "
            f"{np.median(stated) * 1e3:.2f} | {100 * kept:.1f} % |")


def run(mc: int) -> str:
    device = Device.default()
    centred = {a.name: 0.0 for a in device.axes}
    o0 = device.kcf_origin(centred)["right"]
    after: dict[str, list[float]] = {p: [] for p in PLANS}
    extra: dict[str, dict[str, list[float]]] = {p: {"inside": [], "p95": [], "none": []}
                                                for p in PLANS}
    percentile = Objective("rms", "robust", 0.95)
    before: list[float] = []
    refused = 0
    trials = spiral_trials(device, "field", 12)
    t0 = time.perf_counter()
    while len(before) < mc:
        trial, truth = next(trials)
        try:
            fit = fit_trial(trial, device)
        except FitError:
            continue
        try:
            adj = {p: recommend(device, {"right": fit}, centred, uncertainty=p)  # type: ignore[arg-type]
                   for p in PLANS}
        except AdjustmentError:
            refused += 1  # an unusable fit: no instructions
            continue
        before.append(float(np.linalg.norm(truth)))
        for p, a in adj.items():
            moved = device.kcf_origin(a.plan.setting)["right"] - o0
            true_after = float(np.linalg.norm(truth - moved))
            after[p].append(true_after)
            pred = a.plan.prediction["right"]
            assert pred.low is not None and pred.high is not None
            extra[p]["inside"].append(float(pred.low <= true_after <= pred.high))
            extra[p]["none"].append(float(a.recommended == "none"))
            # the plan's stated 95th percentile: the robust objective at its setting
            origin = device.kcf_origin(a.plan.setting)["right"]
            t = side_targets(device, "right", a.cors["right"], centred)
            extra[p]["p95"].append(float(percentile.cor_values(origin[None], t)[0, 0, 0]))
    b = np.array(before)
    lines = [f"# Nominal, expected and robust plans on field trials ({mc} trials)", "",
             "The same held-out trials, each plan followed in simulation and judged by the "
             "true misalignment after the move (mm; mean, median, 90th and 95th percentile over "
             "the trials). Nominal is the baseline. Beside them, the promises under the fit's "
             "covariance: 'in 95 % range', the truth within the plan's predicted central 95 % "
             "range; 'stated p95', the median over trials of the plan's predicted 95th "
             "percentile (what `robust` minimises); 'promise kept', the truth within it "
             "(target 95 %).", "",
             f"True misalignment before any move: mean {b.mean() * 1e3:.2f}, median "
             f"{np.median(b) * 1e3:.2f}, 90th percentile {np.quantile(b, 0.9) * 1e3:.2f} mm. "
             f"Fits refused as unusable (not counted): {refused}.", "",
             "| plan | mean | median | p90 | p95 | worse than not moving | no change "
             "recommended | in 95 % range | stated p95 | promise kept |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for p in PLANS:
        lines.append(_row(p, np.array(after[p]), b, extra[p]))
    diff = {p: (np.array(after[p]) - np.array(after["nominal"])) * 1e3 for p in PLANS[1:]}
    lines += ["", "Paired against nominal (mm, plan minus nominal; negative is better): "
              + "; ".join(
        f"{p} mean {d.mean():+.3f} ± {d.std(ddof=1) / np.sqrt(d.size):.3f}, better in "
        f"{100 * np.mean(d < -1e-6):.1f} %, worse in {100 * np.mean(d > 1e-6):.1f} %"
        for p, d in diff.items()) + "."]
    lines += ["", f"Run time {time.perf_counter() - t0:.0f} s."]
    lines += ["", *environment_lines()]
    print(f"done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 200, "adjust_robust.md")


if __name__ == "__main__":
    main()
