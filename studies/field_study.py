"""Field study: the paper's two-trial procedure on simulated wearers (Ott et al. 2025, Sect. 6).

The paper strapped its Lucy on three men with every adjustment axis centred, recorded the
stretched arm circling through markers on a 100° spherical sector, fitted the COR, adjusted the
sliders as recommended (without taking the device off) and measured again: the mean
misalignment fell from 73.1 mm to 42.7 mm, limited by the adjustment range. Here the same
procedure runs on wearers drawn from the ANSUR II shoulder model, both arms, with the `field`
error model (sensor and mechanism errors, zero offsets, l_init error, soft tissue, and a
shoulder that moves with the arm: a scapulohumeral rhythm drawn per trial,
:class:`~exodesign.simulate.rhythm.ShoulderRhythm`):

1. trial 1 at the centred setting (both arms, `paper-circle`, 1000 samples = 10 s at 100 Hz);
2. fit each arm (the tool's default estimator: the literature's nominal migration taken out,
   the person's spread in the covariance; Kasa, the paper's, for comparison);
3. one bilateral recommendation: the on-body plan (what the paper did: no doffing between the
   trials) and the full plan (the device taken off to move the back height). The tool gives
   none from an ``unusable`` fit: such wearers are counted with the reason, not adjusted;
4. trial 2 at each plan's setting, fitted again.

The same procedure runs a second time with the tool's recommended motion, a spiral out to a
50° cap (`spiral`), on the same wearers. Because the truth is known, the remaining
misalignment splits into what the notches and the fixed height leave even with unlimited
ranges, what the range limits add, and what the COR estimate's error adds. Scenarios add a
per-shoulder normal scatter to the ANSUR model (posture, how the back frame sits: what body
dimensions cannot know). When the slide's ±40 mm travel cannot follow the cap, the wearer is
asked for a smaller one (half-angle 40°, 30°, ...). The true COR moves during a trial: a fit's
error is measured against the trial's time-averaged true COR (what the default fit estimates,
and the alignment target).

Run:
    python studies/field_study.py            # 3 scenarios x 200 wearers x 2 motions, ~6 min
    python studies/field_study.py --quick    # a few wearers (what the test runs)

Writes field_study.md, field_study_misalignment.png and field_study_adjustment_space.png into
--out (default: studies/results/). Same seed, same bytes.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
from field_report import report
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
from exodesign.simulate.rhythm import ShoulderRhythm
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
PROTOCOLS = ("paper-circle", "spiral")   # the paper's motion; the tool's recommended one
CHI2_3_95 = 7.814727903251178            # 95 % quantile of chi-square with 3 dof


@dataclass(frozen=True)
class Scenario:
    """One population scenario: the ANSUR model plus a per-shoulder scatter (mm, SD per axis)."""

    name: str
    scatter_mm: float
    n_people: int


@dataclass
class Shoulder:
    """Everything measured for one adjusted shoulder (mm unless named otherwise)."""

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


@dataclass
class FirstFit:
    """Trial 1 of one measured shoulder, adjusted or not (mm)."""

    true_mm: float                      # true misalignment at the centred setting
    err_mm: float                       # |default fit - time-averaged truth|
    kasa_err_mm: float
    sd_mm: float                        # the fit's largest SD (NaN: not determined)
    covered: float                      # 1 inside its 95 % ellipsoid, 0 outside, NaN no cov.
    verdict: str
    reason: str                         # the verdict's reason, shortened (reason_key)
    half_angle: float
    drift_mm: float                     # |time-averaged true COR - true COR at the start pose|
    determined: bool                    # the whole COR determined (else err_mm: its determined
                                        # part only, CorFit.error)


@dataclass
class Notes:
    """What a scenario run saw besides the adjusted shoulders."""

    unmeasurable: int = 0               # wearers: the slide cannot follow even the 15° cap
    refused: Counter = field(default_factory=Counter)   # why a wearer got no recommendation
    refused_true_mm: list = field(default_factory=list)  # their initial true misalignment
    first: list = field(default_factory=list)           # FirstFit of every measured shoulder
    kasa_failed: int = 0                # wearers whose Kasa recommendation failed
    limits: dict = field(default_factory=dict)

    @property
    def no_recommendation(self) -> int:
        return sum(self.refused.values())


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def reason_key(reason: str) -> str:
    """A verdict's reason in a few words (the numbers left out, so that reasons can be counted)."""
    if reason.startswith("part of the COR"):
        return "part of the COR not determined by the motion"
    if reason.startswith("SD ") and "exceeds" in reason:
        return "SD above 20 mm"
    if "migration" in reason and "cannot be told" in reason:
        return "migration not told from the centre"
    if "converge" in reason:
        return "solver did not converge"
    return reason.split(":")[0].split(" (")[0]


