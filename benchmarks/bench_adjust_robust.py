"""Does ``adjust --uncertainty robust`` mean what it says on field trials? (issue 11)

For N seeded ``field`` trials (spiral 50°, 2000 samples, right arm, misalignment uniform within
±25 mm) the default fit is handed to ``recommend(..., uncertainty="robust")`` (stepped, the
95 % ellipsoid). The plan's worst-case misalignment ``value`` is a promise: the true
misalignment after the adjustment — the true (time-averaged) COR against the KCF origin moved
by the plan — should be within it in at least 95 % of trials (target ≥ 90 %). The same trials
are planned with the white-noise covariance the fit reported before issue 11, like for like.

Run: ``python benchmarks/bench_adjust_robust.py [--mc N] [--out FILE]`` (N = 200 by default);
results in ``benchmarks/results/adjust_robust.md``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np
from environment import environment_lines
from monte_carlo_cli import main_mc
from spiral_trials import spiral_trials

from exodesign import Device
from exodesign.adjust import recommend
from exodesign.cor import fit_trial
from exodesign.exceptions import FitError


def run(mc: int) -> str:
    device = Device.default()
    centred = {a.name: 0.0 for a in device.axes}
    o0 = device.kcf_origin(centred)["right"]
    rows: dict[str, list[tuple[bool, float, float]]] = {"reported": [], "fisher": []}
    trials = spiral_trials(device, "field", 12)
    t0 = time.perf_counter()
    while len(rows["reported"]) < mc:
        trial, truth = next(trials)
        try:
            fit = fit_trial(trial, device)
        except FitError:
            continue
        variants = {"reported": fit,
                    "fisher": dataclasses.replace(fit, covariance=fit.covariance_fisher)}
        for name, f in variants.items():
            adj = recommend(device, {"right": f}, centred, uncertainty="robust")
            plan = adj.full if adj.recommended == "full" else adj.on_body
            moved = device.kcf_origin(plan.setting)["right"] - o0
            after = float(np.linalg.norm(truth - moved))
            bound = float(plan.value["right"])
            rows[name].append((after <= bound, after, bound))
    lines = [f"# Robust adjustment on field trials ({mc} trials)", "",
             "Worst-case misalignment over the 95 % ellipsoid (the plan's promise) against the "
             "true misalignment after the adjustment. Target: the promise holds in ≥ 90 %.", "",
             "| COR covariance | promise holds | median true after mm | median promise mm |",
             "|---|---|---|---|"]
    for name, label in (("reported", "reported (cor_cov_mm2, issue 11)"),
                        ("fisher", "white-noise (before issue 11)")):
        h = np.array([r[0] for r in rows[name]], dtype=float)
        p = float(h.mean())
        se = math.sqrt(p * (1 - p) / h.size)
        lines.append(f"| {label} | {100 * p:.1f} % ± {100 * se:.1f} | "
                     f"{np.median([r[1] for r in rows[name]]) * 1e3:.2f} | "
                     f"{np.median([r[2] for r in rows[name]]) * 1e3:.2f} |")
    lines += ["", f"Run time {time.perf_counter() - t0:.0f} s."]
    lines += ["", *environment_lines()]
    print(f"done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 200, "adjust_robust.md")


if __name__ == "__main__":
    main()
