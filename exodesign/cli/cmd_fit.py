"""``exodesign fit FILE``: the COR of a trial CSV (``--side``) or a points CSV."""

from __future__ import annotations

import argparse
import warnings
from typing import Any

from exodesign.cli._common import (
    add_device_flag,
    add_json_flag,
    emit_json,
    info,
    load_device,
    positive_mm,
)
from exodesign.cor import METHODS, fit_points, fit_trial
from exodesign.exceptions import TrialError
from exodesign.trial import TrialWarning, read_points_csv, read_trial_csv, sniff_csv_kind


def register(sub: Any) -> None:
    """Add the ``fit`` subcommand."""
    p = sub.add_parser("fit", help="estimate the COR of a trial CSV or a points CSV")
    p.add_argument("file", metavar="FILE", help="trial CSV (time_s, phi_deg, theta_deg, "
                   "dl_mm) or points CSV (x_mm, y_mm, z_mm)")
    p.add_argument("--side", choices=("right", "left"), default=None,
                   help="the arm of a trial (default: the file's '# side:' comment)")
    p.add_argument("--l-init-mm", type=positive_mm, default=None, metavar="MM",
                   help="initial interface length (default: the file's, else the device's)")
    p.add_argument("--method", choices=tuple(METHODS), default=None,
                   help="estimator (default: ml for trials, geometric for points)")
    add_device_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Fit and print the COR (text, or the CONTRACT's JSON with ``--json``)."""
    device = load_device(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TrialWarning)
        kind = sniff_csv_kind(args.file)
        if kind == "trial":
            trial = read_trial_csv(args.file, side=args.side, device=device,
                                   l_init=None if args.l_init_mm is None
                                   else args.l_init_mm * 1e-3)
            fit = fit_trial(trial, device, method=args.method)
        else:
            if args.side is not None or args.l_init_mm is not None:
                raise TrialError("--side and --l-init-mm apply to trial files, this is a "
                                 "points file", path=args.file)
            fit = fit_points(read_points_csv(args.file), method=args.method)
    out = fit.to_json()
    out["warnings"] = [str(w.message) for w in caught
                       if issubclass(w.category, TrialWarning)] + out["warnings"]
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
        shown = (f"[{', '.join('-' if v is None else f'{v:.4g}' for v in value)}]"
                 if isinstance(value, list) else f"{value:.4g}")
        lines.append(f"calibration {name} = {shown}")
    print("\n".join(lines))
    for w in out["warnings"]:
        info(f"warning: {w}")
    return 0