def measure(device, side, cor_torso, setting, seed, protocol, errors="field",
            n_samples=N_SAMPLES):
    """One trial of ``protocol``, its cap shrunk until the slide can follow it."""
    for half in HALF_ANGLES_DEG:
        try:
            trial = simulate_trial(device, side, cor_torso=cor_torso, setting=setting,
                                   protocol=protocol, errors=errors, seed=seed,
                                   n_samples=n_samples, half_angle_deg=half)
        except SimulationError:
            continue
        return trial, half
    return None, math.nan


def first_fit(trial, half, fit, kasa) -> FirstFit:
    """The trial-1 record of one shoulder: error, SD, ellipsoid coverage and verdict."""
    c_mean = mean_path(trial)
    word, why = fit.quality.verdict()
    cov = np.asarray(fit.covariance, dtype=float)
    e = np.asarray(fit.centre, dtype=float) - c_mean
    covered = math.nan
    if fit.observable_basis.shape[1] == 3 and np.all(np.isfinite(cov)) \
            and np.all(np.isfinite(e)):
        try:
            covered = float(e @ np.linalg.solve(cov, e) <= CHI2_3_95)
        except np.linalg.LinAlgError:
            pass
    sd = fit.quality.max_sd
    return FirstFit(true_mm=float(np.linalg.norm(np.array(trial.truth["cor_kcf_mm"]))),
                    err_mm=fit.error(c_mean) * 1e3, kasa_err_mm=kasa.error(c_mean) * 1e3,
                    sd_mm=sd * 1e3 if math.isfinite(sd) else math.nan, covered=covered,
                    verdict=word, reason=reason_key(why), half_angle=half,
                    drift_mm=float(np.linalg.norm(c_mean * 1e3
                                                  - np.array(trial.truth["cor_kcf_mm"]))),
                    determined=fit.observable_basis.shape[1] == 3)


