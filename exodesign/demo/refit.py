"""The demo's check trial put to use: both trials' CORs combined, and the final plan from them.

A ``doubtful`` fit's advice is to repeat the trial (a second trial's COR checks the first, and
averages down the part of the SD repeats do not share). The demo's second trial is recorded at
the recommended setting, so its COR is in another KCF; for the default device (a KCF that only
translates) and in general, the first trial's COR is moved into the KCF at the second setting
through the torso frame (``c' = R₂ᵀ (o₁ + R₁ c − o₂)``, ``Σ' = M Σ Mᵀ`` with ``M = R₂ᵀ R₁``),
and the two fits are combined as ``exodesign fit A --repeat B`` does
(:func:`exodesign.cor.combine.combine`: inverse-covariance weights, and the spread between the
trials in the covariance when they disagree). The final plan starts from the second setting.
A first fit the tool calls ``unusable`` (it refuses to instruct from it) is repeated at the
same setting and the two are combined the same way before the first plan.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from exodesign.adjust import Cor
from exodesign.cor import CorFit
from exodesign.cor.combine import Consistency, combine, combined_verdict
from exodesign.device import Device, Side


def in_kcf_at(device: Device, side: Side, fit: CorFit, measured: Mapping[str, float],
              target: Mapping[str, float]) -> CorFit:
    """``fit`` (COR in the ``side`` KCF at ``measured``) expressed in the KCF at ``target``."""
    p1, p2 = device.kcf_pose(measured)[side], device.kcf_pose(target)[side]
    r1, r2 = np.asarray(p1.rotation), np.asarray(p2.rotation)
    m = r2.T @ r1
    t = r2.T @ (np.asarray(p1.translation) - np.asarray(p2.translation))
    cov = np.asarray(fit.covariance, dtype=float)
    return dataclasses.replace(
        fit, centre=m @ np.asarray(fit.centre) + t, covariance=m @ cov @ m.T,
        points=np.asarray(fit.points) @ m.T + t,
        systematic={k: m @ np.asarray(g) for k, g in fit.systematic.items()},
        gauge_centre=None if fit.gauge_centre is None else m @ fit.gauge_centre + t,
        covariance_fisher=None)


@dataclasses.dataclass(frozen=True)
class Combined:
    """Both trials' COR of one arm in the KCF at the second setting.

    Attributes:
        fit: the combined fit.
        consistency: the test that the two trials agree.
        verdict: the combined verdict and its reason.
        cor: the COR for :func:`~exodesign.adjust.recommend`, with that verdict.
    """

    fit: CorFit
    consistency: Consistency
    verdict: tuple[str, str]
    cor: Cor


def combine_trials(device: Device, side: Side,
                   trials: Sequence[tuple[CorFit, Mapping[str, float]]],
                   setting: Mapping[str, float], label: str) -> Combined:
    """Fits of an arm, each with the setting it was measured at, combined in one KCF.

    The combination is in the KCF at ``setting``; ``label`` names the COR in messages.
    """
    moved = [in_kcf_at(device, side, f, at, setting) for f, at in trials]
    fit, test = combine(moved)
    verdicts = [f.quality.verdict()[0] if f.quality is not None else "good" for f, _ in trials]
    word, reason = combined_verdict(fit, test, verdicts)
    cor = Cor(np.asarray(fit.centre), covariance=np.asarray(fit.covariance),
              label=f"{side} COR ({label})", setting=dict(setting),
              verdict=word, verdict_reason=reason)
    return Combined(fit, test, (word, reason), cor)
