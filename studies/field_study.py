"""Field study: the paper's two-trial procedure on simulated wearers (Ott et al. 2025, Sect. 6).

The paper strapped its Lucy on three men with every adjustment axis centred, recorded the
stretched arm circling through markers on a 100° spherical sector, fitted the COR, adjusted the
sliders as recommended (without taking the device off) and measured again: the mean
misalignment fell from 73.1 mm to 42.7 mm, limited by the adjustment range. Here the same
procedure runs on wearers drawn from the ANSUR II shoulder model, both arms, with the `field`
error model (sensor and mechanism errors, zero offsets, l_init error, soft tissue, COR
migration):

1. trial 1 at the centred setting (both arms, `paper-circle`, 1000 samples = 10 s at 100 Hz);
2. fit each arm (the tool's default estimator; Kasa, the paper's, for comparison);
3. one bilateral recommendation: the on-body plan (what the paper did: no doffing between the
   trials) and the full plan (the device taken off to move the back height);
4. trial 2 at each plan's setting, fitted again.

Because the truth is known, the remaining misalignment splits into what the notches and the
fixed height leave even with unlimited ranges, what the range limits add, and what the COR
estimate's error adds. Scenarios add a per-shoulder normal scatter to the ANSUR model (posture,
how the back frame sits: what body dimensions cannot know); the largest one is chosen so that
the initial misalignment is near the paper's 73.1 mm. When the slide's ±40 mm travel cannot
follow the 100° circle, the wearer is asked for a smaller circle (half-angle 40°, 30°, ...).
With COR migration the true COR moves during a trial: a fit's error is measured against the
trial's time-averaged true COR (what the default fit estimates, and the alignment target).

Run:
    python studies/field_study.py            # 3 scenarios x 200 wearers, a few minutes
    python studies/field_study.py --quick    # a few wearers (what the test runs)

Writes field_study.md, field_study_misalignment.png and field_study_adjustment_space.png into
--out (default: studies/results/). Same seed, same bytes.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.figure import Figure

from exodesign import Device
from exodesign.adjust import recommend, recommend_batch
from exodesign.cor import fit_trial
from exodesign.cor.segments import fit_segments
from exodesign.cor.selfcal import DEFAULT_CANDIDATES, MIGRATION
from exodesign.exceptions import AdjustmentError, FitError, SimulationError
from exodesign.files import write_text_atomic
from exodesign.population import ansur_population
from exodesign.simulate import ERROR_PRESETS, ErrorModel, Migration, simulate_trial
from exodesign.viz import adjustment_space_figure, save_figure
from exodesign.viz.figures.paper import TrialCors

RESULTS = Path(__file__).resolve().parent / "results"
DPI = 110                   # figure resolution, dots per inch
PAPER_INITIAL_MM = 73.1     # Ott et al. 2025, Sect. 6.2: mean over 3 participants, centred
PAPER_FINAL_MM = 42.7       # ... after the recommended (on-body) adjustment
HALF_ANGLES_DEG = (50.0, 40.0, 30.0, 20.0, 15.0)   # the paper's 100° sector first
SIDES = ("right", "left")
N_SAMPLES = 1000            # 10 s at 100 Hz
TRIALS = ("first", "on_body", "full")


@dataclass(frozen=True)
class Scenario:
    """One population scenario: the ANSUR model plus a per-shoulder scatter (mm, SD per axis)."""

    name: str
    scatter_mm: float
    n_people: int


@dataclass
class Shoulder:
    """Everything measured for one shoulder (mm unless named otherwise)."""

    wearer: int
    side: str
    half_angle: dict[str, float]        # trial -> half-angle used, degrees
    true_mm: dict[str, float]           # trial -> true misalignment at that trial's setting
    meas_mm: dict[str, float]           # trial -> fitted misalignment |COR| at that setting
    fit_err_mm: float                   # |fit - truth| at trial 1, default estimator
    kasa_err_mm: float                  # |fit - truth| at trial 1, Kasa
    predicted_mm: dict[str, float]      # plan -> residual the tool predicts
    oracle_mm: dict[str, float]         # plan -> best residual for the TRUE COR, current ranges
    floor_mm: dict[str, float]          # plan -> best for the true COR, unlimited ranges
    kasa_mm: dict[str, float]           # plan -> true residual when recommending from Kasa


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def measure(device, side, cor_torso, setting, seed, errors="field", n_samples=N_SAMPLES):
    """One trial with the paper's circle, shrunk until the slide can follow it; and its fits."""
    for half in HALF_ANGLES_DEG:
        try:
            trial = simulate_trial(device, side, cor_torso=cor_torso, setting=setting,
                                   protocol="paper-circle", errors=errors, seed=seed,
                                   n_samples=n_samples, half_angle_deg=half)
        except SimulationError:
            continue
        return trial, half
    return None, math.nan


