"""``exodesign fit FILE``: the COR of a trial CSV (``--side``) or a points CSV."""

from __future__ import annotations

import argparse
from typing import Any

from exodesign.cli._common import (
    add_device_flag,
    add_fit_file_flags,
    add_json_flag,
    emit_json,
    info,
)


def register(sub: Any) -> None:
    """Add the ``fit`` subcommand."""
    p = sub.add_parser("fit", help="estimate the COR of a trial CSV or a points CSV")
    add_fit_file_flags(p, side_help="the arm of a trial (default: the file's '# side:' "
                       "comment); for points, the arm whose KCF they are in")
    add_device_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Fit and print the COR (text, or the ``fit`` JSON of docs/cli.md with ``--json``)."""
    from exodesign.cli._common import device_or_none, fit_file_of

    out = fit_file_of(args, device_or_none(args)).to_json()
    if args.json:
        emit_json(out)
        return 0
    cor = ", ".join("null" if v is None else f"{v:.2f}" for v in out["cor_mm"])
    sd = ", ".join("-" if v is None else f"{v:.2f}" for v in out["cor_sd_mm"])
    lines = [f"COR [{cor}] mm (SD [{sd}] mm), radius {out['radius_mm']:.2f} mm, "
             f"{out['n_points']} points, method {out['method']}"]
    if "misalignment_mm" in out and out["misalignment_mm"] is not None:
        lines.append(f"misalignment {out['misalignment_mm']:.2f} mm")
    for name, value in out.get("calibration", {}).items():
        lines.append(f"calibration {name} = {value:.4g}")
    print("\n".join(lines))
    for w in out["warnings"]:
        info(f"warning: {w}")
    return 0
