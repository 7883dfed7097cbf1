"""Does ``fit --repeat`` cover the truth when trials disagree? (issue 21)

Synthetic repeated fits (``combine`` only; no trial is simulated): each trial's COR is
``μ + b_i + ε_i`` with a between-trial spread ``b_i`` (isotropic, or mostly along x) and the
trial's own error ``ε_i ~ N(0, C_i)``, ``C_i`` diagonal with SDs uniform in 0.5–1.5 mm, and
``μ`` the truth. Reported: how often the combined 95 % ellipsoid holds ``μ`` (target 95 %),
the mean of ``e' C⁻¹ e`` (3 when calibrated), and how often the trials were found to disagree,
for 2, 3 and 5 trials. ``numpy.random.default_rng(seed)`` per cell.

Run: ``python benchmarks/bench_combine_coverage.py [--mc N] [--out FILE]`` (N = 1000 per cell
by default); results in ``benchmarks/results/combine_coverage.md``.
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
from exodesign.simulate import simulate_trial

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
    lines += ["", f"Run time {time.perf_counter() - t0:.0f} s.", "", *environment_lines()]
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 1000, "combine_coverage.md")


if __name__ == "__main__":
    main()
