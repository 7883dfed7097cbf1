"""The prior predictive check of a human shoulder's migration (exodesign/cor/prior_check.py)."""

import numpy as np

from exodesign.cor.extended import Absorbed
from exodesign.cor.prior_check import UNLIKE_LEVEL_CHI2_3, migration_prior_check


def _columns(rng, n=600, p=5, m=6):
    """Fitted columns J, considered columns Jk (the first three the rates) and X = H⁻¹JᵀJk."""
    J = rng.normal(size=(n, p))
    Jk = rng.normal(size=(n, m)) + J @ rng.normal(size=(p, m))   # partly absorbed
    X = np.linalg.solve(J.T @ J, J.T @ Jk)
    return Absorbed(J, Jk, X)


def _residuals(rng, cols, kappa, noise=1.0):
    """What the fit leaves of the considered terms at ``kappa``, with white noise."""
    e = cols.Jk @ kappa + noise * rng.normal(size=cols.J.shape[0])
    return e - cols.J @ np.linalg.lstsq(cols.J, e, rcond=None)[0]


def test_within_the_priors_the_statistic_is_chi_squared_and_the_scale_stays_one():
    rng = np.random.default_rng(1)
    cols = _columns(rng)
    sds = np.array([0.3, 0.2, 0.25, 0.1, 0.15, 0.05])
    rates = np.array([True, True, True, False, False, False])
    stats, scales = [], []
    for _ in range(2000):
        check = migration_prior_check(cols, sds, rates, _residuals(rng, cols, sds * rng.normal(
            size=6)), 5)
        stats.append(check.statistic)
        scales.append(check.scale)
    stats = np.array(stats)
    # mean chi2(3) is 3 with SD sqrt(6 / 2000) = 0.055: a band of 4 SD; the 95 % quantile
    # exceeded in about 5 % (binomial SD 0.5 %)
    assert abs(stats.mean() - 3.0) < 0.22
    assert 0.035 < np.mean(stats > UNLIKE_LEVEL_CHI2_3) < 0.065
    # the scale is one unless the trial exceeds the prior's own scale (P(chi2_3 > 3) = 0.392,
    # binomial SD 0.011): it never narrows
    assert np.min(scales) == 1.0 and abs(np.mean(np.array(scales) > 1.0) - 0.392) < 0.045


def test_a_departure_outside_the_priors_widens_by_its_own_scale():
    rng = np.random.default_rng(2)
    cols = _columns(rng)
    sds = np.array([0.3, 0.2, 0.25, 0.1, 0.15, 0.05])
    rates = np.array([True, True, True, False, False, False])
    kappa = np.zeros(6)
    kappa[1] = 4 * sds[1]      # four prior SDs off in one rate
    check = migration_prior_check(cols, sds, rates, _residuals(rng, cols, kappa, 0.01), 5)
    assert check.unlike and check.dof == 3
    assert check.scale == check.statistic / 3 > 4.0
    assert abs(check.departure_sd[1]) > 3.0 > max(abs(check.departure_sd[0]),
                                                  abs(check.departure_sd[2]))


def test_nothing_to_check_without_rates():
    rng = np.random.default_rng(3)
    cols = _columns(rng)
    assert migration_prior_check(cols, np.ones(6), np.zeros(6, bool),
                                 _residuals(rng, cols, np.zeros(6)), 5) is None
