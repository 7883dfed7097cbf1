"""The per-user recommendation and the population study solve one per-person problem alike.

``adjust.recommend_batch`` (objective ``worst``, the enumeration / box least squares of adjust)
and ``redesign.Accommodator`` (closed form for axis-aligned sliders) must give every person the
same best worse-shoulder misalignment, on random devices (random pitches and ranges through
:func:`~exodesign.redesign.whatif.what_if`), random populations with one-sided people, and
constructed ties, so that a study and a per-user recommendation can never disagree on who fits.
The per-user ``recommend`` (full plan, ``worst``) is checked against both on a few people.
"""

from __future__ import annotations

import numpy as np
import pytest

from exodesign import Device
from exodesign.adjust import recommend, recommend_batch
from exodesign.population import Population
from exodesign.redesign import Accommodator
from exodesign.redesign.whatif import what_if

BASE = Device.default()
TOL = 0.008


def random_device(rng: np.random.Generator) -> Device:
    ranges, steps = {}, {}
    for a in BASE.axes:
        lo, hi = -0.01 * int(rng.integers(1, 5)), 0.01 * int(rng.integers(1, 5))
        ranges[a.name] = (lo, hi)
        steps[a.name] = float(rng.choice([0.0025, 0.005, 0.01]))
    return what_if(BASE, ranges=ranges, step=steps, on_body=["height"] if rng.random() < .5
                   else ())


def population(rng: np.random.Generator, dev: Device, m: int) -> Population:
    o = dev.kcf_origin()
    right = o["right"] + rng.normal(0, 0.025, (m, 3))
    left = o["left"] + (right - o["right"]) * np.array([1, 1, -1]) + rng.normal(0, .01, (m, 3))
    # ties: CORs half a height notch above the centre on both sides, half a width notch out
    k = m // 4
    step_h = dev.axis("height").step
    right[:k] = o["right"] + np.array([0.0, 0.5 * step_h, 0.5 * dev.axis("width_right").step])
    left[:k] = o["left"] + np.array([0.0, 0.5 * step_h, -0.5 * dev.axis("width_left").step])
    cor = np.stack([right, left], axis=1).reshape(-1, 3)
    subject = np.repeat([f"s{i}" for i in range(m)], 2)
    side = np.tile(["right", "left"], m)
    keep = np.ones(2 * m, dtype=bool)
    keep[2 * k::7] = False                                   # some one-sided people
    return Population(subject[keep], side[keep], cor[keep])


def batch_values(dev: Device, pop: Population, stepped: bool,
                 lower: np.ndarray | None = None, upper: np.ndarray | None = None
                 ) -> np.ndarray:
    """Per-person worse-shoulder best misalignment by adjust's batch solver (sides grouped)."""
    subj = pop.subjects
    out = np.full(subj.n, np.nan)
    for pattern in ((True, True), (True, False), (False, True)):
        rows = np.flatnonzero(np.all(subj.present == pattern, axis=1))
        if rows.size == 0:
            continue
        cors = {s: subj.cor[rows, k] for k, s in enumerate(("right", "left")) if pattern[k]}
        res = recommend_batch(dev, cors, objective="worst", stepped=stepped, lower=lower,
                              upper=upper)
        out[rows] = res.objective
    return out


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_batch_and_accommodation_agree_on_random_devices(seed: int) -> None:
    rng = np.random.default_rng(seed)
    dev = random_device(rng)
    pop = population(rng, dev, 48)
    acc = Accommodator(dev, pop, TOL)
    ours = acc.evaluate()
    theirs = batch_values(dev, pop, stepped=True)
    np.testing.assert_allclose(ours.misalignment, theirs, rtol=0, atol=1e-12)
    assert np.array_equal(ours.accommodated, theirs <= TOL + 1e-12)
    # grown ranges (a redesign) on the notch grid of each axis
    grow = np.array([a.step * int(rng.integers(0, 3)) for a in dev.axes])
    lo, hi = dev.lower - grow, dev.upper + grow
    mis, _ = acc.best(lo, hi)
    np.testing.assert_allclose(mis, batch_values(dev, pop, True, lo, hi), rtol=0, atol=1e-12)
    # continuous settings (box least squares + golden section against the parabola closed form)
    mis_c, _ = acc.best(dev.lower, dev.upper, continuous=True)
    np.testing.assert_allclose(mis_c, batch_values(dev, pop, stepped=False), rtol=0, atol=1e-9)


def test_constructed_ties_agree_with_the_per_user_recommendation() -> None:
    rng = np.random.default_rng(7)
    dev = random_device(rng)
    pop = population(rng, dev, 16)
    acc = Accommodator(dev, pop, TOL)
    ours = acc.evaluate().misalignment
    subj = pop.subjects
    poses = dev.kcf_pose()
    for i in (0, 1, 5, 9):                                   # 0 and 1 are constructed ties
        sides = [s for k, s in enumerate(("right", "left")) if subj.present[i, k]]
        cors = {s: np.asarray(poses[s].rotation).T @ (subj.cor[i, ("right", "left").index(s)]
                                                       - poses[s].translation) for s in sides}
        adj = recommend(dev, cors, objective="worst")
        assert adj.full.objective == pytest.approx(ours[i], abs=1e-12)
    half = np.hypot(0.5 * dev.axis("height").step, 0.5 * dev.axis("width_right").step)
    assert ours[0] == pytest.approx(half, abs=1e-12)           # the tie is where it was built


def general_device(folder) -> Device:  # type: ignore[no-untyped-def]
    """The default device with its right width slider tilted 20° forward (not axis-aligned)."""
    from exodesign._resources import urdf_dir

    urdf = (urdf_dir() / "lucy_like.urdf").read_text()
    head, tail = urdf.split('<joint name="width_right"', 1)
    tail = tail.replace('<axis xyz="0 0 1"/>', '<axis xyz="0.3420201 0 0.9396926"/>', 1)
    (folder / "tilted.urdf").write_text(head + '<joint name="width_right"' + tail)
    spec = (urdf_dir() / "lucy_like.toml").read_text().replace('"lucy_like.urdf"',
                                                                 '"tilted.urdf"')
    (folder / "tilted.toml").write_text(spec)
    return Device.load(folder / "tilted.toml")


def test_batch_and_general_accommodation_agree(tmp_path) -> None:  # type: ignore[no-untyped-def]
    dev = general_device(tmp_path)
    acc = Accommodator(dev, population(np.random.default_rng(5), dev, 20), TOL)
    assert acc.kcf.separable is None                       # the general (SOCP + window) path
    pop = population(np.random.default_rng(5), dev, 20)
    ours = acc.evaluate()
    theirs = batch_values(dev, pop, stepped=True)
    # the general path reports the continuous optimum (a lower bound) for people it cannot fit
    fit = ours.accommodated
    np.testing.assert_allclose(ours.misalignment[fit], theirs[fit], rtol=0, atol=1e-12)
    assert np.array_equal(fit, theirs <= TOL + 1e-12)
    assert np.all(ours.misalignment[~fit] <= theirs[~fit] + 1e-9)
    mis_c, _ = acc.best(dev.lower, dev.upper, continuous=True)
    np.testing.assert_allclose(mis_c, batch_values(dev, pop, stepped=False), rtol=0, atol=1e-6)
