"""``report.md`` of the demo: what was done and what came out, in mm, for a person."""

from __future__ import annotations

import math
from typing import Any

_STAGE_WORDS = {"measured": "where measured", "recommended": "after the first plan",
                "final": "after the final plan"}


def _norm(v: list[float | None]) -> float:
    return math.sqrt(sum((x or 0.0) ** 2 for x in v))


def _fmt(v: list[float | None]) -> str:
    return "(" + ", ".join("–" if x is None else f"{x:+.1f}" for x in v) + ")"


def _sds(v: list[float | None]) -> str:
    return " / ".join("–" if s is None else f"{s:.1f}" for s in v)


def _trial_rows(side: str, arm: dict[str, Any]) -> list[str]:
    rows = []
    for t in arm["trials"]:
        role = {"first": "1", "repeat": "1 (repeat)", "check": "2 (check)"}[t["role"]]
        rows.append(f"| {side} | {role} | {t['half_angle_deg']:g}° | **{t['verdict']}** | "
                    f"{_fmt(t['fit']['cor_mm'])} | {_sds(t['fit']['cor_sd_mm'])} | "
                    f"{_norm(t['true_mean_cor_kcf_mm']):.1f} | {t['error_mm']:.1f} |")
    c = arm["combined"]
    rows.append(f"| {side} | all combined | – | **{c['verdict']}** | {_fmt(c['cor_mm'])} | "
                f"{_sds(c['cor_sd_mm'])} | – | – |")
    return rows


def _per_side(adj: dict[str, Any], key: str) -> dict[str, float]:
    v = adj[key]
    return v if isinstance(v, dict) else {adj["sides"][0]: v}


def _plan_line(name: str, adj: dict[str, Any]) -> list[str]:
    before, after = _per_side(adj, "residual_before_mm"), _per_side(adj, "residual_mm")
    plan = {"none": "no change", "on_body": "on-body", "full": "full"}[adj["recommended"]]
    lines = [f"{name}: **{plan}** plan (misalignment at the fitted COR: " + "; ".join(
        f"{s} {before[s]:.1f} → {after[s]:.1f} mm" for s in after) + ")", ""]
    lines += [f"1. {step}" for step in adj["instructions"]]
    if adj["limits"]:
        lines += ["", "Range limits that stop the plan: " + "; ".join(adj["limits"]) + "."]
    return [*lines, ""]


def _wearer_section(w: dict[str, Any]) -> list[str]:
    where = ("at the setting sized from the body measurements" if
             w["sized_from_body_measurements"] else "at the centred setting")
    lines = [f"### {w['subject']} ({w['sex']})", "",
             f"First trials {where} "
             f"({', '.join(f'{k} {v:+g}' for k, v in w['measured_setting_mm'].items())}).", "",
             "| arm | trial | spiral cap | verdict | fitted COR in KCF (x, y, z mm) | "
             "SD x / y / z (mm) | true misalignment (mm) | fit error (mm) |",
             "|---|---|---|---|---|---|---|---|"]
    for side, arm in w["arms"].items():
        lines += _trial_rows(side, arm)
    lines += ["", "The combined row is every trial of the arm in the KCF at the recommended "
              "setting (what the final plan starts from).", ""]
    lines += _plan_line("First plan (from the first trials)", w["adjustment"])
    lines += _plan_line("Final plan (from every trial, starting at the recommended setting)",
                        w["final_adjustment"])
    lines += ["What the simulation knows (true misalignment, mm, to the first trial's true "
              "time-averaged centre):", "",
              "| arm | centred | " + " | ".join(_STAGE_WORDS.values())
              + " | verdict of the truth |",
              "|---|---|---|---|---|---|"]
    for side, arm in w["arms"].items():
        t = arm["true_misalignment_mm"]
        more = within_rounding(arm)
        word = ("**worse** after the final plan" if arm["truly_worse_after_final"] else
                f"not worse after the final plan beyond the report's rounding ({more:.2f} mm "
                f"more)" if more else "not worse after the final plan")
        if arm["truly_worse_after_first_plan"] and arm["truly_worse_after_final"]:
            word += "; the first plan left it worse, and the check trial did not show it"
        elif arm["truly_worse_after_first_plan"]:
            word += "; the first plan alone left it worse, the check trial caught it"
        lines.append(f"| {side} | {t['centred']:.1f} | {t['measured']:.1f} | "
                     f"{t['recommended']:.1f} | {t['final']:.1f} | {word} |")
    notes = [n for n in w["reader_warnings"] if "spiral" in n or "sized" in n or
             "repeated" in n]
    if notes:
        lines += ["", *[f"- {n}" for n in notes]]
    return [*lines, ""]


def within_rounding(arm: dict[str, Any]) -> float:
    """Millimetres more the final plan truly left an arm, when within the 0.1 mm rounding.

    Such an arm is not counted as worse (``WORSE_TOL``) but is named; 0 when it ends no
    further off than measured (to 0.005 mm).
    """
    t = arm["true_misalignment_mm"]
    more = float(t["final"]) - float(t["measured"])
    return more if more >= 0.005 and not arm["truly_worse_after_final"] else 0.0


def within_rounding_named(results: dict[str, Any]) -> list[str]:
    """``wearer_b left by 0.02 mm``: each arm :func:`within_rounding` finds further off."""
    more = [(w["subject"], side, within_rounding(a)) for w in results["wearers"]
            for side, a in w["arms"].items()]
    return [f"{subject} {side} by {mm:.2f} mm" for subject, side, mm in more if mm]


