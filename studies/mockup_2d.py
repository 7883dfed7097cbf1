"""2D mock-up: the paper's validation over 77 presets x 3 repetitions (Ott et al. 2025, Sect. 4-5).

The paper's 2D mock-up fixed a revolute "shoulder" at preset misalignments X in {0, ±2, ±4,
±8, ±15, ±25} mm and Y in {0, ±2, ±4, ±7} mm, swung the exo link about DOF I and fitted a
circle to the contact points: 0.84 mm mean error (SD 0.24 mm, n = 231), 0.40 mm (SD 0.04 mm) at
the [0, 0] preset, the spread growing with the preset. Here every preset is simulated three
times with the `paper-2d` error preset and the paper's mock-up motion
(`PAPER_MOCKUPS["paper-2d"]`). The paper's pipeline (a Kasa circle through the raw contact
points, as the presets were calibrated with) is compared with the tool's estimators. The plane
normal (Z) is not observable in a planar motion; errors are over the observable X-Y part.

Run:
    python studies/mockup_2d.py            # 231 trials x 5 estimators, under a minute
    python studies/mockup_2d.py --quick    # a few presets (what the test runs)

Writes mockup_2d.md, mockup_2d_grid_paper.png (the paper's figure 5), mockup_2d_grid_ml.png and
mockup_2d_growth.png into --out (default: studies/results/). Same seed, same bytes.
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
from exodesign.cor.paper_pipeline import paper_pipeline
from exodesign.exceptions import FitError
from exodesign.files import write_text_atomic
from exodesign.simulate import ERROR_PRESETS, grid_runs, paper_grid_2d, simulate_trial
from exodesign.simulate.protocols import PAPER_MOCKUPS
from exodesign.viz import error_grid_figure, save_figure

RESULTS = Path(__file__).resolve().parent / "results"
DPI = 110                   # figure resolution, dots per inch
ERRORS = "paper-2d"
REPETITIONS = 3
N_SAMPLES = 1000
ESTIMATORS = (("paper", "Kasa on the raw points (the paper's pipeline)"),
              ("hyper", "Hyper"), ("geometric", "geometric"),
              ("ml", "ML, self-calibrating (default)"), ("robust", "robust ML"))
PAPER = {"mean": 0.84, "sd": 0.24, "n": 231, "zero_mean": 0.40, "zero_sd": 0.04}
SIZE_BINS_MM = (0.0, 1e-6, 5.0, 10.0, 20.0, 30.0)     # |preset| bins: 0, (0, 5], ...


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


def run_grid(device, presets, repetitions, seed, n_samples):
    """Simulate every run and fit it with every estimator: estimates (runs, 3), errors (m)."""
    runs = list(grid_runs(presets, repetitions, base_seed=seed))
    protocol = PAPER_MOCKUPS[ERRORS]
    truth = np.array([r.cor_kcf for r in runs])
    est = {m: np.full((len(runs), 3), np.nan) for m, _ in ESTIMATORS}
    err = {m: np.full(len(runs), np.nan) for m, _ in ESTIMATORS}
    for k, run in enumerate(runs):
        trial = simulate_trial(device, "right", run.cor_kcf, protocol=protocol, errors=ERRORS,
                               seed=run.seed, n_samples=n_samples)
        est["paper"][k], err["paper"][k] = paper_pipeline(device, trial, run.cor_kcf, planar=True)
        for m, _ in ESTIMATORS[1:]:
            try:
                fit = fit_trial(trial, device, method=m)
            except FitError:
                continue
            est[m][k], err[m][k] = tool_estimate(fit, run.cor_kcf)
    return runs, truth, est, err


def stats_row(label: str, e_mm: np.ndarray) -> str:
    """``| label | mean ± SD | median | 90th pct | max | n |`` over the finite errors."""
    ok = e_mm[np.isfinite(e_mm)]
    if ok.size < 2:
        return f"| {label} | – | – | – | – | {ok.size} of {e_mm.size} |"
    n = f"{ok.size}" if ok.size == e_mm.size else f"{ok.size} of {e_mm.size}"
    return (f"| {label} | {ok.mean():.3f} ± {ok.std(ddof=1):.3f} | {np.median(ok):.3f} | "
            f"{np.percentile(ok, 90):.3f} | {ok.max():.3f} | {n} |")


def preset_table(truth, err_mm) -> list[str]:
    """Mean error per preset, rows Y (top: largest), columns X: the paper's figure 5."""
    key = np.round(truth * 1e4).astype(int)
    xs = sorted(set(key[:, 0].tolist()))
    ys = sorted(set(key[:, 1].tolist()), reverse=True)
    lines = ["| Y \\ X (mm) | " + " | ".join(f"{x / 10:g}" for x in xs) + " |",
             "|---|" + "---|" * len(xs)]
    for y in ys:
        cells = []
        for x in xs:
            sel = (key[:, 0] == x) & (key[:, 1] == y)
            cells.append(f"{np.nanmean(err_mm[sel]):.2f}" if sel.any() else "–")
        lines.append(f"| {y / 10:g} | " + " | ".join(cells) + " |")
    return lines


