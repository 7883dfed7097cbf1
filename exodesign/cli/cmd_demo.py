"""``exodesign demo``: the whole pipeline on packaged example data into ``--out DIR``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from exodesign.cli._common import (
    add_device_flag,
    add_force_flag,
    add_json_flag,
    emit_json,
    info,
    load_device,
    seed,
)


def register(sub: Any) -> None:
    """Add the ``demo`` subcommand."""
    p = sub.add_parser("demo", help="run the whole pipeline on packaged example data")
    p.add_argument("--out", type=Path, default=Path("exodesign-demo"), metavar="DIR",
                   help="output folder (default: ./exodesign-demo); an existing one needs --force, "
                        "and is replaced whole only if it holds nothing but a demo's files")
    p.add_argument("--seed", type=seed, default=2025, help="seed of the simulated trials")
    add_device_flag(p)
    add_force_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the demo; progress on stderr, a summary (or the results JSON) on stdout."""
    from exodesign.demo import run_demo
    from exodesign.demo.report import within_rounding_named

    start = time.perf_counter()
    device = load_device(args)

    def progress(message: str) -> None:
        info(f"[{time.perf_counter() - start:5.1f} s] {message}")

    results = run_demo(args.out, device=device, seed=args.seed, progress=progress,
                       force=args.force)
    if args.json:
        emit_json(results)
        return 0
    pop = results["population"]
    print(f"exodesign demo: {len(results['wearers'])} wearers fitted, adjusted and checked; "
          f"ANSUR II accommodation {100 * pop['accommodated_fraction']:.1f} % → "
          f"{100 * pop['accommodated_fraction_redesign']:.1f} % with "
          f"{pop['added_travel_mm']:.0f} mm more travel.")
    worse = [f"{w['subject']} {s}" for w in results["wearers"]
             for s, a in w["arms"].items() if a["truly_worse_after_final"]]
    slight = within_rounding_named(results)
    print("by the simulation's truth: " + (
        f"worse after the final plan: {', '.join(worse)}" if worse else
        "no shoulder ends worse than measured"
        + (f" by more than 0.1 mm ({', '.join(slight)})" if slight else "")))
    print(f"report: {args.out / 'report.md'}   scenes: {args.out / 'scenes'}")
    return 0
