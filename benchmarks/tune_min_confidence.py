"""Tuning the least chance worth a move (``recommend(..., min_confidence=)``; issue 21).

Sized ``field`` trials as in set B of ``bench_adjust_robust.py`` (wearers sized to 5 mm SD,
a moving shoulder), but from their own seed (``numpy`` rng 113), never used for a reported
figure. Each fit is planned once with the sizing prior and no least gain and no least chance;
the plan's chance of ending better than not moving (``Prediction.better``) and its expected
gain are recorded with the truth before and after. Each rule "move when the chance is at
least P (and the expected gain at least G)" is then applied to the same plans, and the true
misalignment it leaves is summarised. ``MIN_CONFIDENCE`` was chosen from this table; the
report set (``bench_adjust_robust.py``) shows what it does on trials it was not chosen on.

Run: ``python benchmarks/tune_min_confidence.py [--mc N] [--out FILE]`` (N = 150 by
default); results in ``benchmarks/results/min_confidence_tuning.md``.
"""

from __future__ import annotations

import math
import time

import numpy as np
from bench_adjust_robust import SIZED_SD, sized_trials
from environment import environment_lines
from monte_carlo_cli import main_mc

from exodesign import Device
from exodesign.adjust import recommend
from exodesign.adjust.prior import CorPrior
from exodesign.cor import fit_trial
from exodesign.exceptions import AdjustmentError, FitError

TUNING_SEED = 113
THRESHOLDS = (0.0, 0.5, 0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95)


def run(mc: int) -> str:
    device = Device.default()
    t0 = time.perf_counter()
    centred = {a.name: 0.0 for a in device.axes}
    o0 = device.kcf_origin(centred)["right"]
    trials = sized_trials(device, TUNING_SEED)
    rows: list[tuple[float, float, float, float]] = []
    while len(rows) < mc:
        trial, truth = next(trials)
        try:
            adj = recommend(device, {"right": fit_trial(trial, device)}, centred,
                            prior=CorPrior(SIZED_SD), min_gain=0.0, min_confidence=0.0)
        except (FitError, AdjustmentError):
            continue
        after, before = adj.plan.prediction["right"], adj.prediction_before["right"]
        moved = device.kcf_origin(adj.plan.setting)["right"] - o0
        rows.append((float(np.linalg.norm(truth)), float(np.linalg.norm(truth - moved)),
                     math.nan if after.better is None else after.better,
                     before.decisive - after.decisive))
    b, a, chance, gain = np.array(rows).T
    lines = [f"# Tuning the least chance worth a move ({mc} sized trials, seed {TUNING_SEED})",
             "", "Tuning set only (`benchmarks/tune_min_confidence.py`); the report set is "
             "`adjust_robust.md`. True misalignment after the rule (mm): mean, 90th percentile; "
             "how often worse than not moving; how often the rule moved; of the moves, how "
             f"often worse. Not moving: mean {b.mean() * 1e3:.2f} mm.", "",
             "| least chance | least gain mm | mean | p90 | worse than not moving | moved | "
             "moves worse |", "|---|---|---|---|---|---|---|"]
    for p in THRESHOLDS:
        for g in (0.0, 1e-3):
            move = (chance >= p) & (gain >= g)  # a plan that does not move has NaN
            res = np.where(move, a, b)
            bad = float(np.mean(a[move] > b[move])) if move.any() else 0.0
            lines.append(f"| {p:.2f} | {g * 1e3:g} | {res.mean() * 1e3:.2f} | "
                         f"{np.quantile(res, 0.9) * 1e3:.2f} | "
                         f"{100 * np.mean(res > b + 1e-9):.1f} % | {100 * move.mean():.0f} % | "
                         f"{100 * bad:.0f} % |")
    lines += ["", f"Run time {time.perf_counter() - t0:.0f} s.", "", *environment_lines()]
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 150, "min_confidence_tuning.md")


if __name__ == "__main__":
    main()