def run_scenario(device, sc: Scenario, seed: int, n_samples: int):
    """The two-trial procedure on every wearer of a scenario; returns (shoulders, notes)."""
    people = ansur_population(n=sc.n_people, seed=seed, scatter_mm=sc.scatter_mm)
    cor = people.subjects.cor                                   # (m, 2, 3) torso, m
    centred = device.check_setting(None)
    o0 = device.kcf_origin(centred)
    notes = {"unmeasurable": 0, "no_recommendation": 0, "limits": {}, "reasons": []}
    shoulders: list[Shoulder] = []
    # Oracles: the best setting for the TRUE CORs, on the notches, mean over both sides. The
    # paper reports mean misalignment, so this study recommends with objective='mean' too
    # (the tool's default is rms, docs/adjustment_and_studies.md).
    truth = {s: cor[:, k] for k, s in enumerate(SIDES)}
    need = np.abs(np.concatenate([cor[:, 0] - o0["right"], cor[:, 1] - o0["left"]])).max()
    wide = np.array([math.ceil((need + 0.02) / a.step) * a.step for a in device.axes])
    oracle = {"on_body": recommend_batch(device, truth, objective="mean", lock=("height",)),
              "full": recommend_batch(device, truth, objective="mean")}
    floor = {"on_body": recommend_batch(device, truth, objective="mean", lock=("height",),
                                        lower=device.lower - wide, upper=device.upper + wide),
             "full": recommend_batch(device, truth, objective="mean",
                                     lower=device.lower - wide, upper=device.upper + wide)}
    for i in range(cor.shape[0]):
        base = seed * 1_000_003 + 8 * i          # trial k, side j: base + 2k + j
        first = {}
        for j, side in enumerate(SIDES):
            trial, half = measure(device, side, cor[i, j], centred, base + j, n_samples=n_samples)
            if trial is None:
                break
            fit = fit_trial(trial, device)
            kasa = fit_trial(trial, device, method="kasa")
            c_true = np.array(trial.truth["cor_kcf_mm"]) * 1e-3
            c_mean = mean_path(trial)
            first[side] = (trial, half, fit, kasa, c_true, c_mean)
        if len(first) < 2:
            notes["unmeasurable"] += 1
            continue
        try:
            adj = recommend(device, {s: first[s][2] for s in SIDES}, centred, objective="mean")
            adj_kasa = recommend(device, {s: first[s][3] for s in SIDES}, centred,
                                 objective="mean")
        except (AdjustmentError, FitError) as exc:
            notes["no_recommendation"] += 1
            notes["reasons"].append(str(exc).split(":")[0])
            continue
        second = {}
        for k, plan_name in enumerate(("on_body", "full"), start=1):
            plan = adj.on_body if plan_name == "on_body" else adj.full
            o = device.kcf_origin(plan.setting)
            for j, side in enumerate(SIDES):
                trial, half = measure(device, side, cor[i, j], plan.setting, base + 2 * k + j,
                                      n_samples=n_samples)
                meas = math.nan if trial is None else \
                    float(np.linalg.norm(fit_trial(trial, device).centre)) * 1e3
                second[plan_name, side] = (half, meas, float(np.linalg.norm(o[side] - cor[i, j]))
                                           * 1e3, plan.residual[side] * 1e3)
        for j, side in enumerate(SIDES):
            trial, half, fit, kasa, c_true, c_mean = first[side]
            shoulders.append(Shoulder(
                wearer=i, side=side,
                half_angle={"first": half, **{p: second[p, side][0] for p in TRIALS[1:]}},
                true_mm={"first": float(np.linalg.norm(c_true)) * 1e3,
                         **{p: second[p, side][2] for p in TRIALS[1:]}},
                meas_mm={"first": float(np.linalg.norm(fit.centre)) * 1e3,
                         **{p: second[p, side][1] for p in TRIALS[1:]}},
                fit_err_mm=fit.error(c_mean) * 1e3, kasa_err_mm=kasa.error(c_mean) * 1e3,
                predicted_mm={p: second[p, side][3] for p in TRIALS[1:]},
                oracle_mm={p: float(oracle[p].residual[side][i]) * 1e3 for p in TRIALS[1:]},
                floor_mm={p: float(floor[p].residual[side][i]) * 1e3 for p in TRIALS[1:]},
                kasa_mm={p: float(np.linalg.norm(device.kcf_origin(
                    (adj_kasa.on_body if p == "on_body" else adj_kasa.full).setting)[side]
                    - cor[i, j])) * 1e3 for p in TRIALS[1:]}))
        limits = [lim for lim in adj.on_body.limits]
        notes["limits"][i] = (cor[i], limits, adj.full.limits)
    return shoulders, notes


