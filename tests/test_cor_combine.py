"""Combining repeated trials honestly (issue 21): the consistency test and random effects."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from exodesign.cli import main
from exodesign.cor import fit_trial
from exodesign.cor.combine import combine
from exodesign.exceptions import FitError
from exodesign.simulate import simulate_trial
from exodesign.trial import write_trial_csv

CHI2_3_95 = 7.814727903251178


@pytest.fixture(scope="module")
def template(device):
    fit = fit_trial(simulate_trial(device, "right", np.array([0.01, 0.0, 0.005]), seed=1,
                                   n_samples=300), device)
    return dataclasses.replace(fit, systematic={}, warnings=())


def _coverage(template, m: int, spread: np.ndarray, reps: int, seed: int) -> tuple[float, float]:
    """Share of repetitions whose 95 % ellipsoid holds the true mean COR; and without the scale."""
    rng = np.random.default_rng(seed)
    hits, unscaled = 0, 0
    for _ in range(reps):
        mu = rng.normal(size=3) * 0.01
        fits = []
        for _ in range(m):
            sd = rng.uniform(0.5, 1.5, 3) * 1e-3
            centre = mu + rng.normal(size=3) * spread + rng.normal(size=3) * sd
            fits.append(dataclasses.replace(template, centre=centre, covariance=np.diag(sd**2)))
        fit, test = combine(fits)
        e = fit.centre - mu
        d2 = float(e @ np.linalg.solve(fit.covariance, e))
        hits += d2 <= CHI2_3_95
        unscaled += d2 * test.scale <= CHI2_3_95
    return hits / reps, unscaled / reps


@pytest.mark.parametrize(("m", "spread", "low"), [
    (2, np.full(3, 0.010), 0.92),                   # isotropic spread 10 mm, two trials
    (3, np.full(3, 0.010), 0.92),                   # three trials
    (3, np.array([0.017, 0.003, 0.003]), 0.88),     # a spread mostly along x
])
def test_random_effects_coverage_is_sane(template, m, spread, low):
    covered, unscaled = _coverage(template, m, spread, reps=400, seed=m)
    assert low <= covered <= 0.995, covered
    # the small-sample scale is what brings it there: plain random effects fall short
    assert unscaled < covered - 0.05, (unscaled, covered)


def test_agreeing_trials_are_a_fixed_effect_combination(template):
    rng = np.random.default_rng(7)
    fits = [dataclasses.replace(template, centre=np.array([0.01, 0.0, 0.005])
                                + rng.normal(size=3) * 1e-4, covariance=np.eye(3) * 1e-8)
            for _ in range(3)]
    fit, test = combine(fits)
    assert test.consistent and test.scale == 1.0 and not test.between.any()
    np.testing.assert_allclose(fit.covariance, np.eye(3) * 1e-8 / 3, rtol=1e-9)


@pytest.fixture(scope="module")
def apart(tmp_path_factory, device):
    """Two clean trials whose CORs are 20 mm apart (the issue's case)."""
    folder = tmp_path_factory.mktemp("apart")
    out = []
    for name, cor, seed in (("a", (10, 0, 5), 1), ("b", (30, 0, 5), 2)):
        path = folder / f"{name}.csv"
        write_trial_csv(simulate_trial(device, "right", np.array(cor) * 1e-3, seed=seed,
                                       n_samples=1000), path)
        out.append(path)
    return out


def test_two_trials_20_mm_apart_never_come_back_as_one_cor_within_a_millimetre(apart, capsys):
    assert main(["fit", str(apart[0]), "--repeat", str(apart[1]), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    c = out["consistency"]
    assert not c["consistent"] and c["model"] == "random effects" and c["dof"] == 3
    assert c["chi2"] > 100 and c["p_value"] < 1e-6
    assert len(c["trial_cor_mm"]) == 2
    cov = np.array(out["cor_cov_mm2"])
    assert np.sqrt(cov[0, 0]) > 5.0  # along the 20 mm separation
    for trial in c["trial_cor_mm"]:  # each trial's COR is inside the combined 95 % ellipsoid
        e = np.array(trial) - np.array(out["cor_mm"])
        assert e @ np.linalg.solve(cov, e) <= CHI2_3_95
    assert out["quality"]["verdict"] in ("doubtful", "unusable")
    assert "disagree" in out["quality"]["reason"]


def test_disagreeing_trials_can_be_refused(apart, capsys):
    code = main(["fit", str(apart[0]), "--repeat", str(apart[1]), "--on-disagreement",
                 "refuse"])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == ""
    err = captured.err.strip()
    assert "\n" not in err and "chi-squared" in err
    assert "trial 1 COR [10.0" in err and "trial 2 COR [30.0" in err


def test_refuse_raises_in_python(template):
    far = [dataclasses.replace(template, centre=np.array([x, 0.0, 0.0]),
                               covariance=np.eye(3) * 1e-8) for x in (0.0, 0.02)]
    with pytest.raises(FitError, match="disagree"):
        combine(far, on_disagreement="refuse")


def test_a_combination_is_doubtful_for_what_more_trials_narrow_not_for_a_shared_migration(
        template):
    from exodesign.cor.combine import Consistency, combined_verdict

    agree = Consistency(chi2=1.0, dof=3, p_value=0.8, consistent=True,
                        between=np.zeros((3, 3)), scale=1.0, trial_centres=np.zeros((2, 3)))
    mm2 = 1e-6
    # 8 mm along x that more trials average down: doubtful, though each trial was too
    random = dataclasses.replace(template, covariance=np.diag([64.0, 1.0, 1.0]) * mm2,
                                 systematic={})
    word, why = combined_verdict(random, agree, ["doubtful", "doubtful"])
    assert word == "doubtful" and "SD up to 8.0 mm" in why and "trial" not in why
    # the same 8 mm, most of it a migration the trials share: good, and it says why
    g = np.array([7.4e-3, 0.0, 0.0])
    shared = dataclasses.replace(random, systematic={"migration_quadratic_x": g})
    word, why = combined_verdict(shared, agree, ["doubtful", "doubtful"])
    assert word == "good" and "shoulder's migration" in why
    # one more trial on three narrows an 8 mm random part less than one more on one: with a
    # shared 4.4 mm beside 6.7 mm of random part, doubtful for one trial, not for three
    from exodesign.cor.quality import repeat_gain

    assert repeat_gain(8e-3, 8e-3, 3) < repeat_gain(8e-3, 8e-3, 1)
    part = dataclasses.replace(random, systematic={"migration_quadratic_x": np.array(
        [4.4e-3, 0.0, 0.0])})
    assert combined_verdict(part, agree, ["good"])[0] == "doubtful"
    assert combined_verdict(part, agree, ["good", "good", "good"])[0] == "good"
    # an unusable trial in the combination, or trials that disagree: doubtful
    assert combined_verdict(shared, agree, ["good", "unusable"])[0] == "doubtful"
    apart = dataclasses.replace(agree, chi2=40.0, p_value=1e-8, consistent=False)
    word, why = combined_verdict(shared, apart, ["good", "good"])
    assert word == "doubtful" and "disagree" in why


def _with_shared(template, rng, g_first, g_second, sd=1e-3):
    """Two fits of one COR whose shared term (one value z ~ N(0, 1)) shifts each by its g."""
    z = rng.normal()
    fits = []
    for g in (g_first, g_second):
        centre = np.array([0.01, 0.0, 0.005]) + g * z + rng.normal(size=3) * sd
        fits.append(dataclasses.replace(template, centre=centre,
                                        covariance=np.eye(3) * sd**2 + np.outer(g, g),
                                        systematic={"migration_amplitude_x": g}))
    return fits


def test_a_shared_term_counts_by_what_it_shifts_differently(template):
    # One shoulder's migration (a value the trials share) turned into a different shift by
    # each trial's motion: 5 mm along x in one, 1 mm in the other. The trials' difference then
    # holds 4 mm per SD of it, which the test must count (it is not a disagreement), while a
    # shift both trials share cancels exactly.
    rng = np.random.default_rng(11)
    apart_g = (np.array([0.005, 0.0, 0.0]), np.array([0.001, 0.0, 0.0]))
    fired = [not combine(_with_shared(template, rng, *apart_g))[1].consistent
             for _ in range(400)]
    assert np.mean(fired) <= 0.085           # its nominal 5 %: 400 trials, 3.2 SD above
    # Counting the shared term as cancelling (the test before: the random parts alone) fires
    # on four in ten of them.
    from exodesign.cor.combine import between_trial_variance

    qs = [between_trial_variance([np.eye(3) * 1e-6] * 2,
                                 np.stack([f.centre for f in _with_shared(template, rng,
                                                                          *apart_g)]))[0]
          for _ in range(400)]
    assert np.mean(np.asarray(qs) > 7.815) > 0.3
    # A shift both trials share leaves Q as if there were none (P X = 0).
    same = np.array([0.004, 0.002, -0.001])
    fits = _with_shared(template, rng, same, same)
    bare = [dataclasses.replace(f, systematic={}, covariance=np.eye(3) * 1e-6) for f in fits]
    assert combine(fits)[1].chi2 == pytest.approx(combine(bare)[1].chi2, rel=1e-9)


def test_the_spread_estimate_is_dersimonian_laird_without_shared_terms():
    from exodesign.cor.combine import between_trial_variance

    rng = np.random.default_rng(3)
    covs = [np.diag(rng.uniform(0.5, 2.0, 3)) * 1e-6 for _ in range(4)]
    centres = rng.normal(size=(4, 3)) * 3e-3
    q, tau2 = between_trial_variance(covs, centres)
    w = [np.linalg.inv(c) for c in covs]
    s = sum(w)
    mean = np.linalg.solve(s, sum(wi @ ci for wi, ci in zip(w, centres, strict=True)))
    q_dl = sum((ci - mean) @ wi @ (ci - mean) for wi, ci in zip(w, centres, strict=True))
    denom = np.trace(s) - np.trace(np.linalg.solve(s, sum(wi @ wi for wi in w)))
    assert q == pytest.approx(q_dl, rel=1e-9)
    assert tau2 == pytest.approx(max(0.0, (q_dl - 9) / denom), rel=1e-9)
    assert tau2 > 0


def test_the_between_trial_spread_leaves_out_what_shared_terms_shift_differently():
    # Five trials of one centre with a real spread between them (10 mm along x, 3 mm on the
    # others) and a shared term (one value) that each trial's motion turns into a different
    # shift along x (-6 ... +6 mm per SD). The method of moments must take the shifts'
    # differences out of the trials' scatter: their sample variance (22.5 mm^2) is no spread.
    from exodesign.cor.combine import between_trial_covariance

    rng = np.random.default_rng(5)
    g = [np.array([v, 0.0, 0.0]) * 1e-3 for v in (-6.0, -3.0, 0.0, 3.0, 6.0)]
    shared = [np.concatenate(g)]
    covs = [np.eye(3) * 1e-6] * 5
    with_shared, without = [], []
    for _ in range(600):
        z = rng.normal()
        centres = np.stack([gi * z + rng.normal(size=3) * np.array([0.010, 0.003, 0.003])
                            + rng.normal(size=3) * 1e-3 for gi in g])
        with_shared.append(between_trial_covariance(covs, centres, shared)[0, 0] * 1e6)
        without.append(between_trial_covariance(covs, centres)[0, 0] * 1e6)
    # 100 mm^2 and the positive part's small bias: 103.5 over 20 x 600 draws (SD of a mean
    # of 600: 2.8); ignoring the shifts, 123.8 (SD 2.9). 113.5 lies 3.5 SDs from either.
    assert 90.0 <= np.mean(with_shared) <= 113.5
    assert np.mean(without) > 113.5


def test_two_trials_q_is_the_difference_against_its_own_covariance(template):
    # With two trials Q is the difference of the CORs against the covariance of that
    # difference: both random parts and what each shared term shifts differently,
    # d' (C1 + C2 + sum (g1 - g2)(g1 - g2)') d. And the spread estimate is (Q - 3) / tr P, with
    # P the stacked CORs' residual projector (computed here by hand).
    from exodesign.cor.combine import between_trial_variance

    g1 = {"zero": np.array([0.002, -0.001, 0.0]), "migration_x": np.array([0.004, 0.0, 0.003])}
    g2 = {"zero": np.array([0.001, 0.0, 0.0005]), "migration_x": np.array([0.0, 0.002, 0.001])}
    r1, r2 = np.diag([1.0, 2.0, 0.5]) * 1e-6, np.diag([0.5, 1.0, 3.0]) * 1e-6
    c1, c2 = np.array([0.01, 0.0, 0.005]), np.array([0.03, -0.02, 0.03])
    fits = [dataclasses.replace(template, centre=c, systematic=g,
                                covariance=r + sum(np.outer(v, v) for v in g.values()))
            for c, g, r in ((c1, g1, r1), (c2, g2, r2))]
    test = combine(fits)[1]
    d = c1 - c2
    s = r1 + r2 + sum(np.outer(g1[k] - g2[k], g1[k] - g2[k]) for k in g1)
    assert test.chi2 == pytest.approx(float(d @ np.linalg.solve(s, d)), rel=1e-9)
    v = np.block([[r1, np.zeros((3, 3))], [np.zeros((3, 3)), r2]])
    v += sum(np.outer(np.concatenate([g1[k], g2[k]]), np.concatenate([g1[k], g2[k]]))
             for k in g1)
    x = np.vstack([np.eye(3), np.eye(3)])
    vi = np.linalg.inv(v)
    p = vi - vi @ x @ np.linalg.solve(x.T @ vi @ x, x.T @ vi)
    shared = [np.concatenate([g1[k], g2[k]]) for k in sorted(g1)]
    q, tau2 = between_trial_variance([r1, r2], np.stack([c1, c2]), shared)
    assert q == pytest.approx(test.chi2, rel=1e-9)
    assert tau2 == pytest.approx(max(0.0, (q - 3) / np.trace(p)), rel=1e-9)
    assert tau2 > 0