def truth_summary(results: dict[str, Any]) -> str:
    """One sentence: did any plan leave a shoulder truly worse?"""
    arms = [(w["subject"], s, a) for w in results["wearers"] for s, a in w["arms"].items()]
    final = [f"{w} {s}" for w, s, a in arms if a["truly_worse_after_final"]]
    slight = within_rounding_named(results)
    first = [f"{w} {s}" for w, s, a in arms if a["truly_worse_after_first_plan"]]
    verdicts = [t["verdict"] for _, _, a in arms for t in a["trials"]]
    counts = ", ".join(f"{verdicts.count(v)} {v}" for v in ("good", "doubtful", "unusable")
                       if verdicts.count(v))
    head = ("By the truth the simulation knows, " + (
        "no shoulder ends the session worse than it was measured"
        + (f" by more than the report's 0.1 mm rounding ({len(arms)} shoulders; "
           f"{', '.join(slight)})" if slight else f" ({len(arms)} shoulders)")
        if not final else f"the final plan left {', '.join(final)} worse"))
    head += (f"; the first plan alone left {', '.join(first)} worse (by the truth), which the "
             f"check trial and the final plan undid." if first and not final else ".")
    return (f"{head} Fit verdicts over all {len(verdicts)} trials: {counts}.")


def report_markdown(results: dict[str, Any]) -> str:
    """The demo's report as Markdown."""
    dev = results["device"]
    pop = results["population"]
    lines = [
        "# exodesign demo", "",
        f"Device **{dev['name']}**; example wearers from `{results['example_wearers']}` "
        f"(ANSUR II people, see the file's header). Each wearer: the device sized from the "
        f"body measurements (the ANSUR model's centres); per arm, simulated trials with the "
        f"`{results['protocol']}` motion out to a "
        f"{results['protocol_half_angles_deg'][0]:g}° cap (a smaller one only where the "
        f"slide cannot follow it) and `{results['errors']}` errors (one shoulder rhythm per "
        f"wearer), written as trial CSVs and read back, fitted (maximum likelihood in sensor "
        f"space, with self-calibration); a bilateral recommendation within the device's "
        f"ranges from each fit combined with what the sizing knew (the centre within "
        f"{results['sizing_sd_mm']:g} mm per axis of the model's; refused from an `unusable` "
        f"fit; a side's own scales move only for an expected gain of at least "
        f"{results['min_gain_mm']:g} mm and a {100 * results['min_confidence']:g} % chance of "
        f"ending better than not moving); a check trial at the recommended setting; the final "
        f"plan from every trial of the arm combined (seed {results['seed']}).", "",
        truth_summary(results), "",
        "## Fits and recommendations", "",
        "True values are the simulated COR averaged over the trial (the COR migrates with arm "
        "elevation in the `field` model); a fit's error is measured against it. SDs are the "
        "fit's per-axis standard deviations in the KCF (whose axes are the torso's: x "
        "anterior, y superior, z to the right). On a worn device (`field`) the SDs are "
        "about ±10 mm along the arm: with one contact point the person's departure from the "
        "literature's shoulder migration cannot be told from the centre, and a second trial "
        "of the same shoulder shares it. The verdict counts only what a second trial checks "
        "or narrows: `doubtful` when the soft tissue's part of an SD (what a repeat averages "
        "down) exceeds the 5 mm notch pitch and a repeat would narrow the SD by at least "
        "1 mm, or when a time block disagrees or was left out; "
        "each verdict's reason is in `results.json`. The check trial is the second trial a "
        "doubtful verdict asks for.", "",
    ]
    for w in results["wearers"]:
        lines += _wearer_section(w)
    redesign = ", ".join(f"{a} [{lo:+g}, {hi:+g}]" for a, (lo, hi) in pop["ranges_mm"].items())
    lines += [
        "## Population: ANSUR II", "",
        f"{pop['population']['n_subjects']} people ({pop['population']['source']}), "
        f"accommodated when one setting puts both shoulders within {pop['tolerance_mm']:g} mm "
        f"of the KCF origins.", "",
        f"- the device's ranges accommodate **{100 * pop['accommodated_fraction']:.1f} %**;",
        f"- the least-travel redesign for {100 * pop['target']:.0f} % adds "
        f"**{pop['added_travel_mm']:.0f} mm** of travel in all "
        f"({pop['redesign']['method']}, optimal: {pop['redesign']['optimal']}) and "
        f"accommodates {100 * pop['accommodated_fraction_redesign']:.1f} %: {redesign} mm.",
    ]
    for sex, g in pop.get("by_sex", {}).items():
        lines.append(f"- {sex}: {100 * g['accommodated_fraction']:.1f} % now, "
                     f"{100 * g['accommodated_fraction_redesign']:.1f} % redesigned")
    files = results["files"]
    lines += ["", "## Files", "",
              *[f"- `{f}`: the 3D scene of one wearer (open it in a browser)"
                for f in files["scenes"]],
              *[f"- `{f}`" for f in files["figures"]],
              "", "The adjustment-space figures show each trial's segment CORs (a plain sphere "
              "fit per segment of the motion), their mean (triangle) and the trial's fitted "
              "COR (star), which is the one in the tables: the whole-trial fit with "
              "self-calibration and the migration model. The two differ by a few mm; each "
              "panel's title says by how much.", "",
              "- `trials/`: the trial CSVs", "- `results.json`: every number above", ""]
    return "\n".join(lines)
