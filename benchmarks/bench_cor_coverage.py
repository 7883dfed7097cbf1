"""Coverage of the reported COR uncertainty (issue 11), side by side with the alternatives.

For each error model — ``noise`` (white), ``paper-3d`` (the rigid mock-up: play, backlash,
ADC), ``field`` (worn device: soft tissue, migration, offsets, play), ``correlated``
(Gauss–Markov sensor noise), ``cuff-lag`` (a compliant cuff: the slide 50 ms behind the arm)
and ``cuff-slip`` (the cuff slips 3 mm for 2 s; the last three new in issue 11) — N seeded
trials of the default protocol (spiral, 50° half-angle, 2000 samples at 100 Hz, right arm)
with a misalignment drawn uniformly within ±25 mm per axis; ``cuff-lag`` also on
``spiral-return`` (out and back along the spiral, where a lag is measurable). Each trial is
fitted by

- ``ml`` (the default) with the reported covariance ``cor_cov_mm2`` (block jackknife,
  Hotelling-scaled, floored, model discrepancy) and with its white-noise covariance
  ``cor_cov_fisher_mm2`` — what every release before issue 11 reported;
- ``geometric`` (plain geometric least squares on the contact points) with its covariance;
- ``kasa`` (the seed paper's fit) with its own block-jackknife covariance (bias included);
- ``ml, all blocks``: the default without leaving out outlying time blocks
  (``reject_blocks=False``);
- ``ml, zeros trusted``: the default with ``zero_sd_deg=0`` — what a trial that states no
  zero tolerance gets. ``field`` draws its sensors' zero offsets with a 1° SD and its trials
  state that tolerance (``Trial.zero_sd``, a trial CSV's ``# zero_sd_deg: 1.0``), which the
  default takes into the covariance; the other models' trials state none (the same fit as
  ``ml``);
- ``ml+declared``: the default with the tolerance the setup would declare on the command line
  (:data:`DECLARED`: ``lag_sd_ms`` 50 for ``cuff-lag``; none for the others).

Coverage is the share of trials whose 95 % ellipsoid ``eᵀ C⁻¹ e ≤ 7.815`` holds the truth (the
simulated COR averaged over the trial), with its Monte-Carlo standard error; the target is
90–98 %. Also the median and 90th percentile error and the median reported SD (``√trace C``).

The accuracy of the default fit before issue 11 on the same trials was measured once from its
commit (bd0acc1); :data:`BEFORE_ISSUE_11` quotes it, with that provenance.

Run: ``python benchmarks/bench_cor_coverage.py [--mc N] [--out FILE]`` (N = 200 by default);
results in ``benchmarks/results/cor_coverage.md``.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from environment import environment_lines
from monte_carlo_cli import main_mc
from spiral_trials import spiral_trials

from exodesign import Device
from exodesign.cor import fit_trial
from exodesign.exceptions import FitError

MODELS = (("noise", "spiral"), ("paper-3d", "spiral"), ("field", "spiral"),
          ("correlated", "spiral"), ("cuff-lag", "spiral"), ("cuff-lag", "spiral-return"),
          ("cuff-slip", "spiral"))
CHI2_95_3 = 7.815
ROWS = (("ml", "reported"), ("ml", "fisher"), ("ml, all blocks", "reported"),
        ("ml, zeros trusted", "reported"), ("ml+declared", "reported"),
        ("geometric", "reported"), ("kasa", "reported"))
VARIANTS: dict[str, dict[str, bool | float]] = {"ml, all blocks": {"reject_blocks": False},
                                                "ml, zeros trusted": {"zero_sd_deg": 0.0}}
"""The default fit with one option changed, by row name."""
BEFORE_ISSUE_11 = ("Accuracy before issue 11, same 200 `field` trials (the default fit of commit "
                   "bd0acc1, run once from that checkout with the same seeds): median 3.397 mm, "
                   "90th percentile 6.722 mm.")
DECLARED: dict[str, dict[str, float]] = {"cuff-lag": {"lag_sd_ms": 50.0}}
"""The tolerance a user of that setup would declare (``--lag-sd-ms``): the ``cuff-lag`` slide
lags by 50 ms; the other models' timing is right."""