def run_scenario(device, sc: Scenario, seed: int, n_samples: int, protocol: str):
    """The two-trial procedure on every wearer of a scenario; returns (shoulders, notes)."""
    people = ansur_population(n=sc.n_people, seed=seed, scatter_mm=sc.scatter_mm)
    cor = people.subjects.cor                                   # (m, 2, 3) torso, m
    centred = device.check_setting(None)
    o0 = device.kcf_origin(centred)
    notes = Notes()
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
            trial, half = measure(device, side, cor[i, j], centred, base + j, protocol,
                                  n_samples=n_samples)
            if trial is None:
                break
            fit = fit_trial(trial, device)
            kasa = fit_trial(trial, device, method="kasa")
            c_true = np.array(trial.truth["cor_kcf_mm"]) * 1e-3
            first[side] = (trial, half, fit, kasa, c_true, first_fit(trial, half, fit, kasa))
        if len(first) < 2:
            notes.unmeasurable += 1
            continue
        notes.first += [first[s][5] for s in SIDES]
        try:
            adj = recommend(device, {s: first[s][2] for s in SIDES}, centred, objective="mean")
        except (AdjustmentError, FitError) as exc:
            bad = [f"{s}: {first[s][5].reason}" for s in SIDES
                   if first[s][5].verdict == "unusable"]
            notes.refused["; ".join(bad) if bad else str(exc).split(";")[0]] += 1
            notes.refused_true_mm += [first[s][5].true_mm for s in SIDES]
            continue
        try:   # the paper's pipeline has no verdict: its recommendation is taken as it is
            adj_kasa = recommend(device, {s: first[s][3] for s in SIDES}, centred,
                                 objective="mean", accept_unusable=True)
        except (AdjustmentError, FitError):
            adj_kasa = None
            notes.kasa_failed += 1
        second = {}
        for k, plan_name in enumerate(("on_body", "full"), start=1):
            plan = adj.on_body if plan_name == "on_body" else adj.full
            o = device.kcf_origin(plan.setting)
            for j, side in enumerate(SIDES):
                trial, half = measure(device, side, cor[i, j], plan.setting, base + 2 * k + j,
                                      protocol, n_samples=n_samples)
                meas = math.nan if trial is None else \
                    float(np.linalg.norm(fit_trial(trial, device).centre)) * 1e3
                second[plan_name, side] = (half, meas, float(np.linalg.norm(o[side] - cor[i, j]))
                                           * 1e3, plan.residual[side] * 1e3)
        for j, side in enumerate(SIDES):
            trial, half, fit, kasa, c_true, ff = first[side]
            shoulders.append(Shoulder(
                wearer=i, side=side,
                half_angle={"first": half, **{p: second[p, side][0] for p in TRIALS[1:]}},
                true_mm={"first": float(np.linalg.norm(c_true)) * 1e3,
                         **{p: second[p, side][2] for p in TRIALS[1:]}},
                meas_mm={"first": float(np.linalg.norm(fit.centre)) * 1e3,
                         **{p: second[p, side][1] for p in TRIALS[1:]}},
                fit_err_mm=ff.err_mm, kasa_err_mm=ff.kasa_err_mm,
                predicted_mm={p: second[p, side][3] for p in TRIALS[1:]},
                oracle_mm={p: float(oracle[p].residual[side][i]) * 1e3 for p in TRIALS[1:]},
                floor_mm={p: float(floor[p].residual[side][i]) * 1e3 for p in TRIALS[1:]},
                kasa_mm={p: math.nan if adj_kasa is None else float(np.linalg.norm(
                    device.kcf_origin((adj_kasa.on_body if p == "on_body" else adj_kasa.full)
                                      .setting)[side] - cor[i, j])) * 1e3
                         for p in TRIALS[1:]}))
        notes.limits[i] = (cor[i], list(adj.on_body.limits), adj.full.limits)
    return shoulders, notes


def mean_path(trial) -> np.ndarray:
    """The trial's time-averaged true COR (KCF, m): what a fit is judged against.

    The shoulder moves during the trial; a single COR estimate (and the alignment target) is
    its mean over the samples. Without migration it is the fixed COR.
    """
    return np.asarray(trial.truth["cor_path_m"], dtype=float).mean(axis=0)


def mean(values) -> float:
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    return float(v.mean()) if v.size else math.nan


ABLATION = (
    # label, errors ("field" or "still": the field errors without the moving shoulder), fit
    ("field, default fit (nominal migration held, spread in the covariance)", "field", {}),
    ("field, fitted linear rate (migration=\"fit\")", "field", {"migration": "fit"}),
    ("field, no migration model (rigid shoulder, sphere-only calibration)", "field",
     {"shoulder": "rigid", "calibrate": "sphere"}),
    ("field without migration, no migration model", "still",
     {"shoulder": "rigid", "calibrate": "sphere"}),
    ("field without migration, default fit as for a human shoulder", "still",
     {"shoulder": "human"}),
)


