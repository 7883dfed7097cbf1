import numpy as np
from scipy import stats

from exodesign.cor import fit_trial
from exodesign.cor.bounds import protocol_bound
from exodesign.simulate import simulate_trial

COR = np.array([0.008, -0.006, 0.012])


def test_bias_corrected_and_ml_beat_kasa_at_small_range(device):
    errs = {m: [] for m in ("kasa", "hyper", "ml")}
    for seed in range(12):
        trial = simulate_trial(device, "right", COR, protocol="cap", errors="noise", seed=seed,
                               n_samples=300, half_angle_deg=15.0)
        for m in errs:
            errs[m].append(fit_trial(trial, device, method=m).error(COR))
    med = {m: float(np.median(v)) for m, v in errs.items()}
    assert med["hyper"] < 0.6 * med["kasa"]
    assert med["ml"] < 0.6 * med["kasa"]


def test_covariance_is_calibrated_and_near_the_bound(device):
    """The 95 % ellipsoid holds the truth in 89–99 % of 150 seeded trials, a band that a
    covariance 2× too small (≈ 73 % expected, 81 % here) or 2× too large (≈ 99.9 %, 100 % here)
    falls out of on the same trials."""
    bound = protocol_bound(device, "right", COR, protocol="cap", errors="noise",
                           n_samples=300, half_angle_deg=30.0)
    q, d2 = [], []
    for seed in range(150):
        trial = simulate_trial(device, "right", COR, protocol="cap", errors="noise",
                               seed=100 + seed, n_samples=300, half_angle_deg=30.0)
        fit = fit_trial(trial, device)
        e = fit.centre - COR
        q.append(float(e @ np.linalg.solve(fit.covariance, e)))
        d2.append(float(e @ e))
    m2 = np.asarray(q)
    limit = stats.chi2.ppf(0.95, 3)
    band = (0.89, 0.99)
    assert band[0] <= float(np.mean(m2 <= limit)) <= band[1]
    assert not band[0] <= float(np.mean(m2 / 0.5 <= limit)) <= band[1]
    assert not band[0] <= float(np.mean(m2 / 2.0 <= limit)) <= band[1]
    ratio = np.sqrt(np.mean(d2)) / bound.rms
    assert 0.8 < ratio < 1.25  # RMS error against the KCR bound (1.04 in the benchmark)
