"""3D mock-up: the paper's validation over its 98 presets (Ott et al. 2025, Sect. 4-5).

The paper's 3D mock-up put a universal-joint "shoulder" at preset misalignments X, Z in {0,
±7, ±16, ±24} mm and Y in {0, 5} mm (the text; the caption of its figure 6 says Y in [0, -5]),
moved both exo axes by hand and fitted a sphere to the contact points: 7.97 mm mean error (SD
1.30 mm, n = 159), the error growing with the preset. Here every preset is simulated twice
(n = 159 is not a whole number of repetitions of 98 presets) with the `paper-3d` error preset
and the paper's mock-up motion (`PAPER_MOCKUPS["paper-3d"]`, a small cap). The paper's pipeline
(a Kasa sphere through the raw contact points, as the presets were calibrated with) is compared
with the tool's estimators, which first check what the motion makes observable; then the same
presets with the tool's default motion (a 50° spiral) show what a larger motion gives.

Run:
    python studies/mockup_3d.py            # 2 x 196 trials, about two minutes
    python studies/mockup_3d.py --quick    # a few presets (what the test runs)

Writes mockup_3d.md, mockup_3d_grid_paper.png (the paper's figure 6), mockup_3d_grid_spiral.png
and mockup_3d_growth.png into --out (default: studies/results/). Same seed, same bytes.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.figure import Figure
from mockup_tables import growth_table

from exodesign import Device
from exodesign.cor import fit_trial
from exodesign.cor.bounds import error_model_sigma, kcr_bound
from exodesign.cor.engine import MAX_SD
from exodesign.cor.paper_pipeline import paper_pipeline
from exodesign.exceptions import FitError
from exodesign.files import write_text_atomic
from exodesign.simulate import ERROR_PRESETS, grid_runs, paper_grid_3d, simulate_trial
from exodesign.simulate.protocols import PAPER_MOCKUPS
from exodesign.viz import error_grid_figure, save_figure

RESULTS = Path(__file__).resolve().parent / "results"
DPI = 110                   # figure resolution, dots per inch
ERRORS = "paper-3d"
REPETITIONS = 2
TOOL_PROTOCOL = "spiral"        # the tool's default motion: a spiral out to a 50° cap
N_SAMPLES = 1000
ESTIMATORS = (("paper", "Kasa on the raw points (the paper's pipeline)"),
              ("kasa", "Kasa, observability checked"), ("hyper", "Hyper"),
              ("geometric", "geometric"),
              ("ml", "ML, self-calibrating (default)"), ("robust", "robust ML"))
PAPER = {"mean": 7.97, "sd": 1.30, "n": 159}
SIZE_BINS_MM = (0.0, 1e-6, 10.0, 20.0, 30.0, 40.0)    # |preset| bins: 0, (0, 10], ...


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def tool_estimate(fit, cor):
    """A fit's estimate and its error over the observable part (m).

    Along directions the fit cannot determine the estimate keeps the preset, so the figure
    shows the error of what the fit determines.
    """
    B = fit.observable_basis
    determined = B @ fit.centre_along(B.T)          # the estimate's observable part
    return determined + cor - B @ (B.T @ cor), fit.error(cor)


def run_grid(device, presets, repetitions, seed, n_samples, protocol, estimators):
    """Simulate every run and fit it with every estimator.

    Returns the runs, the presets (runs, 3), and per estimator the estimates (runs, 3), the
    errors (runs,) in m and whether the fit determined the whole COR (runs,).
    """
    runs = list(grid_runs(presets, repetitions, base_seed=seed))
    truth = np.array([r.cor_kcf for r in runs])
    est = {m: np.full((len(runs), 3), np.nan) for m, _ in estimators}
    err = {m: np.full(len(runs), np.nan) for m, _ in estimators}
    full = {m: np.zeros(len(runs), dtype=bool) for m, _ in estimators}
    scale = np.full(len(runs), np.nan)      # the ML fit's residual / assumed sensor noise
    along = np.full(len(runs), np.nan)      # the paper pipeline's error along the arm, m
    for k, run in enumerate(runs):
        trial = simulate_trial(device, "right", run.cor_kcf, protocol=protocol, errors=ERRORS,
                               seed=run.seed, n_samples=n_samples)
        est["paper"][k], err["paper"][k] = paper_pipeline(device, trial, run.cor_kcf, planar=False)
        full["paper"][k] = True
        w0 = trial.truth["contact_true_m"][0] - run.cor_kcf      # start arm direction
        along[k] = float((est["paper"][k] - run.cor_kcf) @ w0 / np.linalg.norm(w0))
        for m, _ in estimators[1:]:
            try:
                fit = fit_trial(trial, device, method=m)
            except FitError:
                continue
            est[m][k], err[m][k] = tool_estimate(fit, run.cor_kcf)
            full[m][k] = fit.fully_observable
            if m == "ml":
                scale[k] = fit.noise_scale
    return runs, truth, est, err, full, scale, along


def motion_bound(device, protocol, n_samples):
    """KCR bound (m) of the motion at the zero preset for the preset's white noise: RMS and
    the SD along the start arm direction."""
    cor = np.zeros(3)
    clean = simulate_trial(device, "right", cor, protocol=protocol, errors="none", seed=0,
                           n_samples=n_samples)
    r = np.column_stack([clean.truth["phi_true_rad"], clean.truth["theta_true_rad"],
                         clean.truth["dl_true_m"]])
    b = kcr_bound(device, "right", r, cor, sigma=error_model_sigma(ERRORS),
                  l_init=clean.truth["l_init_true_mm"] * 1e-3)
    w0 = clean.truth["contact_true_m"][0] / np.linalg.norm(clean.truth["contact_true_m"][0])
    cov = np.linalg.inv(b.information)[:3, :3]
    return b.rms, float(np.sqrt(w0 @ cov @ w0))


def _rms(e: np.ndarray) -> float:
    """Root mean square of the finite errors (m)."""
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e ** 2)))


def stats_row(label: str, e_mm: np.ndarray, full: np.ndarray) -> str:
    """``| label | COR determined | mean ± SD | median | 90th pct | max |`` (finite errors)."""
    ok = e_mm[np.isfinite(e_mm)]
    det = f"{int(full.sum())} of {full.size}"
    if ok.size < 2:
        return f"| {label} | {det} | – | – | – | – |"
    return (f"| {label} | {det} | {ok.mean():.3f} ± {ok.std(ddof=1):.3f} | "
            f"{np.median(ok):.3f} | {np.percentile(ok, 90):.3f} | {ok.max():.3f} |")


def preset_table(truth, err_mm) -> list[str]:
    """Mean error per preset: one X-by-Z table per Y level, as the paper's figure 6."""
    key = np.round(truth * 1e4).astype(int)
    xs = sorted(set(key[:, 0].tolist()))
    zs = sorted(set(key[:, 2].tolist()), reverse=True)
    lines: list[str] = []
    for y in sorted(set(key[:, 1].tolist())):
        lines += [f"Y = {y / 10:g} mm:", "",
                  "| Z \\ X (mm) | " + " | ".join(f"{x / 10:g}" for x in xs) + " |",
                  "|---|" + "---|" * len(xs)]
        for z in zs:
            cells = []
            for x in xs:
                sel = (key[:, 0] == x) & (key[:, 1] == y) & (key[:, 2] == z)
                cells.append(f"{np.nanmean(err_mm[sel]):.2f}" if sel.any() else "–")
            lines.append(f"| {z / 10:g} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines[:-1]


def growth_figure(truth, err, title: str) -> Figure:
    """Error against the preset's size, per estimator (runs as dots, bin means as lines)."""
    fig = Figure(figsize=(7.0, 4.4), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    size = np.linalg.norm(truth, axis=1) * 1e3
    edges = np.array(SIZE_BINS_MM)
    bins = np.digitize(size, edges[1:], right=True)
    colours = ("#000000", "#d95f02", "#e6ab02", "#7570b3", "#1b9e77", "#666666")
    jitter = np.linspace(-0.3, 0.3, len(ESTIMATORS))
    for (m, name), colour, dx in zip(ESTIMATORS, colours, jitter, strict=True):
        e = err[m] * 1e3
        ok = np.isfinite(e)
        if not ok.any():
            continue
        ax.scatter(size[ok] + dx, e[ok], s=7, color=colour, alpha=0.35, linewidths=0)
        centres, means = [], []
        for b in range(len(edges)):
            sel = ok & (bins == b)
            if sel.any():
                centres.append(size[sel].mean())
                means.append(e[sel].mean())
        ax.plot(centres, means, "-o", color=colour, ms=4, lw=1.4, label=name)
    ax.set_xlabel("preset misalignment |COR| (mm)")
    ax.set_ylabel("COR error (mm)")
    ax.set_yscale("log")
    ax.grid(True, which="both", color="0.9")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    return fig


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few presets (for the test)")
    ap.add_argument("--out", type=Path, default=RESULTS, help="output folder")
    ap.add_argument("--seed", type=int, default=2025)
    args = ap.parse_args(argv)
    grid = paper_grid_3d()
    if args.quick:      # the zero preset and the four corners of the upper Y level
        size = np.abs(grid).max(axis=1)
        top = grid[:, 1] == grid[:, 1].max()
        grid = grid[(size == 0) | top & (np.abs(grid[:, 0]) == grid[:, 0].max())
                    & (np.abs(grid[:, 2]) == grid[:, 2].max())]
    reps = REPETITIONS
    n_samples = N_SAMPLES      # the small mock-up cap needs every sample, --quick too
    t0 = time.perf_counter()
    device = Device.default()
    args.out.mkdir(parents=True, exist_ok=True)
    protocol = PAPER_MOCKUPS[ERRORS]
    runs, truth, est, err, full, scale, along = run_grid(device, grid, reps, args.seed, n_samples,
                                                  protocol, ESTIMATORS)
    tool = (("paper", ESTIMATORS[0][1]), ("ml", "ML, self-calibrating (default)"))
    _, _, est_t, err_t, full_t, _, _ = run_grid(device, grid, reps, args.seed, n_samples,
                                             TOOL_PROTOCOL, tool)
    b_rms, b_arm = motion_bound(device, protocol, n_samples)
    t_rms, t_arm = motion_bound(device, TOOL_PROTOCOL, n_samples)
    seconds = time.perf_counter() - t0
    model = ERROR_PRESETS[ERRORS]
    sources = "; ".join(", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{v}"
                                  for k, v in p.items()) for p in model.params())
    zero = np.all(truth == 0, axis=1)
    lines = [
        "# 3D mock-up: the paper's validation, simulated",
        "",
        f"`python studies/mockup_3d.py{' --quick' if args.quick else ''}` (seed {args.seed}): "
        f"{len(grid)} presets × {reps} repetitions = {len(runs)} trials, right arm, "
        f"{n_samples} samples each; protocol `PAPER_MOCKUPS[\"{ERRORS}\"]` = "
        f"{protocol.name} {protocol.params()}; errors `{ERRORS}`: *{model.description}* "
        f"({sources}). Error = distance of the fitted COR from the preset, mm. *COR "
        f"determined*: fits that determine all three components (the tool's estimators "
        f"first check what the motion makes observable; errors are over what they determine).",
        "",
        f"Paper (Ott et al. 2025, Sect. 5): **{PAPER['mean']:.2f} ± {PAPER['sd']:.2f} mm** over "
        f"n = {PAPER['n']}, the error growing with the preset.",
        "",
        "## 1. Error per estimator over the grid",
        "",
        "| estimator | COR determined | mean ± SD | median | 90th pct | max |",
        "|---|---|---|---|---|---|",
    ]
    lines += [stats_row(name, err[m] * 1e3, full[m]) for m, name in ESTIMATORS]
    lines += [f"| paper | {PAPER['n']} measurements | {PAPER['mean']:.2f} ± {PAPER['sd']:.2f} | "
              f"– | – | – |", "",
              f"The mock-up motion covers a {protocol.params().get('half_angle_deg', 0):g}° cap, "
              f"whose KCR bound for the preset's white noise alone is {b_rms * 1e3:.2f} mm RMS "
              f"({b_arm * 1e3:.2f} mm along the arm; the 50° spiral: {t_rms * 1e3:.3f} mm, "
              f"{t_arm * 1e3:.3f} mm). The paper's pipeline has an RMS error of "
              f"{_rms(err['paper']) * 1e3:.2f} mm, {_rms(err['paper']) / b_rms:.1f}× that, and "
              f"{100 * np.sum(along ** 2) / np.sum(err['paper'] ** 2):.0f} % of its squared "
              f"error lies along the arm (mean {np.mean(along) * 1e3:+.2f} mm, towards the "
              f"contact points): the algebraic fit's known bias towards a small sphere on a "
              f"short arc. The default ML fit determines the whole COR in "
              f"{int(full['ml'].sum())} of {full['ml'].size} fits (a fit that cannot determine a "
              f"direction to {MAX_SD * 1e3:g} mm SD leaves it out rather than guess) with an RMS "
              f"error of {_rms(err['ml']) * 1e3:.2f} mm, {_rms(err['ml']) / b_rms:.2f}× the bound "
              f"(RMS against RMS; its mean error is {np.nanmean(err['ml']) * 1e3:.2f} mm); its "
              f"median residual is {np.nanmedian(scale):.1f}× the assumed sensor noise.", "",
              f"*Caveat.* The cap's half-angle ({protocol.params().get('half_angle_deg', 0):g}°) "
              f"is not measured: it is calibrated (`benchmarks/calibrate_paper_presets.py`) so "
              f"that the paper's pipeline reproduces the paper's mean error, and on so small a "
              f"cap that error is mostly Kasa's noise bias. The gap between the paper's pipeline "
              f"and the ML fit on this motion is therefore largely built into the calibration; "
              f"it says how much of a small-cap error a bias-free fit removes under this error "
              f"model, not what a real mock-up would show.", "",
              "## 2. The same presets with the tool's default motion (a spiral out to 50°)", "",
              "| estimator | COR determined | mean ± SD | median | 90th pct | max |",
              "|---|---|---|---|---|---|"]
    lines += [stats_row(name, err_t[m] * 1e3, full_t[m]) for m, name in tool]
    lines += ["", "## 3. The [0, 0, 0] preset (no misalignment; the paper gives no number)", "",
              "| estimator | mean ± SD | n |", "|---|---|---|"]
    for m, name in ESTIMATORS:
        e = err[m][zero] * 1e3
        ok = e[np.isfinite(e)]
        lines.append(f"| {name} | {ok.mean():.3f} ± {ok.std(ddof=1):.3f} | {ok.size} |"
                     if ok.size > 1 else f"| {name} | – | {ok.size} |")
    lines += ["", "## 4. Error against the preset's size |COR| (mean ± SD, mm)", ""]
    lines += growth_table(truth, err, ESTIMATORS, SIZE_BINS_MM)
    lines += ["", "## 5. Error per preset of the paper's pipeline (mean of the repetitions, mm), "
              "as the paper's figure 6", ""]
    lines += preset_table(truth, err["paper"] * 1e3)
    lines += ["", "## Figures", "",
              "- `mockup_3d_grid_paper.png`: the paper's pipeline over the grid (its fig. 6).",
              "- `mockup_3d_grid_spiral.png`: the default ML fit with the tool's default motion.",
              "- `mockup_3d_growth.png`: error against the preset's size, every estimator.", ""]
    note = (f"simulated: {protocol.name} to {protocol.params().get('half_angle_deg', 0):g}°, "
            f"'{ERRORS}' errors, {n_samples} samples, {reps} runs per preset")
    save_figure(error_grid_figure(truth, est["paper"], plane=("x", "z"), level="y",
                               note=f"Kasa sphere through the raw points (the paper's "
                                    f"pipeline)\n{note}"),
             args.out / "mockup_3d_grid_paper.png", dpi=DPI)
    save_figure(error_grid_figure(truth, est_t["ml"], plane=("x", "z"), level="y",
                               note=f"default ML fit, the tool's default motion (spiral to "
                                    f"50°)\n'{ERRORS}' errors, {n_samples} samples"),
             args.out / "mockup_3d_grid_spiral.png", dpi=DPI)
    save_figure(growth_figure(truth, err, f"3D mock-up: error against the preset's size\n"
                                               f"({note})"),
             args.out / "mockup_3d_growth.png", dpi=DPI)
    write_text_atomic(args.out / "mockup_3d.md", "\n".join(lines))
    log(f"{2 * len(runs)} trials in {seconds:.0f} s; paper's pipeline "
        f"{np.nanmean(err['paper']) * 1e3:.3f} mm (paper {PAPER['mean']}) -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