def migration_ablation(device, scenario: Scenario, seed: int, n_people: int, n_samples: int,
                       protocol: str):
    """Trial-1 fit of the right arm: how the migration handling does (same wearers and seeds).

    Rows (:data:`ABLATION`): the default fit of a human shoulder; the fitted linear rate; no
    migration model at all (a rigid shoulder: no nominal, no ``migration_*`` candidates); and
    the same errors without the moving shoulder (its ``ShoulderRhythm`` and any linear
    ``Migration`` removed), fitted without and with the human shoulder's nominal. Returns
    label -> (errors mm, along the arm mm, SD mm, covered 0/1, verdicts).
    """
    fld = ERROR_PRESETS["field"]
    still = ErrorModel("field-no-migration",
                       tuple(s for s in fld.sources
                             if not isinstance(s, (Migration, ShoulderRhythm))),
                       "field without COR migration")
    models = {"field": fld, "still": still}
    people = ansur_population(n=n_people, seed=seed, scatter_mm=scenario.scatter_mm)
    cor = people.subjects.cor
    centred = device.check_setting(None)
    sphere_only = tuple(n for n in DEFAULT_CANDIDATES if n not in MIGRATION)
    trials = {k: [measure(device, "right", cor[i, 0], centred, seed * 7919 + i, protocol,
                          errors=m, n_samples=n_samples)[0] for i in range(cor.shape[0])]
              for k, m in models.items()}
    out = {}
    for label, key, opts in ABLATION:
        opts = {k: (sphere_only if v == "sphere" else v) for k, v in opts.items()}
        errs, along, sds, cover, verdicts = [], [], [], [], Counter()
        for trial in trials[key]:
            if trial is None:
                continue
            fit = fit_trial(trial, device, **opts)
            c_true = np.array(trial.truth["cor_kcf_mm"]) * 1e-3
            c_mean = mean_path(trial)
            w0 = trial.truth["contact_true_m"][0] - c_true      # start arm direction
            ff = first_fit(trial, math.nan, fit, fit)
            errs.append(ff.err_mm)
            along.append(float((fit.centre - c_mean) @ (w0 / np.linalg.norm(w0))) * 1e3
                         if ff.determined else math.nan)
            sds.append(ff.sd_mm)
            cover.append(ff.covered)
            verdicts[ff.verdict] += 1
            verdicts["undetermined"] += not ff.determined
        out[label] = (errs, along, sds, cover, verdicts)
    return out


def misalignment_figure(results) -> Figure:
    """Initial against final misalignment per shoulder, a column per scenario.

    Rows: the paper's circle, measured (the fitted |COR|, what the paper reports) and true;
    the recommended spiral, true. A scenario without adjusted shoulders leaves its panels
    empty, saying so.
    """
    rows = [("paper-circle", "meas_mm", "measured"), ("paper-circle", "true_mm", "true"),
            ("spiral", "true_mm", "true")]
    rows = [r for r in rows if r[0] in results]
    n_col = len(results["paper-circle"])
    fig = Figure(figsize=(4.2 * n_col + 0.6, 4.2 * len(rows)), layout="constrained")
    grid = fig.subplots(len(rows), n_col, sharex=True, sharey=True, squeeze=False)
    values = [getattr(s, k)[t] for p, k, _ in rows for _, sh, _ in results[p] for s in sh
              for t in TRIALS if math.isfinite(getattr(s, k)[t])]
    lim = max([PAPER_INITIAL_MM, *values]) * 1.04 + 1.0
    for r, (protocol, key, what) in enumerate(rows):
        for c, (sc, shoulders, notes) in enumerate(results[protocol]):
            ax = grid[r, c]
            x = np.array([getattr(s, key)["first"] for s in shoulders])
            for plan, marker, colour in (("on_body", "o", "#1b9e77"), ("full", "^", "#7570b3")):
                y = np.array([getattr(s, key)[plan] for s in shoulders])
                ok = np.isfinite(x) & np.isfinite(y) if x.size else np.zeros(0, bool)
                ax.scatter(x[ok], y[ok], s=8, marker=marker, color=colour, alpha=0.45,
                           linewidths=0, label=f"{plan.replace('_', '-')} plan "
                                               f"(mean {mean(y[ok]):.1f} mm)")
            ax.scatter([PAPER_INITIAL_MM], [PAPER_FINAL_MM], marker="*", s=150, color="black",
                       zorder=5, label="paper: 73.1 → 42.7 mm (3 participants)")
            ax.plot([0, lim], [0, lim], color="0.6", lw=0.8, ls="--", zorder=0)
            ax.set_xlim(0, lim)
            ax.set_ylim(0, lim)
            ax.set_aspect("equal", adjustable="box")
            ax.grid(True, color="0.9")
            ax.set_axisbelow(True)
            ax.set_title(f"{sc.name}, {protocol}: {what}\n({len(shoulders)} shoulders adjusted, "
                         f"{notes.no_recommendation} wearers refused; initial mean "
                         f"{mean(x):.1f} mm)", fontsize=8)
            ax.legend(fontsize=7, loc="upper left")
            if r == len(rows) - 1:
                ax.set_xlabel("initial misalignment, centred setting (mm)")
            if c == 0:
                ax.set_ylabel(f"{what} after the adjustment (mm)")
    fig.suptitle("Field study on simulated ANSUR II wearers: before and after the recommended "
                 "adjustment (one point per adjusted shoulder)", fontsize=11)
    return fig