def mean_path(trial) -> np.ndarray:
    """The trial's time-averaged true COR (KCF, m): what a fit is judged against.

    With COR migration the centre moves during the trial; a single COR estimate (and the
    alignment target) is its mean over the samples. Without migration it is the fixed COR.
    """
    return np.asarray(trial.truth["cor_path_m"], dtype=float).mean(axis=0)


def mean_sd(values, digits: int = 1) -> str:
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if v.size == 0:
        return "–"
    sd = v.std(ddof=1) if v.size > 1 else 0.0
    return f"{v.mean():.{digits}f} ± {sd:.{digits}f}"


def mean(values) -> float:
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    return float(v.mean()) if v.size else math.nan


def migration_ablation(device, scenario: Scenario, seed: int, n_people: int, n_samples: int):
    """Trial-1 fit error of the right arm with and without COR migration (same noise draws).

    A third row fits the ``field`` trials without the migration model (the self-calibration
    candidates other than ``migration_*``): what the migration costs a sphere fit.
    """
    field = ERROR_PRESETS["field"]
    no_mig = ErrorModel("field-no-migration",
                        tuple(s for s in field.sources if not isinstance(s, Migration)),
                        "field without COR migration")
    people = ansur_population(n=n_people, seed=seed, scatter_mm=scenario.scatter_mm)
    cor = people.subjects.cor
    centred = device.check_setting(None)
    out = {}
    sphere_only = tuple(n for n in DEFAULT_CANDIDATES if n not in MIGRATION)
    for label, model, calibrate in (
            ("field", field, "auto"), ("field without migration", no_mig, "auto"),
            ("field, fit without the migration model", field, sphere_only)):
        errs, along = [], []
        for i in range(cor.shape[0]):
            trial, _ = measure(device, "right", cor[i, 0], centred, seed * 7919 + i,
                               errors=model, n_samples=n_samples)
            if trial is None:
                continue
            fit = fit_trial(trial, device, calibrate=calibrate)
            c_true = np.array(trial.truth["cor_kcf_mm"]) * 1e-3
            c_mean = mean_path(trial)
            w0 = trial.truth["contact_true_m"][0] - c_true      # start arm direction
            errs.append(fit.error(c_mean) * 1e3)
            along.append(float((fit.centre - c_mean) @ (w0 / np.linalg.norm(w0))) * 1e3)
        out[label] = (errs, along)
    return out