def growth_figure(truth, err, title: str) -> Figure:
    """Error against the preset's size, per estimator (runs as dots, bin means as lines)."""
    fig = Figure(figsize=(7.0, 4.4), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    size = np.linalg.norm(truth, axis=1) * 1e3
    edges = np.array(SIZE_BINS_MM)
    bins = np.digitize(size, edges[1:], right=True)
    colours = ("#d95f02", "#e6ab02", "#7570b3", "#1b9e77", "#666666")
    jitter = np.linspace(-0.3, 0.3, len(ESTIMATORS))
    for (m, name), colour, dx in zip(ESTIMATORS, colours, jitter, strict=True):
        e = err[m] * 1e3
        ok = np.isfinite(e)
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
    grid = paper_grid_2d()
    if args.quick:      # the zero preset and the four corners
        size = np.abs(grid).max(axis=1)
        grid = grid[(size == 0) | (np.abs(grid[:, 0]) == grid[:, 0].max())
                    & (np.abs(grid[:, 1]) == grid[:, 1].max())]
    reps = 2 if args.quick else REPETITIONS
    n_samples = 300 if args.quick else N_SAMPLES
    t0 = time.perf_counter()
    device = Device.default()
    args.out.mkdir(parents=True, exist_ok=True)
    runs, truth, est, err = run_grid(device, grid, reps, args.seed, n_samples)
    seconds = time.perf_counter() - t0
    model = ERROR_PRESETS[ERRORS]
    protocol = PAPER_MOCKUPS[ERRORS]
    sources = "; ".join(", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{v}"
                                  for k, v in p.items()) for p in model.params())
    zero = np.all(truth == 0, axis=1)
    lines = [
        "# 2D mock-up: the paper's validation, simulated",
        "",
        f"`python studies/mockup_2d.py{' --quick' if args.quick else ''}` (seed {args.seed}): "
        f"{len(grid)} presets × {reps} repetitions = {len(runs)} trials, right arm, "
        f"{n_samples} samples each; protocol `PAPER_MOCKUPS[\"{ERRORS}\"]` = "
        f"{protocol.name} {protocol.params()}; errors `{ERRORS}`: *{model.description}* "
        f"({sources}). Error = distance of the fitted COR from the preset over the observable "
        f"X-Y plane, mm.",
        "",
        f"Paper (Ott et al. 2025, Sect. 5): **{PAPER['mean']} ± {PAPER['sd']} mm** over "
        f"n = {PAPER['n']}; the [0, 0] preset **{PAPER['zero_mean']:.2f} ± "
        f"{PAPER['zero_sd']:.2f} mm**.",
        "",
        "## 1. Error per estimator over the grid",
        "",
        "| estimator | mean ± SD | median | 90th pct | max | n |",
        "|---|---|---|---|---|---|",
    ]
    lines += [stats_row(name, err[m] * 1e3) for m, name in ESTIMATORS]
    lines += [f"| paper | {PAPER['mean']:.2f} ± {PAPER['sd']:.2f} | – | – | – | {PAPER['n']} |",
              "", "## 2. The [0, 0] preset (no misalignment)", "",
              "| estimator | mean ± SD | n |", "|---|---|---|"]
    for m, name in ESTIMATORS:
        e = err[m][zero] * 1e3
        lines.append(f"| {name} | {np.nanmean(e):.3f} ± {np.nanstd(e, ddof=1):.3f} | "
                     f"{int(np.isfinite(e).sum())} |")
    lines += [f"| paper | {PAPER['zero_mean']:.2f} ± {PAPER['zero_sd']:.2f} | 3 |", "",
              "## 3. Error against the preset's size |COR| (mean ± SD, mm)", ""]
    lines += growth_table(truth, err, ESTIMATORS, SIZE_BINS_MM)
    lines += ["", "## 4. Error per preset of the paper's pipeline (mean of the repetitions, mm), "
              "as the paper's figure 5", ""]
    lines += preset_table(truth, err["paper"] * 1e3)
    lines += ["", "## Figures", "",
              "- `mockup_2d_grid_paper.png`: the paper's pipeline over the grid (its fig. 5).",
              "- `mockup_2d_grid_ml.png`: the same for the default ML fit.",
              "- `mockup_2d_growth.png`: error against the preset's size, every estimator.", ""]
    note = (f"simulated: {protocol.name} ±{protocol.params().get('half_angle_deg', 0):g}°, "
            f"'{ERRORS}' errors, {n_samples} samples, {reps} runs per preset")
    for m, tag in (("paper", "Kasa circle through the raw points (the paper's pipeline)"),
                   ("ml", "default ML fit")):
        fig = error_grid_figure(truth, est[m], plane=("x", "y"), level=None,
                                note=f"{tag}\n{note}")
        save_figure(fig, args.out / f"mockup_2d_grid_{m}.png", dpi=DPI)
    save_figure(growth_figure(truth, err, f"2D mock-up: error against the preset's size\n"
                                               f"({note})"),
             args.out / "mockup_2d_growth.png", dpi=DPI)
    write_text_atomic(args.out / "mockup_2d.md", "\n".join(lines))
    log(f"{len(runs)} trials in {seconds:.0f} s; paper's pipeline "
        f"{np.nanmean(err['paper']) * 1e3:.3f} mm "
        f"(paper {PAPER['mean']}) -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
