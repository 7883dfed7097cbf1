"""What coverage a *right* covariance gives when a few bounded person parameters dominate.

The migration's consider covariance holds the literature's spread of people, which the ranges
give as uniform (superior 0.3–0.8 mm/°, medial 0–0.4, ...). A COR error made of ``k`` such
parameters, ``e = G u`` with ``u`` uniform with unit variance per component and ``G`` (3, k)
fixed, has covariance ``G Gᵀ`` exactly; yet its 95 % χ² ellipsoid holds it more often than
95 %, because a uniform has no tails: with ``k = 3`` it can never leave it by much. So on a
moving shoulder whose error is mostly the person's departure, coverage above the 90–98 % band
at an error/SD scale of 1 is what a right covariance does, and the scale is the yardstick
(``benchmarks/results/cor_coverage.md``: the independent ±40° rhythm, five uniform
parameters, 99.0 % at scale 0.93).

Per row: ``k`` uniform components (``G`` drawn once per row, normal entries), mixed with
Gaussian noise holding a share of the variance (0 %, 25 %, 50 %): coverage of the 95 %
ellipsoid and the scale ``√(mean eᵀC⁻¹e / 3)`` over N draws. ``numpy.random.default_rng(k)``.

Run: ``python benchmarks/bench_uniform_coverage.py [--mc N] [--out FILE]`` (N = 10⁶); results in
``benchmarks/results/uniform_coverage.md``.
"""

from __future__ import annotations

import time

import numpy as np
from environment import environment_lines
from monte_carlo_cli import main_mc

CHI2_95_3 = 7.814727903251178
COMPONENTS = (3, 5, 8, 20)
GAUSSIAN_SHARES = (0.0, 0.25, 0.5)


def coverage(k: int, gaussian_share: float, n: int) -> tuple[float, float]:
    """(coverage, scale) of the right 95 % ellipsoid for ``k`` uniform components."""
    rng = np.random.default_rng(k)
    g = rng.normal(size=(3, k))
    u = rng.uniform(-np.sqrt(3.0), np.sqrt(3.0), (n, k))
    bounded = u @ g.T * np.sqrt(1.0 - gaussian_share)
    cov_bounded = g @ g.T * (1.0 - gaussian_share)
    noise_cov = np.diag(np.diag(g @ g.T)) * gaussian_share
    e = bounded + rng.standard_normal((n, 3)) @ np.linalg.cholesky(noise_cov).T \
        if gaussian_share > 0 else bounded
    q = np.einsum("ij,ij->i", e @ np.linalg.inv(cov_bounded + noise_cov), e)
    return float(np.mean(q <= CHI2_95_3)), float(np.sqrt(np.mean(q) / 3.0))


def run(mc: int) -> str:
    t0 = time.perf_counter()
    lines = [f"# Coverage of a right covariance when bounded person parameters dominate ({mc} "
             f"draws per cell)", "",
             "An error `e = G u + n` of `k` uniform components `u` (unit variance each) and "
             "Gaussian noise `n` holding the given share of the variance, against its exact "
             "covariance: coverage of the 95 % ellipsoid / error-SD scale. Module docstring: "
             "why.", "",
             "| uniform components | " + " | ".join(f"Gaussian share {100 * s:.0f} %"
                                                   for s in GAUSSIAN_SHARES) + " |",
             "|---|" + "---|" * len(GAUSSIAN_SHARES)]
    for k in COMPONENTS:
        cells = []
        for share in GAUSSIAN_SHARES:
            cover, scale = coverage(k, share, mc)
            cells.append(f"{100 * cover:.1f} % / {scale:.2f}")
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    lines += ["", f"Run time {time.perf_counter() - t0:.0f} s.", "", *environment_lines()]
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 1_000_000, "uniform_coverage.md")


if __name__ == "__main__":
    main()