def misalignment_figure(results) -> Figure:
    """Initial against final misalignment per shoulder, a column per scenario.

    Top row: measured (the fitted |COR|, what the paper reports); bottom row: true.
    """
    fig = Figure(figsize=(4.2 * len(results) + 0.6, 8.4), layout="constrained")
    grid = fig.subplots(2, len(results), sharex=True, sharey=True, squeeze=False)
    top = max(max(max(getattr(s, k)[t] for k in ("meas_mm", "true_mm") for t in TRIALS
                      if math.isfinite(getattr(s, k)[t])) for s in sh) for _, sh, _ in results)
    lim = top * 1.04 + 1.0
    for c, (sc, shoulders, _) in enumerate(results):
        for r, (key, what) in enumerate((("meas_mm", "measured"), ("true_mm", "true"))):
            ax = grid[r, c]
            x = np.array([getattr(s, key)["first"] for s in shoulders])
            for plan, marker, colour in (("on_body", "o", "#1b9e77"), ("full", "^", "#7570b3")):
                y = np.array([getattr(s, key)[plan] for s in shoulders])
                ok = np.isfinite(x) & np.isfinite(y)
                ax.scatter(x[ok], y[ok], s=8, marker=marker, color=colour, alpha=0.45,
                           linewidths=0, label=f"{plan.replace('_', '-')} plan "
                                               f"(mean {y[ok].mean():.1f} mm)")
            ax.scatter([PAPER_INITIAL_MM], [PAPER_FINAL_MM], marker="*", s=150, color="black",
                       zorder=5, label="paper: 73.1 → 42.7 mm (3 participants)")
            ax.plot([0, lim], [0, lim], color="0.6", lw=0.8, ls="--", zorder=0)
            ax.set_xlim(0, lim)
            ax.set_ylim(0, lim)
            ax.set_aspect("equal", adjustable="box")
            ax.grid(True, color="0.9")
            ax.set_axisbelow(True)
            ax.set_title(f"{sc.name}: {what} (initial mean {x[np.isfinite(x)].mean():.1f} mm)",
                         fontsize=9)
            ax.legend(fontsize=7, loc="upper left")
            if r == 1:
                ax.set_xlabel("initial misalignment, centred setting (mm)")
            if c == 0:
                ax.set_ylabel(f"{what} misalignment after the adjustment (mm)")
    fig.suptitle("Field study on simulated ANSUR II wearers: before and after the recommended "
                 "adjustment (one point per shoulder)", fontsize=11)
    return fig


def example_figure(device, sc: Scenario, seed: int, wearer: int, n_samples: int) -> Figure:
    """The paper's figure 8 for one wearer's right arm: segment CORs of both trials."""
    people = ansur_population(n=sc.n_people, seed=seed, scatter_mm=sc.scatter_mm)
    cor = people.subjects.cor[wearer]
    centred = device.check_setting(None)
    base = seed * 1_000_003 + 8 * wearer
    fits = {}
    for j, side in enumerate(SIDES):
        trial, _ = measure(device, side, cor[j], centred, base + j, n_samples=n_samples)
        fits[side] = (trial, fit_trial(trial, device))
    adj = recommend(device, {s: fits[s][1] for s in SIDES}, centred, objective="mean")
    plan = adj.on_body
    second, _ = measure(device, "right", cor[0], plan.setting, base + 2, n_samples=n_samples)
    seg1 = fit_segments(fits["right"][0], device)
    seg2 = fit_segments(second, device)
    return adjustment_space_figure(
        device, "right",
        [TrialCors("(a) first trial: centred setting", seg1.centres),
         TrialCors("(b) second trial: on-body plan", seg2.centres, plan.setting)],
        planes=(("z", "x"), ("z", "y")),
        title=f"Simulated wearer #{wearer} ({sc.name}), right arm: segment CORs (45° windows)")


