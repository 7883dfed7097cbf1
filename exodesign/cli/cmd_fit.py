"""``exodesign fit FILE``: the COR of a trial CSV (``--side``) or a points CSV."""

from __future__ import annotations

import argparse
import warnings
from typing import Any

from exodesign.cli._common import (
    add_device_flag,
    add_json_flag,
    add_trial_source_flags,
    emit_json,
    info,
    is_trial_source,
    load_device,
    positive_mm,
    read_trial_from,
    setting_to_display,
)
from exodesign.cor import METHODS, fit_points, fit_trial
from exodesign.exceptions import TrialError
from exodesign.trial import TrialWarning, read_points_csv, sniff_csv_kind


def register(sub: Any) -> None:
    """Add the ``fit`` subcommand."""
    p = sub.add_parser("fit", help="estimate the COR of a trial CSV or a points CSV")
    p.add_argument("file", metavar="FILE", help="trial CSV (time_s, phi_deg, theta_deg, "
                   "dl_mm), points CSV (x_mm, y_mm, z_mm), device log (--map) or ROS 2 bag")
    p.add_argument("--side", choices=("right", "left"), default=None,
                   help="the arm of a trial (default: the file's '# side:' comment)")
    p.add_argument("--l-init-mm", type=positive_mm, default=None, metavar="MM",
                   help="initial interface length (default: the file's, else the device's)")
    p.add_argument("--method", choices=tuple(METHODS), default=None,
                   help="estimator (default: ml for trials, geometric for points)")
    add_trial_source_flags(p)
    add_device_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Fit and print the COR (text, or the CONTRACT's JSON with ``--json``)."""
    device = load_device(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TrialWarning)
        kind = "trial" if is_trial_source(args, args.file) else sniff_csv_kind(args.file)
        setting = None
        if kind == "trial":
            trial = read_trial_from(args, args.file, side=args.side, device=device,
                                    l_init=None if args.l_init_mm is None
                                    else args.l_init_mm * 1e-3)
            fit = fit_trial(trial, device, method=args.method)
            setting = trial.setting
        else:
            if args.side is not None or args.l_init_mm is not None:
                raise TrialError("--side and --l-init-mm apply to trial files, this is a "
                                 "points file", path=args.file)
            fit = fit_points(read_points_csv(args.file), method=args.method)
    out = fit.to_json()
    if kind == "trial":
        out["side"] = trial.side
        if setting is not None:
            out["setting_mm"] = setting_to_display(device, setting)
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
    if "setting_mm" in out:
        lines.append("setting during the trial: " + ", ".join(
            f"{k}={v:g}" for k, v in out["setting_mm"].items()))
    for name, value in out.get("calibration", {}).items():
        lines.append(f"calibration {name} = {value:.4g}")
    print("\n".join(lines))
    for w in out["warnings"]:
        info(f"warning: {w}")
    return 0