def run(mc: int) -> str:
    device = Device.default()
    lines = [f"# COR uncertainty coverage ({mc} trials per error model)", "",
             "Spiral 50°, 2000 samples, right arm, misalignment uniform within ±25 mm. "
             "Coverage of the 95 % ellipsoid (target 90–98 %) ± its Monte-Carlo SE; errors "
             "against the time-averaged true COR.", "",
             "| errors | protocol | fit | covariance | coverage | median error mm | "
             "p90 error mm | median SD mm | trials |",
             "|---|---|---|---|---|---|---|---|---|"]
    t_start = time.perf_counter()
    paired: list[str] = []
    for model, protocol in MODELS:
        hits: dict[tuple[str, str], list[bool]] = {r: [] for r in ROWS}
        errs: dict[str, list[float]] = {"ml": [], "ml, all blocks": [], "ml, zeros trusted": [],
                                        "ml+declared": [], "geometric": [], "kasa": []}
        sds: dict[tuple[str, str], list[float]] = {r: [] for r in ROWS}
        trials = spiral_trials(device, model, 11, protocol)
        cut = kept_term = unseen_lag = 0
        while len(errs["ml"]) < mc:
            trial, truth = next(trials)
            try:
                fits = {m: fit_trial(trial, device, method=m) for m in errs
                        if m not in VARIANTS and m != "ml+declared"}
                fits.update({m: fit_trial(trial, device, **kw) for m, kw in VARIANTS.items()})
                fits["ml+declared"] = fit_trial(trial, device, **DECLARED.get(model, {}))
            except FitError:
                continue
            for m, fit in fits.items():
                errs[m].append(float(np.linalg.norm(fit.centre - truth)) * 1e3)
            cut += bool(fits["ml"].quality and fits["ml"].quality.rejected_spans)
            kept_term += bool(fits["ml"].calibration)
            unseen_lag += any(w.startswith("a slide lag is hard to tell")
                              for w in fits["ml"].warnings)
            for m, which in ROWS:
                fit = fits[m]
                C = fit.covariance if which == "reported" else fit.covariance_fisher
                assert C is not None
                e = fit.centre - truth
                q = float(e @ np.linalg.solve(C, e)) if np.all(np.isfinite(C)) else math.inf
                hits[(m, which)].append(q <= CHI2_95_3)
                sds[(m, which)].append(math.sqrt(float(np.trace(C))) * 1e3)
        for m, which in ROWS:
            h = np.asarray(hits[(m, which)], dtype=float)
            p = float(h.mean())
            se = math.sqrt(p * (1 - p) / h.size)
            e = np.asarray(errs[m])
            label = {"reported": "reported (cor_cov_mm2)",
                     "fisher": "white-noise (before issue 11)"}[which]
            lines.append(f"| {model} | {protocol} | {m} | {label} | {100 * p:.1f} % ± "
                         f"{100 * se:.1f} | {np.median(e):.3f} | {np.percentile(e, 90):.3f} | "
                         f"{np.median(sds[(m, which)]):.3f} | {h.size} |")
        d = np.asarray(errs["ml"]) - np.asarray(errs["geometric"])
        se_d = d.std(ddof=1) / math.sqrt(d.size)
        paired.append(f"| {model} | {protocol} | {d.mean():+.4f} ± {se_d:.4f} | "
                      f"{np.median(d):+.4f} | {100 * np.mean(d < 0):.1f} % | "
                      f"{100 * np.mean(d > 0):.1f} % | {cut} | {kept_term} | {unseen_lag} |")
        print(f"{model} ({protocol}): done ({time.perf_counter() - t_start:.0f} s)",
              file=sys.stderr)
    lines += ["", "Default (`ml`) against a plain geometric fit, paired on the same trials "
              "(error difference ml − geometric, mm; negative: the default is closer to the "
              "truth):", "",
              "| errors | protocol | mean difference ± SE | median difference | ml closer | "
              "geometric closer | trials where ml left out blocks | trials where ml kept a "
              "calibration term | trials warned of an unseen slide lag |",
              "|---|---|---|---|---|---|---|---|---|", *paired]
    lines += ["", f"Run time {time.perf_counter() - t_start:.0f} s."]
    if mc == 200:
        lines += ["", BEFORE_ISSUE_11]
    lines += ["", *environment_lines()]
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 200, "cor_coverage.md")


if __name__ == "__main__":
    main()