def report(device, results, ablation, args, example) -> str:
    ranges = ", ".join(f"{a.name} ±{a.to_display(a.upper):g} mm ({a.to_display(a.step):g} mm "
                       f"notches{'' if a.on_body else ', off-body'})" for a in device.axes
                       if a.scope != "left")
    lines = [
        "# Field study: the paper's two-trial procedure on simulated wearers",
        "",
        f"`python studies/field_study.py{' --quick' if args.quick else ''}` (seed {args.seed}). "
        f"Wearers resampled from the ANSUR II shoulder model (6,068 people, both sexes), "
        f"both arms, `field` errors, protocol `paper-circle` (100° sector, {args.n_samples} "
        f"samples at 100 Hz), default (ML) fit, one bilateral recommendation per wearer "
        f"(stepped, mean over both shoulders), trial 2 at the plan's setting. Device: the "
        f"default Lucy-like model, {ranges}; right and left alike. Statistics per shoulder "
        f"(mean ± SD, mm).",
        "",
        "Paper (Ott et al. 2025, Sect. 6.2, 3 male participants): **73.1 mm initial → 42.7 mm "
        "after** the (on-body) adjustment, limited by the range.",
        "",
        "## 1. Misalignment before and after (measured = the fitted |COR|, as the paper "
        "reports; true = known in simulation)",
        "",
        "| scenario | shoulders | initial measured | initial true | on-body: measured | "
        "on-body: true | full: measured | full: true |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for sc, sh, _ in results:
        cells = [mean_sd(getattr(s, k)[t] for s in sh)
                 for t, k in (("first", "meas_mm"), ("first", "true_mm"),
                              ("on_body", "meas_mm"), ("on_body", "true_mm"),
                              ("full", "meas_mm"), ("full", "true_mm"))]
        lines.append(f"| {sc.name} | {len(sh)} | " + " | ".join(cells) + " |")
    lines.append(f"| paper | 3 participants | {PAPER_INITIAL_MM} | – | {PAPER_FINAL_MM} | – | "
                 f"– | – |")
    lines += [
        "",
        "## 2. What the remaining (true) misalignment is made of",
        "",
        "Mean over shoulders, mm. *Floor*: the best setting for the true COR with unlimited "
        "ranges (only the notches and, on-body, the fixed back height remain). *Range "
        "limits*: the best setting for the true COR within the device's ranges. *Tool*: the "
        "setting recommended from the fitted COR (default ML fit; *Kasa*: recommended from the "
        "paper's fit instead). The differences are what the range limits and the COR estimate "
        "each add.",
        "",
        "| scenario | plan | floor | range limits | tool (true) | tool predicts | added by the "
        "limits | added by the estimate | share of the remaining caused by the limits | "
        "Kasa (true) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for sc, sh, _ in results:
        for plan in ("on_body", "full"):
            f0 = mean(s.floor_mm[plan] for s in sh)
            f1 = mean(s.oracle_mm[plan] for s in sh)
            f2 = mean(s.true_mm[plan] for s in sh)
            pr = mean(s.predicted_mm[plan] for s in sh)
            limits = max(f1 - f0, 0.0)               # >= 0 up to float rounding
            share = limits / f2 if f2 > 0 else math.nan
            lines.append(f"| {sc.name} | {plan.replace('_', '-')} | {f0:.1f} | {f1:.1f} | "
                         f"{f2:.1f} | {pr:.1f} | {limits:+.1f} | {f2 - f1:+.1f} | "
                         f"{100 * share:.0f} % | {mean(s.kasa_mm[plan] for s in sh):.1f} |")
    lines += [
        "",
        "## 3. Active bounds of the on-body plan (the redesign signal)",
        "",
        "Fraction of wearers whose recommended on-body setting sits on a bound that the "
        "unconstrained optimum lies beyond, and the median extra travel it would need.",
        "",
        "| scenario | wearers | any bound | " + " | ".join(
            f"{a.name}" for a in device.axes if a.on_body) + " |",
        "|---|---|---|" + "---|" * sum(a.on_body for a in device.axes),
    ]
    for sc, _, notes in results:
        ex = notes["limits"]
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
    lines += [
        "",
        "## 4. The COR estimate at trial 1",
        "",
        "Error of the fitted COR against the trial's time-averaged true COR (the mean of the "
        "migrating COR over the samples; the fixed COR when there is no migration), mm.",
        "",
        "| scenario | default (ML) error | Kasa (the paper's fit) error | half-angle < 50° "
        "needed (trial 1) | wearers not measurable | no recommendation |",
        "|---|---|---|---|---|---|",
    ]
    for sc, sh, notes in results:
        small = sum(1 for s in sh if s.half_angle["first"] < 50.0)
        lines.append(f"| {sc.name} | {mean_sd(s.fit_err_mm for s in sh)} | "
                     f"{mean_sd(s.kasa_err_mm for s in sh)} | {small} of {len(sh)} shoulders | "
                     f"{notes['unmeasurable']} | {notes['no_recommendation']} |")
    reasons = sorted({r for _, _, notes in results for r in notes["reasons"]})
    if reasons:
        lines.append(f"\nNo recommendation: {'; '.join(reasons)} (a fit that leaves part of "
                     f"the COR unobservable is not adjusted on).")
    lines += [
        "",
        f"Where the error comes from (right arm, {len(ablation['field'][0])} wearers of the "
        f"first scenario, same noise draws, default fit unless stated; *along the arm*: the "
        f"error's component along the start arm direction, mm; errors against the "
        f"time-averaged true COR):",
        "",
        "| errors | COR error | along the arm |",
        "|---|---|---|",
    ]
    for label, (errs, along) in ablation.items():
        lines.append(f"| {label} | {mean_sd(errs, 2)} | {mean_sd(along, 2)} |")
    lines += [
        "",
        "## Figures",
        "",
        "- `field_study_misalignment.png`: initial against final misalignment per shoulder, "
        "measured and true, with the paper's mean.",
        f"- `field_study_adjustment_space.png`: the paper's figure 8 for simulated wearer "
        f"#{example[1]} ({example[0].name}): segment CORs of both trials in the adjustment "
        f"space of the right arm.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few wearers (for the test)")
    ap.add_argument("--out", type=Path, default=RESULTS, help="output folder")
    ap.add_argument("--seed", type=int, default=2025)
    ap.add_argument("--n-people", type=int, default=200, help="wearers per scenario")
    args = ap.parse_args(argv)
    n = 3 if args.quick else args.n_people
    args.n_samples = 400 if args.quick else N_SAMPLES
    scenarios = [Scenario("ANSUR model", 0.0, n),
                 Scenario("+ 20 mm scatter", 20.0, n),
                 Scenario("+ 40 mm scatter", 40.0, n)]
    if args.quick:
        scenarios = [scenarios[0], scenarios[2]]
    device = Device.default()
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results = []
    for k, sc in enumerate(scenarios):
        shoulders, notes = run_scenario(device, sc, args.seed + k, args.n_samples)
        results.append((sc, shoulders, notes))
        log(f"{sc.name}: {len(shoulders)} shoulders, initial "
            f"{mean(s.meas_mm['first'] for s in shoulders):.1f} mm -> on-body "
            f"{mean(s.meas_mm['on_body'] for s in shoulders):.1f} mm measured "
            f"({time.perf_counter() - t0:.0f} s)")
    ablation = migration_ablation(device, scenarios[0], args.seed, 2 if args.quick else 20,
                                  args.n_samples)
    # example wearer: the one in the last scenario whose initial fit is nearest the paper's
    sc, sh, _ = results[-1]
    right = [s for s in sh if s.side == "right"]
    pick = min(right, key=lambda s: (abs(s.meas_mm["first"] - PAPER_INITIAL_MM), s.wearer))
    example = (sc, pick.wearer)
    save_figure(misalignment_figure(results), args.out / "field_study_misalignment.png", dpi=DPI)
    save_figure(example_figure(device, sc, args.seed + len(scenarios) - 1, pick.wearer,
                            args.n_samples), args.out / "field_study_adjustment_space.png", dpi=DPI)
    write_text_atomic(args.out / "field_study.md", report(device, results, ablation, args, example))
    log(f"done in {time.perf_counter() - t0:.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
