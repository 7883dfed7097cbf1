"""The demo's sessions against the truth, over seeds, for the one-way and the returning spiral.

``exodesign demo`` runs one seed; its outcome for one shoulder is one draw. This runs the
whole session (:func:`exodesign.demo.session.run_wearers`: sizing, first trials, plan, check
trials, final plan) for :data:`SEEDS` with each motion of :data:`PROTOCOLS` (the recommended
one-way spiral, and ``spiral-return``, which measures a cuff's lag), and reports what the
tool saw (each trial fit's verdict, each arm's combined verdict) beside what the wearer got:
the true misalignment where the trials were measured and after the final plan, how many
shoulders the plans moved, improved or left worse. The baseline is not moving (the measured
setting, sized from the body measurements).

Run: ``python benchmarks/bench_demo_sessions.py [--mc N] [--out FILE]`` (N seeds, 8 by
default: 2025 — the demo's — and 1 … N − 1); results in
``benchmarks/results/demo_sessions.md``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from environment import environment_lines
from monte_carlo_cli import main_mc

from exodesign import Device
from exodesign.demo.session import run_wearers

PROTOCOLS = ("spiral", "spiral-return")
DEMO_SEED = 2025
"""``exodesign demo``'s default seed."""


def seeds(n: int) -> list[int]:
    """The demo's seed and ``1 … n − 1``."""
    return [DEMO_SEED, *range(1, n)]


def protocol_row(device: Device, protocol: str, n_seeds: int) -> str:
    """One motion's row: verdicts, and the truth before and after the final plan."""
    fits = {"good": 0, "doubtful": 0, "unusable": 0}
    combined = dict(fits)
    before, after, worse = [], [], []
    for seed in seeds(n_seeds):
        with tempfile.TemporaryDirectory() as folder:
            wearers = run_wearers(device, Path(folder), seed, lambda *_: None, protocol)
        for wearer in wearers:
            for arm in wearer.arms.values():
                for trial in arm.trials:
                    assert trial.fit.quality is not None
                    fits[trial.fit.quality.verdict()[0]] += 1
                combined[arm.combined.verdict[0]] += 1
                m0, m1 = (1e3 * arm.true_misalignment[s] for s in ("measured", "final"))
                before.append(m0)
                after.append(m1)
                if m1 > m0 + 1e-6:
                    worse.append(m1 - m0)
    b, a = np.asarray(before), np.asarray(after)
    change = a - b
    moved = int(np.sum(np.abs(change) > 1e-6))
    improved = int(np.sum(change < -1e-6))
    worst = f"{max(worse):.2f}" if worse else "–"
    return (f"| {protocol} | {fits['good']} / {fits['doubtful']} / {fits['unusable']} | "
            f"{combined['good']} / {combined['doubtful']} / {combined['unusable']} | "
            f"{b.mean():.2f} → {a.mean():.2f} | {np.median(b):.2f} → {np.median(a):.2f} | "
            f"{change.mean():+.2f} | {moved} / {improved} | {len(worse)} ({worst}) | "
            f"{b.size} |")


def run(n_seeds: int) -> str:
    device = Device.default()
    t0 = time.perf_counter()
    lines = [f"# The demo's sessions against the truth ({n_seeds} seeds: "
             f"{', '.join(map(str, seeds(n_seeds)))})", "",
             "Per motion, over every example wearer's shoulders of every seed: the trial "
             "fits' verdicts (first trials, repeats of unusable ones, check trials), each "
             "arm's combined verdict, and the true misalignment (mm) at the measured setting "
             "(sized from the body measurements: not moving) and after the final plan.", "",
             "| motion | fits good / doubtful / unusable | combined good / doubtful / "
             "unusable | true misalignment mean mm | median mm | mean change mm | "
             "shoulders moved / improved | worse (largest, mm) | shoulders |",
             "|---|---|---|---|---|---|---|---|---|"]
    for protocol in PROTOCOLS:
        lines.append(protocol_row(device, protocol, n_seeds))
        print(f"{protocol}: done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    lines += ["", f"Run time {time.perf_counter() - t0:.0f} s.", "", *environment_lines()]
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 8, "demo_sessions.md")


if __name__ == "__main__":
    main()
