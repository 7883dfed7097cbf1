"""Time per 10,000-sample trial of every COR estimator, with the Kasa baseline in the same run.

Trials: the default ``spiral`` protocol, 10,000 samples, right arm, with the ``noise`` error
model (white noise only) and with ``paper-3d`` and ``field`` (systematic errors: backlash,
joint play, ADC; ``field`` adds zero offsets, an ``l_init`` error, soft tissue and migration),
so the self-calibration rounds of the default run. Every estimator is timed on the same trial
objects, best of ``--repeat`` runs after one warm-up, as wall-clock time (``perf_counter``)
and as this process's CPU time (``process_time``, less sensitive to other jobs on the
machine). The baseline is the paper's pipeline: the contact points from the device chain and
a Kasa sphere fit (``kasa``); ``fit_trial(method="kasa")`` is the same fit plus the
observability judgement and covariance. What a user would pick off the shelf is timed too, on
the same trials: the chain's contact points and scikit-spatial's ``Sphere.best_fit`` (when
scikit-spatial is installed: ``pip install ".[bench]"``).

Run: ``python benchmarks/bench_cor_speed.py [--repeat K] [--profile] [--out FILE]``; prints a
Markdown table (and writes it to ``FILE``, e.g. ``benchmarks/results/cor_speed.md``).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from environment import environment_lines

from exodesign import Device
from exodesign.cor import METHODS, fit_trial, kasa
from exodesign.simulate import simulate_trial
from exodesign.trial import Trial

ERRORS = ("noise", "paper-3d", "field")
N_SAMPLES = 10_000


def best_of(fn: Callable[[], object], k: int) -> tuple[float, float]:
    """Best wall-clock and best CPU time (s) of ``k`` calls after a warm-up call."""
    fn()
    wall, cpu = [], []
    for _ in range(k):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)


def raw_kasa(device: Device, trial: Trial) -> object:
    """The paper's pipeline: points through the chain, then the Kasa fit."""
    P = device.contact_points(trial.side, trial.phi, trial.theta, trial.d_l, trial.l_init)
    return kasa(P)


def skspatial_fit(device: Device, trial: Trial) -> object:
    """What a user would write: the contact points, then scikit-spatial's sphere fit."""
    from skspatial.objects import Sphere

    P = device.contact_points(trial.side, trial.phi, trial.theta, trial.d_l, trial.l_init)
    return Sphere.best_fit(P)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--profile", action="store_true",
                    help="also print a cProfile of the default estimator on a paper-3d trial")
    ap.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = ap.parse_args()
    device = Device.default()
    cor = np.array([0.008, -0.006, 0.012])
    trials = {e: simulate_trial(device, "right", cor, protocol="spiral", errors=e, seed=1,
                                n_samples=N_SAMPLES) for e in ERRORS}
    rows: list[tuple[str, dict[str, tuple[float, float]]]] = []
    base = {e: best_of(lambda t=t: raw_kasa(device, t), args.repeat)
            for e, t in trials.items()}
    rows.append(("Kasa, raw points (baseline)", base))
    try:
        import skspatial  # noqa: F401
    except ImportError:
        pass
    else:
        rows.append(("scikit-spatial Sphere.best_fit, raw points", {
            e: best_of(lambda t=t: skspatial_fit(device, t), args.repeat)
            for e, t in trials.items()}))
    for m in METHODS:
        rows.append((m, {e: best_of(lambda t=t, m=m: fit_trial(t, device, method=m),
                                    args.repeat) for e, t in trials.items()}))
    head = " | ".join(f"{e}: wall ms (CPU ms) | × baseline" for e in ERRORS)
    lines = ["# COR estimator speed (benchmarks/bench_cor_speed.py)", "",
             f"{N_SAMPLES} samples per trial (protocol `spiral`, right arm), best of "
             f"{args.repeat} after a warm-up; ratios against the baseline in the same run.", "",
             f"| estimator | {head} |", "|---|" + "---|---|" * len(ERRORS)]
    for label, t in rows:
        cells = " | ".join(f"{t[e][0] * 1e3:.1f} ({t[e][1] * 1e3:.1f}) | "
                           f"{t[e][0] / base[e][0]:.1f}×" for e in ERRORS)
        lines.append(f"| {label}{' (default)' if label == 'ml' else ''} | {cells} |")
    fits = {e: fit_trial(t, device) for e, t in trials.items()}
    lines += ["", "Default fit's self-calibration: " + "; ".join(
        f"{e}: kept {sorted(f.calibration) or 'none'}, {f.n_iter} iterations"
        for e, f in fits.items()) + "."]
    lines += ["", *environment_lines()]
    print("\n".join(lines))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(5):
            fit_trial(trials["paper-3d"], device)
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(25)


if __name__ == "__main__":
    main()
