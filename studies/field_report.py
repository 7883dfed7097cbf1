"""The field study's report (``field_study.md``): its tables and words.

Imported by ``field_study.py`` as a sibling module (``python studies/field_study.py`` puts
``studies/`` on the path; ``tests/test_studies.py`` does the same). ``results`` is protocol ->
[(scenario, adjusted shoulders, notes)], as ``field_study.main`` builds it.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

PAPER_INITIAL_MM = 73.1
PAPER_FINAL_MM = 42.7
PAPER = "paper-circle"
SPIRAL = "spiral"


def finite(values) -> np.ndarray:
    return np.asarray([x for x in values if math.isfinite(x)], dtype=float)


def mean_sd(values, digits: int = 1) -> str:
    v = finite(values)
    if v.size == 0:
        return "–"
    sd = v.std(ddof=1) if v.size > 1 else 0.0
    return f"{v.mean():.{digits}f} ± {sd:.{digits}f}"


def fmt(value: float, spec: str = ".1f") -> str:
    return format(value, spec) if math.isfinite(value) else "–"


def avg(values) -> float:
    v = finite(values)
    return float(v.mean()) if v.size else math.nan


def median(values) -> float:
    v = finite(values)
    return float(np.median(v)) if v.size else math.nan


def pct(part: float, whole: float) -> str:
    return f"{100 * part / whole:.0f} %" if whole else "–"


def misalignment_table(results) -> list[str]:
    lines = ["| scenario | shoulders | initial measured | initial true | on-body: measured | "
             "on-body: true | full: measured | full: true | wearers without a recommendation "
             "|", "|---|---|---|---|---|---|---|---|---|"]
    for sc, sh, notes in results:
        cells = [mean_sd(getattr(s, k)[t] for s in sh)
                 for t, k in (("first", "meas_mm"), ("first", "true_mm"),
                              ("on_body", "meas_mm"), ("on_body", "true_mm"),
                              ("full", "meas_mm"), ("full", "true_mm"))]
        lines.append(f"| {sc.name} | {len(sh)} | " + " | ".join(cells)
                     + f" | {notes.no_recommendation} of {sc.n_people} |")
    lines.append(f"| paper | 3 participants | {PAPER_INITIAL_MM} | – | {PAPER_FINAL_MM} | – | "
                 f"– | – | – |")
    return lines


def refusal_text(results) -> list[str]:
    """Who got no recommendation, why, and how their shoulders differ from the adjusted ones."""
    out = []
    for sc, sh, notes in results:
        n_ref = notes.no_recommendation
        if not n_ref and not notes.unmeasurable:
            out.append(f"- {sc.name}: every wearer measured and adjusted.")
            continue
        why = Counter()
        for text, count in notes.refused.items():
            for part in text.split("; "):
                why[part.split(": ", 1)[-1]] += count
        reasons = ", ".join(f"{reason} ({c} shoulder{'s' if c != 1 else ''})" for reason, c in
                            sorted(why.items(), key=lambda kv: (-kv[1], kv[0])))
        out.append(f"- {sc.name}: {n_ref} of {sc.n_people} wearers got no recommendation "
                   f"(an `unusable` trial-1 fit of at least one arm: {reasons or 'none'}); "
                   f"{notes.unmeasurable} not measurable (the slide cannot follow even a "
                   f"15° cap). Initial true misalignment of the refused wearers' shoulders "
                   f"{mean_sd(notes.refused_true_mm)} mm, of the adjusted ones "
                   f"{mean_sd(s.true_mm['first'] for s in sh)} mm.")
    return out


def breakdown_table(results) -> list[str]:
    lines = ["| scenario | plan | floor | range limits | tool (true) | tool predicts | added by "
             "the limits | added by the estimate | share of the remaining caused by the limits "
             "| Kasa (true) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for sc, sh, _ in results:
        for plan in ("on_body", "full"):
            f0 = avg(s.floor_mm[plan] for s in sh)
            f1 = avg(s.oracle_mm[plan] for s in sh)
            f2 = avg(s.true_mm[plan] for s in sh)
            pr = avg(s.predicted_mm[plan] for s in sh)
            limits = max(f1 - f0, 0.0) if sh else math.nan    # >= 0 up to float rounding
            share = 100 * limits / f2 if sh and f2 > 0 else math.nan
            lines.append(f"| {sc.name} | {plan.replace('_', '-')} | {fmt(f0)} | {fmt(f1)} | "
                         f"{fmt(f2)} | {fmt(pr)} | {fmt(limits, '+.1f')} | "
                         f"{fmt(f2 - f1, '+.1f')} | {fmt(share, '.0f')} % | "
                         f"{fmt(avg(s.kasa_mm[plan] for s in sh))} |")
    return lines


def bounds_table(device, results) -> list[str]:
    lines = ["| scenario | wearers | any bound | " + " | ".join(
        f"{a.name}" for a in device.axes if a.on_body) + " |",
        "|---|---|---|" + "---|" * sum(a.on_body for a in device.axes)]
    for sc, _, notes in results:
        ex = notes.limits
        n = len(ex)
        cells = []
        for a in device.axes:
            if not a.on_body:
                continue
            needs = [lim.needs * 1e3 for _, lims, _ in ex.values() for lim in lims
                     if lim.axis == a.name]
            cells.append(f"{100 * len(needs) / max(n, 1):.0f} % (+{np.median(needs):.0f} mm)"
                         if needs else "0 %")
        anyb = sum(1 for _, lims, _ in ex.values() if lims)
        lines.append(f"| {sc.name} | {n} | {100 * anyb / max(n, 1):.0f} % | "
                     + " | ".join(cells) + " |")
    return lines


def estimate_table(results) -> list[str]:
    lines = ["| motion | scenario | shoulders fitted | verdicts good / doubtful / unusable | "
             "default fit error | median error | median SD | in its 95 % ellipsoid | Kasa "
             "error | COR moves (start pose → mean) | part of the COR undetermined | "
             "half-angle < 50° needed | wearers not measurable | no recommendation |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for protocol, res in results.items():
        for sc, _, notes in res:
            ff = notes.first
            v = Counter(f.verdict for f in ff)
            cov = finite(f.covered for f in ff)
            small = sum(1 for f in ff if f.half_angle < 50.0)
            lines.append(
                f"| {protocol} | {sc.name} | {len(ff)} | {v['good']} / {v['doubtful']} / "
                f"{v['unusable']} | {mean_sd(f.err_mm for f in ff)} | "
                f"{fmt(median(f.err_mm for f in ff))} | {fmt(median(f.sd_mm for f in ff))} | "
                f"{pct(cov.sum(), cov.size)} | {mean_sd(f.kasa_err_mm for f in ff)} | "
                f"{mean_sd(f.drift_mm for f in ff)} | {sum(not f.determined for f in ff)} | "
                f"{small} of {len(ff)} | {notes.unmeasurable} | {notes.no_recommendation} |")
    return lines


def cap_table(results) -> list[str]:
    """Trial-1 fits by the cap the slide could follow, over every scenario of a motion."""
    lines = ["| motion | half-angle | shoulders | unusable | part of the COR undetermined | "
             "median error | median SD | in its 95 % ellipsoid |",
             "|---|---|---|---|---|---|---|---|"]
    for protocol, res in results.items():
        ff = [f for _, _, notes in res for f in notes.first]
        for half in sorted({f.half_angle for f in ff}, reverse=True):
            group = [f for f in ff if f.half_angle == half]
            cov = finite(f.covered for f in group)
            lines.append(f"| {protocol} | {half:g}° | {len(group)} | "
                         f"{pct(sum(f.verdict == 'unusable' for f in group), len(group))} | "
                         f"{sum(not f.determined for f in group)} | "
                         f"{fmt(median(f.err_mm for f in group))} | "
                         f"{fmt(median(f.sd_mm for f in group))} | {pct(cov.sum(), cov.size)} |")
    return lines


def ablation_table(ablation) -> list[str]:
    lines = ["| motion | errors, fit | COR error | along the arm | median SD | in its 95 % "
             "ellipsoid | good / doubtful / unusable | part undetermined |",
             "|---|---|---|---|---|---|---|---|"]
    for protocol, rows in ablation.items():
        for label, (errs, along, sds, cover, verdicts) in rows.items():
            c = finite(cover)
            lines.append(f"| {protocol} | {label} | {mean_sd(errs, 2)} | {mean_sd(along, 2)} | "
                         f"{fmt(median(sds), '.2f')} | {pct(c.sum(), c.size)} | "
                         f"{verdicts['good']} / {verdicts['doubtful']} / "
                         f"{verdicts['unusable']} | {verdicts['undetermined']} |")
    return lines


def report(device, results, ablation, args, example) -> str:
    ranges = ", ".join(f"{a.name} ±{a.to_display(a.upper):g} mm ({a.to_display(a.step):g} mm "
                       f"notches{'' if a.on_body else ', off-body'})" for a in device.axes
                       if a.scope != "left")
    n_abl = len(next(iter(next(iter(ablation.values())).values()))[0])
    lines = [
        "# Field study: the paper's two-trial procedure on simulated wearers",
        "",
        f"`python studies/field_study.py{' --quick' if args.quick else ''}` (seed {args.seed}, "
        f"{results[PAPER][0][0].n_people} wearers per scenario). Wearers resampled from the "
        f"ANSUR II shoulder model (6,068 people, both sexes), both arms, `field` errors: sensor "
        f"and mechanism errors, zero offsets, l_init error, soft tissue and a shoulder that "
        f"moves with the arm (a scapulohumeral rhythm drawn per trial: non-linear in "
        f"elevation and plane, 0.3–0.8 mm/deg superior). Protocol `paper-circle` (the paper's "
        f"100° sector, {args.n_samples} samples at 100 Hz), default fit (ML; the literature's "
        f"nominal migration taken out of the points, the person's departure from it in the "
        f"covariance), one bilateral recommendation per wearer (stepped, mean over both "
        f"shoulders), trial 2 at the plan's setting. The tool gives no recommendation from an "
        f"`unusable` fit (SD above 20 mm, or part of the COR not determined): those wearers are "
        f"counted, with the reason, and left out of §1–3. The true misalignment is the distance "
        f"from the KCF origin to the true COR at the trial's start pose (arm horizontal); "
        f"the time-averaged COR a fit estimates lies a few mm from it (§4). §5 repeats the "
        f"procedure with the "
        f"tool's recommended motion, a spiral out to a 50° cap (`spiral`, same wearers and "
        f"samples). Device: the default Lucy-like model, {ranges}; right and left alike. "
        f"Statistics per shoulder (mean ± SD, mm).",
        "",
        "Paper (Ott et al. 2025, Sect. 6.2, 3 male participants): **73.1 mm initial → 42.7 mm "
        "after** the (on-body) adjustment, limited by the range.",
        "",
        "## 1. Misalignment before and after (measured = the fitted |COR|, as the paper "
        "reports; true = known in simulation)",
        "",
        *misalignment_table(results[PAPER]),
        "",
        "Wearers without a recommendation (`paper-circle`):",
        "",
        *refusal_text(results[PAPER]),
        "",
        "## 2. What the remaining (true) misalignment is made of",
        "",
        "Mean over the adjusted shoulders, mm. *Floor*: the best setting for the true COR with "
        "unlimited ranges (only the notches and, on-body, the fixed back height remain). *Range "
        "limits*: the best setting for the true COR within the device's ranges. *Tool*: the "
        "setting recommended from the fitted COR (default ML fit; *Kasa*: recommended from the "
        "paper's fit instead, taken as it is whatever its verdict). The differences are what "
        "the range limits and the COR estimate each add.",
        "",
        *breakdown_table(results[PAPER]),
        "",
        "## 3. Active bounds of the on-body plan (the redesign signal)",
        "",
        "Fraction of adjusted wearers whose recommended on-body setting sits on a bound that "
        "the unconstrained optimum lies beyond, and the median extra travel it would need.",
        "",
        *bounds_table(device, results[PAPER]),
        "",
        "## 4. The COR estimate at trial 1",
        "",
        "Every measured shoulder, adjusted or not. Error of the fitted COR against the trial's "
        "time-averaged true COR (the mean of the moving COR over the samples), mm; *median "
        "SD*: the fit's largest SD; *in its 95 % ellipsoid*: how often the truth lies inside "
        "the fit's 95 % ellipsoid (calibrated: about 95 %); a fit that leaves part of the COR "
        "undetermined is judged on its determined part (`CorFit.error`) and not in the "
        "ellipsoid count. *COR moves*: how far the time-averaged true COR lies from the true "
        "COR at the start pose, the one the true misalignments of §1–3 are measured to.",
        "",
        *estimate_table(results),
        "",
        "By the cap the slide could follow at the centred setting (all three scenarios; the "
        "paper's circle and the spiral both start at 50° and shrink where the ±40 mm slide "
        "cannot follow):",
        "",
        *cap_table(results),
        "",
        f"What the migration handling buys (right arm, {n_abl} wearers of the first scenario, "
        f"same trials within a motion; *along the arm*: the error's component along the start "
        f"arm direction, mm, fully determined fits only). *Default fit*: the literature's "
        f"nominal migration taken out, the "
        f"person's spread in the covariance. *Fitted linear rate*: `migration=\"fit\"`, a "
        f"rate estimated with the sphere (right for a linear migration, not for a shoulder). "
        f"*No migration model*: `shoulder=\"rigid\"` and the self-calibration without the "
        f"`migration_*` candidates: the moving COR is ignored. *Without migration*: the "
        f"same errors with the moving shoulder removed (what the other errors cost; and what "
        f"holding the nominal costs a shoulder that does not move).",
        "",
        *ablation_table(ablation),
        "",
        "## 5. The recommended motion: a 50° spiral",
        "",
        "The same wearers, seeds and procedure with `spiral` (half-angle 50°, smaller where the "
        "slide cannot follow) instead of the paper's circle.",
        "",
        *misalignment_table(results[SPIRAL]),
        "",
        *refusal_text(results[SPIRAL]),
        "",
        *breakdown_table(results[SPIRAL]),
        "",
        "## Figures",
        "",
        "- `field_study_misalignment.png`: initial against final misalignment per adjusted "
        "shoulder (paper's circle measured and true, spiral true), with the paper's mean.",
        f"- `field_study_adjustment_space.png`: the paper's figure 8 for simulated wearer "
        f"#{example[2]} ({example[0].name}): segment CORs of both trials in the adjustment "
        f"space of the right arm." if example is not None else
        "- no `field_study_adjustment_space.png`: no wearer got a recommendation.",
        "",
    ]
    return "\n".join(lines)
