"""Tuning the jackknife's block length (``covariance.BLOCK_TIMES``; issue 20), tuning seeds only.

The block jackknife cuts a trial into blocks of ``BLOCK_TIMES · τ̂`` samples (``τ̂`` the
residuals' integrated autocorrelation time, :func:`~exodesign.cor.covariance.correlation_time`)
and corrects the blocks' first-order bias ``τ̂ / (2 b)``. ``τ̂`` of a 20-s trial under noise of
a 0.5-s correlation time is itself uncertain by about half, and its error and the variance's
go together: a trial whose slow noise happened to be weak reads a short ``τ̂``, gets short
blocks and a correction too small for the bias it has. This table shows, per block length, the
coverage of the 95 % ellipsoid and the error/SD scale, overall and in the third of the fits
with the shortest ``τ̂`` (the same fits for every block length), on the rows whose ``τ̂`` lies
where the choice matters (on the moving shoulder the blocks are floored at 8), and on white
noise (where they are capped at 100) to show it does not.

Draws: the ``tuning`` set of ``bench_cor_coverage.py`` (spiral field rng 11, simulator seeds
from 1; independent trials from seed 1000), never a reported one. ``BLOCK_TIMES`` was chosen
from this table; ``benchmarks/results/cor_coverage.md`` (the report seeds) shows what it does
on trials it was not chosen on.

Run: ``python benchmarks/tune_block_times.py [--mc N] [--out FILE]`` (N = 200 per row by
default); results in ``benchmarks/results/block_times_tuning.md``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterator

import numpy as np
from bench_cor_coverage import CHI2_95_3, sources
from environment import environment_lines
from monte_carlo_cli import main_mc

import exodesign.cor.covariance as covariance
from exodesign import Device
from exodesign.cor import fit_trial
from exodesign.cor.covariance import right_mean_statistic
from exodesign.exceptions import FitError
from exodesign.trial import Trial
from exodesign.typing import FloatArray

CANDIDATES = (3.0, 4.0, 5.0, 6.0, 8.0)
"""Block lengths tried, in correlation times (4 was the value before this table)."""

ROWS = ("mock-up `noise`, spiral", "mock-up `correlated`, spiral", "mock-up `paper-3d`, spiral",
        "mock-up `cuff-slip`, spiral", "independent: AR(1) 0.3°/0.3 mm, τ 0.5 s, Lissajous")
"""The coverage benchmark's rows (:func:`bench_cor_coverage.sources`, tuning set) tabled."""


def measure(trials: Iterator[tuple[Trial, FloatArray]], mc: int, device: Device
            ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Per fit not refused: ``eᵀC⁻¹e``, the block count, ``τ̂`` (samples), the SD over the
    white-noise SD and the mean ``eᵀC⁻¹e`` a right covariance shows on the fit's design."""
    q, blocks, tau, ratio, right = [], [], [], [], []
    for _ in range(mc):
        trial, truth = next(trials)
        try:
            fit = fit_trial(trial, device)
        except FitError:
            continue
        assert fit.quality is not None
        if fit.quality.verdict()[0] == "unusable" or not np.all(np.isfinite(fit.covariance)):
            continue
        e = fit.centre - truth
        q.append(float(e @ np.linalg.solve(fit.covariance, e)))
        blocks.append(fit.quality.n_blocks)
        right.append(right_mean_statistic(3, fit.quality.n_blocks, fit.quality.pivot_quantiles))
        tau.append(fit.quality.correlation_time)
        ratio.append(math.sqrt(float(np.trace(fit.covariance))
                               / float(np.trace(fit.covariance_fisher))))
    return (np.asarray(q), np.asarray(blocks, float), np.asarray(tau), np.asarray(ratio),
            np.asarray(right))


def summary(q: FloatArray, right: FloatArray) -> str:
    """Coverage ± SE and error/SD scale of a set of ``eᵀC⁻¹e``, and the scale a right
    covariance on those fits' designs shows (``right``: its mean ``eᵀC⁻¹e`` per fit)."""
    cover = float(np.mean(q <= CHI2_95_3))
    se = math.sqrt(cover * (1 - cover) / q.size)
    return (f"{100 * cover:.1f} % ± {100 * se:.1f} | {math.sqrt(float(np.mean(q)) / 3):.2f} "
            f"({math.sqrt(float(np.mean(right)) / 3):.2f})")


def run(mc: int) -> str:
    device = Device.default()
    lines = [f"# Tuning the jackknife's block length ({mc} trials per row, tuning seeds)", "",
             "Tuning set only (`benchmarks/tune_block_times.py`); the report set is "
             "`cor_coverage.md`. Coverage of the 95 % ellipsoid ± its Monte-Carlo SE and "
             "the error/SD scale √(mean eᵀC⁻¹e / 3) (in brackets the scale a right covariance "
             "shows on the same fits' designs, from each fit's simulated reference: below 1 "
             "on few blocks, `covariance.right_mean_statistic`), over all fits not refused "
             "and over the "
             "third with the shortest correlation time read (τ̂; the same fits in every "
             "row of a trial set); the median block count and the median SD over the "
             "white-noise SD.", "",
             "| trials | block length, τ̂ | coverage | scale | shortest τ̂: coverage | "
             "shortest τ̂: scale | median blocks | SD / white-noise SD |",
             "|---|---|---|---|---|---|---|---|"]
    t0 = time.perf_counter()
    default = covariance.BLOCK_TIMES
    try:
        trials = {label: make for label, make, _ in sources(device, "tuning")}
        for label in ROWS:
            make = trials[label]
            for times in CANDIDATES:
                covariance.BLOCK_TIMES = times   # read by choose_blocks at each fit
                q, blocks, tau, ratio, right = measure(make(), mc, device)
                short = tau <= np.quantile(tau, 1 / 3)
                lines.append(f"| {label} | {times:g} | {summary(q, right)} | "
                             f"{summary(q[short], right[short])} | "
                             f"{np.median(blocks):.0f} | {np.median(ratio):.2f} |")
                print(f"{label}, {times:g}: done ({time.perf_counter() - t0:.0f} s)",
                      file=sys.stderr)
    finally:
        covariance.BLOCK_TIMES = default
    lines += ["", f"Run time {time.perf_counter() - t0:.0f} s.", "", *environment_lines()]
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 200, "block_times_tuning.md")


if __name__ == "__main__":
    main()
