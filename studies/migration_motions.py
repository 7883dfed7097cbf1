"""Which arm motions separate a moving shoulder's migration from its centre (issue 20).

The mock-up's shoulder moves as published kinematics say (``migration-real``:
:class:`~exodesign.simulate.rhythm.ShoulderRhythm`, non-linear in elevation and plane, a new
person per trial; white sensor noise 0.2° / 0.2 mm). For each motion — spirals of 30°, 50° and
70° half-angle, the spiral out and back, a figure-eight and the paper's circle, all 2000
samples — the default fit of N trials (misalignment uniform within ±20 mm per axis, seeds
1 … N) is judged against the trial's time-averaged true COR: the median error, the median
reported SD (``√trace C``), the share the tool refuses (``unusable``), the share of the rest
whose 95 % ellipsoid holds the truth, and the median of what the migration's unknown form
added to the SD (``quality.migration_sd_mm``). The rigid row is the same motion with the
shoulder still (``noise``), for scale.

Run:
    python studies/migration_motions.py            # 6 motions x 40 trials, a few minutes
    python studies/migration_motions.py --quick    # 3 motions x 4 trials (what the test runs)

Writes migration_motions.md and migration_motions.png into --out (default studies/results/).
Deterministic: same bytes on every run.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.figure import Figure

from exodesign import Device
from exodesign.cor import fit_trial
from exodesign.exceptions import FitError, SimulationError
from exodesign.files import write_text_atomic
from exodesign.simulate import simulate_trial
from exodesign.viz import save_figure

RESULTS = Path(__file__).resolve().parent / "results"
DPI = 110
MOTIONS = (("spiral", {"half_angle_deg": 30.0}), ("spiral", {"half_angle_deg": 50.0}),
           ("spiral", {"half_angle_deg": 70.0}), ("spiral-return", {"half_angle_deg": 50.0}),
           ("figure-eight", {"half_angle_deg": 50.0}), ("paper-circle", {"half_angle_deg": 50.0}))
CHI2_95_3 = 7.815


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def label(protocol: str, options: dict[str, float]) -> str:
    return f"{protocol} {options['half_angle_deg']:g}°"


def run_motion(device: Device, protocol: str, options: dict[str, float], errors: str,
               n: int) -> dict[str, float]:
    err, sd, mig, hits = [], [], [], []
    refused = tried = skipped = 0
    seed = 0
    while tried < n and seed < 10 * n:   # a motion the slide cannot follow: give up, say so
        seed += 1
        rng = np.random.default_rng(seed)
        cor = rng.uniform(-0.02, 0.02, 3)
        try:
            trial = simulate_trial(device, "right", cor, protocol=protocol, errors=errors,
                                   seed=seed, n_samples=2000, **options)
            fit = fit_trial(trial, device)
        except (SimulationError, FitError):
            skipped += 1
            continue
        tried += 1
        truth = trial.truth["cor_path_m"].mean(axis=0)
        assert fit.quality is not None
        mig.append(fit.quality.migration_sd * 1e3)
        if fit.quality.verdict()[0] == "unusable":
            refused += 1
            continue
        e = fit.centre - truth
        err.append(float(np.linalg.norm(e)) * 1e3)
        sd.append(math.sqrt(float(np.trace(fit.covariance))) * 1e3)
        hits.append(float(e @ np.linalg.solve(fit.covariance, e)) <= CHI2_95_3)

    def med(x: list[float]) -> float:
        return float(np.median(x)) if x else math.nan

    return {"error": med(err), "sd": med(sd), "refused": refused / max(tried, 1),
            "covered": float(np.mean(hits)) if hits else math.nan, "migration_sd": med(mig),
            "n": tried, "skipped": skipped}


def report(rows: list[tuple[str, dict[str, float], dict[str, float]]], quick: bool,
           n: int) -> str:
    lines = ["# Which motions separate a moving shoulder's migration from its centre", "",
             f"`python studies/migration_motions.py{' --quick' if quick else ''}`: "
             f"{n} trials per motion, seeds 1 on, 2000 samples, right arm, misalignment within "
             "±20 mm; `migration-real` errors (a shoulder that moves as published kinematics "
             "say, a new person per trial) against `noise` (the shoulder still).", "",
             "| motion | trials (skipped: slide out of range or no fit) | median error mm | "
             "median SD mm | refused (unusable) | 95 % ellipsoid holds the truth (of the rest) | "
             "median migration SD mm | still shoulder: median error mm |",
             "|---|---|---|---|---|---|---|---|"]
    def cell(v: float, fmt: str) -> str:
        return "–" if not math.isfinite(v) else format(v, fmt)

    for name, moving, still in rows:
        if not moving["n"]:
            lines.append(f"| {name} | 0 ({moving['skipped']}): the slide cannot follow it on "
                         f"a moving shoulder | – | – | – | – | – | {cell(still['error'], '.3f')} |")
            continue
        lines.append(f"| {name} | {moving['n']} ({moving['skipped']}) | {moving['error']:.2f} | "
                     f"{moving['sd']:.2f} | {100 * moving['refused']:.0f} % | "
                     f"{cell(100 * moving['covered'], '.0f')} % | {moving['migration_sd']:.2f} | "
                     f"{cell(still['error'], '.3f')} |")
    best = min((r for r in rows if r[1]["n"]), key=lambda r: r[1]["error"])
    lines += ["", f"Smallest median error on the moving shoulder: {best[0]}, "
              f"{best[1]['error']:.2f} mm, {best[1]['error'] / best[2]['error']:.0f}× the still "
              "shoulder's on the same motion. With one contact point a migration that varies "
              "with the arm's direction is partly a centre shift: the fit takes the "
              "literature's middle migration out and holds the person's departure from it in "
              "its covariance (docs/cor.md, \"A shoulder that moves\"), so what remains is "
              "set by how strongly the motion couples that departure into the centre, not by "
              "the sensors.", ""]
    return "\n".join(lines)


def figure(rows: list[tuple[str, dict[str, float], dict[str, float]]], path: Path) -> None:
    fig = Figure(figsize=(7.0, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [r[1]["error"] for r in rows], 0.4, label="median error")
    ax.bar(x + 0.2, [r[1]["sd"] for r in rows], 0.4, label="median reported SD")
    ax.set_xticks(x, [r[0] for r in rows], rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("mm")
    ax.set_title("Moving shoulder (migration-real): COR error and SD by motion", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=DPI)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 motions x 4 trials (the test)")
    ap.add_argument("--out", type=Path, default=RESULTS, help="output folder")
    args = ap.parse_args(argv)
    n = 4 if args.quick else 40
    motions = MOTIONS[:3] if args.quick else MOTIONS
    t0 = time.perf_counter()
    device = Device.default()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for protocol, options in motions:
        moving = run_motion(device, protocol, options, "migration-real", n)
        still = run_motion(device, protocol, options, "noise", n)
        rows.append((label(protocol, options), moving, still))
        log(f"{label(protocol, options)}: {time.perf_counter() - t0:.0f} s")
    write_text_atomic(args.out / "migration_motions.md", report(rows, args.quick, n))
    figure(rows, args.out / "migration_motions.png")
    log(f"done in {time.perf_counter() - t0:.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