def example_figure(device, sc: Scenario, seed: int, wearer: int, n_samples: int,
                   protocol: str) -> Figure:
    """The paper's figure 8 for one wearer's right arm: segment CORs of both trials."""
    people = ansur_population(n=sc.n_people, seed=seed, scatter_mm=sc.scatter_mm)
    cor = people.subjects.cor[wearer]
    centred = device.check_setting(None)
    base = seed * 1_000_003 + 8 * wearer
    fits = {}
    for j, side in enumerate(SIDES):
        trial, _ = measure(device, side, cor[j], centred, base + j, protocol,
                           n_samples=n_samples)
        fits[side] = (trial, fit_trial(trial, device))
    adj = recommend(device, {s: fits[s][1] for s in SIDES}, centred, objective="mean")
    plan = adj.on_body
    second, _ = measure(device, "right", cor[0], plan.setting, base + 2, protocol,
                        n_samples=n_samples)
    seg1 = fit_segments(fits["right"][0], device)
    seg2 = fit_segments(second, device)
    return adjustment_space_figure(
        device, "right",
        [TrialCors("(a) first trial: centred setting", seg1.centres),
         TrialCors("(b) second trial: on-body plan", seg2.centres, plan.setting)],
        planes=(("z", "x"), ("z", "y")),
        title=f"Simulated wearer #{wearer} ({sc.name}), right arm: segment CORs (45° windows)")


def pick_example(results):
    """``(scenario, its index, wearer)``: in the last scenario with an adjusted right shoulder,
    the one whose initial fit is nearest the paper's initial misalignment; None if none."""
    for k in range(len(results) - 1, -1, -1):
        sc, sh, _ = results[k]
        right = [s for s in sh if s.side == "right"]
        if right:
            pick = min(right, key=lambda s: (abs(s.meas_mm["first"] - PAPER_INITIAL_MM),
                                             s.wearer))
            return sc, k, pick.wearer
    return None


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
    results: dict[str, list] = {}
    for protocol in PROTOCOLS:
        results[protocol] = []
        for k, sc in enumerate(scenarios):
            shoulders, notes = run_scenario(device, sc, args.seed + k, args.n_samples, protocol)
            results[protocol].append((sc, shoulders, notes))
            log(f"{protocol}, {sc.name}: {len(shoulders)} shoulders adjusted, "
                f"{notes.no_recommendation} wearers refused, initial "
                f"{mean(s.meas_mm['first'] for s in shoulders):.1f} mm -> on-body "
                f"{mean(s.meas_mm['on_body'] for s in shoulders):.1f} mm measured "
                f"({time.perf_counter() - t0:.0f} s)")
    ablation = {p: migration_ablation(device, scenarios[0], args.seed, 2 if args.quick else 20,
                                      args.n_samples, p) for p in PROTOCOLS}
    example = pick_example(results["paper-circle"])
    save_figure(misalignment_figure(results), args.out / "field_study_misalignment.png", dpi=DPI)
    if example is not None:
        sc, k, wearer = example
        save_figure(example_figure(device, sc, args.seed + k, wearer, args.n_samples,
                                   "paper-circle"),
                    args.out / "field_study_adjustment_space.png", dpi=DPI)
    write_text_atomic(args.out / "field_study.md", report(device, results, ablation, args,
                                                          example))
    log(f"done in {time.perf_counter() - t0:.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
