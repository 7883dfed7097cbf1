"""Calibration of the reported COR uncertainty (issue 20), on seeds apart from the tuning ones.

Two seed sets (:data:`SEED_SETS`): ``tuning`` — the draws every constant of the estimator was
chosen on while it was developed (the spiral field of ``rng_seed`` 11, as the earlier coverage
benchmark, and the independent trials' seeds 1000–5999 used in passing); ``report`` — draws
no constant is chosen on, only reported in ``benchmarks/results/cor_coverage.md`` (their own
misalignments, people and noise: :data:`SEED_SETS`; a constant changed since, such as
``BLOCK_TIMES``, was chosen on the tuning set before the report set was run again). The
tuning set's table is ``cor_coverage_tuning.md``; only the report set's is quoted.

Rows:

- the mock-up (``exodesign.simulate``): 50° spirals, 2000 samples at 100 Hz, right arm, a
  misalignment uniform within ±25 mm per axis, for the error models ``noise``, ``paper-3d``,
  ``correlated``, ``sensor-drift`` (one drifting angle sensor), ``field`` and
  ``migration-real`` (a shoulder that moves as published
  kinematics say, :class:`~exodesign.simulate.rhythm.ShoulderRhythm`), ``field-linear`` and
  ``migration-linear`` (the earlier mock-up's linear 0.28 mm/deg migration: outside the
  literature's range the fit's prior is built on, to show what a shoulder off it does; and
  fitted with ``--migration fit``, the linear model that is right there),
  ``cuff-lag`` (one-way, one-way with the slide's timing stated to ±50 ms — ``--lag-sd-ms
  50``, what a lab that knows its cuff's compliance would state — and out and back),
  ``daq-skew`` (the slide read 50 ms late, a pure delay: one-way with the timing stated to
  ±50 ms, and out and back), each lag also fitted with its form stated (``--lag-form
  first-order`` / ``delay``; the default ``either`` does not know which) and the delay as a
  first-order lag (what the fit did before the lag's form was an option), and ``cuff-slip``;
  and ``noise``, ``field`` and
  ``migration-real`` on the spiral out and back (``spiral-return``, which measures a slide lag),
  to show what that motion costs where there is no lag;
- trials made without the simulator (:mod:`independent_trials`): white noise and AR(1) noise
  on Lissajous and sweep motions of ±40°, and an independent scapulohumeral-rhythm migration
  on ±40° and ±25° motions.

Per row, over the fits the tool does not refuse (verdict ``unusable``): coverage of the 95 %
ellipsoid ± its Monte-Carlo SE (target 90–98 %), the error/SD scale ``√(mean eᵀC⁻¹e / 3)``
(target 0.85–1.2; coverage alone rewards inflation) beside the scale a right covariance
resting on the same fits' time blocks would show (below 1 on few blocks:
:func:`~exodesign.cor.covariance.right_mean_statistic`), median error and SD (``√trace C``), the
median and largest SD over the white-noise SD, and the share of fits judged ``doubtful`` and
refused (``unusable``), the share of the covered and of the missed fits judged ``doubtful``
(the verdict's false alarms and its detections), the median error of the ``good`` and of the
``doubtful`` fits, with a warning, in which the discrepancy test fired (its nominal size is
10 %), and in which the prior check found the shoulder's migration unlike the literature's (its
95 % level) and widened its covariance at all (:mod:`exodesign.cor.prior_check`). A plain
geometric fit's coverage and median error are beside them. A second table says, per finding
of the verdict, how often it is found and how often the fits it is found in miss their
ellipsoid against those it is not found in.

Run: ``python benchmarks/bench_cor_coverage.py [--mc N] [--set report|tuning] [--out FILE]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from environment import environment_lines
from independent_trials import Noise, Rhythm, make_trial
from spiral_trials import spiral_trials

from exodesign import Device
from exodesign.cor import fit_trial
from exodesign.cor.covariance import right_mean_statistic
from exodesign.exceptions import FitError
from exodesign.trial import Trial
from exodesign.typing import FloatArray

CHI2_95_3 = 7.815
RESULTS = Path(__file__).parent / "results"
SEED_SETS = {"tuning": (11, 1, 1000), "report": (2027, 1_000_001, 100_000)}
"""Set → (``rng_seed`` of the spiral field's misalignments, first simulator seed of its trials,
first seed of the independent trials). Until 2026-12-24 the report field's trials were
simulated with the tuning field's seeds 1, 2, ...: the same people and noise at other
misalignments."""
FIT_MIGRATION: dict[str, object] = {"migration": "fit"}
STATED_TIMING: dict[str, object] = {"lag_sd_ms": 50.0}
DELAY: dict[str, object] = {"lag_form": "delay"}
FIRST_ORDER: dict[str, object] = {"lag_form": "first-order"}
STATED_DELAY: dict[str, object] = {**STATED_TIMING, **DELAY}
STATED_FIRST_ORDER: dict[str, object] = {**STATED_TIMING, **FIRST_ORDER}
MOCKUP: tuple[tuple[str, str, dict[str, object]], ...] = (
    ("noise", "spiral", {}), ("paper-3d", "spiral", {}), ("correlated", "spiral", {}),
    ("sensor-drift", "spiral", {}), ("field", "spiral", {}), ("migration-real", "spiral", {}),
    ("field-linear", "spiral", {}),
    ("migration-linear", "spiral", {}), ("field-linear", "spiral", FIT_MIGRATION),
    ("migration-linear", "spiral", FIT_MIGRATION),
    ("cuff-lag", "spiral", {}), ("cuff-lag", "spiral", STATED_TIMING),
    ("cuff-lag", "spiral", STATED_FIRST_ORDER),
    ("cuff-lag", "spiral-return", {}), ("cuff-lag", "spiral-return", FIRST_ORDER),
    ("daq-skew", "spiral", STATED_TIMING), ("daq-skew", "spiral", STATED_DELAY),
    ("daq-skew", "spiral-return", {}), ("daq-skew", "spiral-return", DELAY),
    ("daq-skew", "spiral-return", FIRST_ORDER), ("cuff-slip", "spiral", {}),
    ("noise", "spiral-return", {}), ("field", "spiral-return", {}),
    ("migration-real", "spiral-return", {}))
"""The mock-up's rows: error model, protocol and the fit's options beyond the defaults
(``fit_trial`` keywords; the label names them as the CLI flags)."""
INDEPENDENT: dict[str, dict[str, object]] = {
    "white, Lissajous ±40°": {"noise": Noise()},
    "white, sweep ±40°": {"noise": Noise(), "kind": "sweep"},
    "AR(1) 0.3°/0.3 mm, τ 0.5 s, Lissajous": {"noise": Noise(0.1, 0.1, 0.3, 0.3, 0.5)},
    "rhythm, Lissajous ±40°": {"noise": Noise(), "rhythm": True},
    "rhythm, Lissajous ±25°": {"noise": Noise(), "rhythm": True, "span_deg": 25.0},
}


def independent(first_seed: int, spec: dict[str, object]) -> Iterator[tuple[Trial, FloatArray]]:
    seed = first_seed
    kw = dict(spec)
    rhythm = bool(kw.pop("rhythm", False))
    while True:
        rng = np.random.default_rng(seed)
        seed += 1
        cor = rng.uniform(-0.02, 0.02, 3)
        yield make_trial(rng, cor, rhythm=Rhythm.draw(rng) if rhythm else None,
                         **kw)  # type: ignore[arg-type]


FINDINGS = ("few-samples", "time-correlated", "structured", "noise", "discrepancy", "sd",
            "outlying-block", "rejected", "migration", "unlike")
"""The verdict's findings (:meth:`~exodesign.cor.quality.FitQuality.findings`) tabled, and
``unlike``: the prior check found the migration unlike the literature's shoulders
(``quality.migration_unlike``, named in the ``migration`` finding's text)."""


def row(label: str, trials: Iterator[tuple[Trial, FloatArray]], mc: int, device: Device,
        options: dict[str, object]) -> tuple[str, str]:
    """The row of the calibration table and of the findings table."""
    q, q_geo, err, err_geo, sd, ratio, right = [], [], [], [], [], [], []
    found: list[set[str]] = []
    doubtful: list[bool] = []
    by_word: dict[str, list[float]] = {}
    verdicts: dict[str, int] = {"good": 0, "doubtful": 0, "unusable": 0}
    warned = fired = failed = unlike = widened = 0
    n = 0
    while n < mc:
        trial, truth = next(trials)
        n += 1
        try:
            fit = fit_trial(trial, device, **options)  # type: ignore[arg-type]
            geo = fit_trial(trial, device, method="geometric")
        except FitError:
            failed += 1
            continue
        assert fit.quality is not None
        word, _ = fit.quality.verdict()
        verdicts[word] += 1
        warned += bool(fit.warnings)
        fired += bool(fit.quality.discrepancy_detected)
        unlike += bool(fit.quality.migration_unlike)
        widened += fit.quality.migration_scale > 1.0
        e = fit.centre - truth
        if word != "unusable" and np.all(np.isfinite(fit.covariance)):
            q.append(float(e @ np.linalg.solve(fit.covariance, e)))
            right.append(right_mean_statistic(3, fit.quality.n_blocks,
                                              fit.quality.pivot_quantiles))
            err.append(float(np.linalg.norm(e)) * 1e3)
            sd.append(math.sqrt(float(np.trace(fit.covariance))) * 1e3)
            ratio.append(math.sqrt(float(np.trace(fit.covariance))
                                   / float(np.trace(fit.covariance_fisher))))
            found.append({key for key, _ in fit.quality.findings()}
                         | ({"unlike"} if fit.quality.migration_unlike else set()))
            doubtful.append(word == "doubtful")
            by_word.setdefault(word, []).append(err[-1])
        g = geo.centre - truth
        if np.all(np.isfinite(geo.covariance)):
            q_geo.append(float(g @ np.linalg.solve(geo.covariance, g)))
        err_geo.append(float(np.linalg.norm(g)) * 1e3)
    qa = np.asarray(q)
    inside = qa <= CHI2_95_3
    cover = float(np.mean(inside)) if qa.size else math.nan
    se = math.sqrt(cover * (1 - cover) / qa.size) if qa.size else math.nan
    scale = math.sqrt(float(np.mean(qa)) / 3) if qa.size else math.nan
    right_scale = math.sqrt(float(np.mean(right)) / 3) if right else math.nan
    pct = {k: 100 * v / mc for k, v in verdicts.items()}
    doubt = np.asarray(doubtful, bool)

    def med(x: list[float]) -> float:
        return float(np.median(x)) if x else math.nan

    def share(flags: FloatArray, where: FloatArray) -> str:
        return f"{100 * float(np.mean(flags[where])):.0f}" if np.any(where) else "–"

    errors_by_word = " / ".join(f"{med(by_word[w]):.3g}" if w in by_word else "–"
                                for w in ("good", "doubtful"))
    line = (f"| {label} | {100 * cover:.1f} % ± {100 * se:.1f} | {scale:.2f} | "
            f"{right_scale:.2f} | {med(err):.3f} | "
            f"{med(sd):.3f} | {med(ratio):.2f} / {max(ratio, default=math.nan):.1f} | "
            f"{pct['good']:.1f} / {pct['doubtful']:.1f} / {pct['unusable']:.1f} % | "
            f"{share(doubt, inside)} / {share(doubt, ~inside)} % | "
            f"{errors_by_word} | "
            f"{100 * warned / mc:.1f} % | {100 * fired / mc:.1f} % | "
            f"{100 * unlike / mc:.1f} % ({100 * widened / mc:.0f} %) | "
            f"{100 * float(np.mean(np.asarray(q_geo) <= CHI2_95_3)):.1f} % | "
            f"{med(err_geo):.3f} | {qa.size} of {mc}{f' ({failed} failed)' if failed else ''} |")
    cells = []
    for key in FINDINGS:
        flag = np.array([key in f for f in found], bool)
        miss = ~inside
        cells.append(f"{100 * float(np.mean(flag)):.0f} ({share(miss, flag)} / "
                     f"{share(miss, ~flag)})" if flag.any() else "–")
    return line, f"| {label} | {100 * (1 - cover):.1f} % | " + " | ".join(cells) + " |"


Source = tuple[str, Callable[[], Iterator[tuple[Trial, FloatArray]]], dict[str, object]]


def flags(options: dict[str, object]) -> str:
    """The fit's options as the CLI's flags, for a row's label."""
    return "".join(f", `--{key.replace('_', '-')} "
                   f"{f'{value:g}' if isinstance(value, float) else value}`"
                   for key, value in options.items())


def sources(device: Device, which: str) -> list[Source]:
    """Each row's ``(label, trials, fit options)`` on the seed set ``which``."""
    spiral_seed, first_trial, first = SEED_SETS[which]
    out: list[Source] = []
    for model, protocol, options in MOCKUP:
        out.append((f"mock-up `{model}`, {protocol}{flags(options)}",
                    lambda m=model, p=protocol: spiral_trials(device, m, spiral_seed, p,
                                                              first_trial),
                    options))
    for k, (name, spec) in enumerate(INDEPENDENT.items()):
        out.append((f"independent: {name}",
                    lambda s=spec, k=k: independent(first + 10_000 * k, s), {}))
    return out


def run(mc: int, which: str) -> str:
    device = Device.default()
    about = ("no constant was chosen on them; they are only reported" if which == "report"
             else "the draws the constants were chosen on")
    lines = [f"# COR uncertainty calibration: the {which} seeds ({mc} trials per row)", "",
             f"Seed set `{which}` (`benchmarks/bench_cor_coverage.py`: {about}). "
             "Coverage of the 95 % ellipsoid (target 90–98 %) ± its Monte-Carlo SE and "
             "the error/SD scale √(mean eᵀC⁻¹e / 3) (target 0.85–1.2) over the fits the tool "
             "does not refuse; errors against the time-averaged true COR. Beside the scale, "
             "the scale a right covariance resting on these fits' time blocks alone shows, "
             "from each fit's simulated reference (`covariance.right_mean_statistic`: "
             "below 1 on few blocks, an ellipsoid scaled to hold 95 % on them being wider "
             "than right on average; the mean of the reference's 1st–99th percentiles, "
             "about 3 % below the full mean on 30 equal blocks); "
             "where stated tolerances or a migration's form add to the covariance, a right "
             "one's scale lies between it and 1.", "",
             "| trials | coverage | error/SD scale | a right covariance's scale (its design) | "
             "median error mm | median SD mm | SD / "
             "white-noise SD (median / max) | good / doubtful / unusable | doubtful: of the "
             "covered / of the missed | median error mm: good / doubtful | warned | "
             "discrepancy fired | migration unlike the literature's (widened at all) | "
             "geometric: coverage | geometric: median error mm | fits judged |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    findings = ["", "## What the verdict's findings tell", "",
                "Per finding (`FitQuality.findings`), over the fits not refused: how often it "
                "is found, and the share of fits outside their 95 % ellipsoid when it is found "
                "/ when it is not. A finding whose first share is no larger than its second "
                "does not tell a fit whose error exceeds its covariance; the verdict counts "
                "only `few-samples`, `sd` (the SD a repeat averages down), `outlying-block` "
                "and `rejected` (`exodesign/cor/quality.py`). `unlike`: the prior check found "
                "the shoulder's migration unlike the literature's (`quality.migration_unlike`).",
                "",
                "| trials | outside the ellipsoid | " + " | ".join(FINDINGS) + " |",
                "|---|---|" + "---|" * len(FINDINGS)]
    t0 = time.perf_counter()
    for label, make, options in sources(device, which):
        text, told = row(label, make(), mc, device, options)
        lines.append(text)
        findings.append(told)
        print(f"{label}: done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    lines += [*findings, "", f"Run time {time.perf_counter() - t0:.0f} s.", "",
              *environment_lines()]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--mc", type=int, default=200)
    parser.add_argument("--set", choices=sorted(SEED_SETS), default="report")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    text = run(args.mc, args.set)
    out = args.out or RESULTS / ("cor_coverage.md" if args.set == "report"
                                 else "cor_coverage_tuning.md")
    out.write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
