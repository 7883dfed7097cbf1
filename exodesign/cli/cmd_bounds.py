"""``exodesign bounds``: how precise a planned protocol can be (the KCR bound on the COR)."""

from __future__ import annotations

import argparse
from typing import Any

from exodesign.cli._common import (
    add_device_flag,
    add_json_flag,
    add_protocol_flags,
    add_side_flag,
    emit_json,
    load_device,
    vector_mm,
)


def register(sub: Any) -> None:
    """Add the ``bounds`` subcommand."""
    p = sub.add_parser("bounds", help="KCR bound on the COR for a planned protocol and errors")
    p.add_argument("--cor-mm", type=vector_mm, required=True, metavar="X,Y,Z",
                   help="the expected COR in the KCF (the misalignment), mm")
    add_side_flag(p, "the arm (default right)", default="right")
    add_protocol_flags(p)  # the error model's white noise and ADC steps enter the bound
    add_device_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the bound (text, or JSON with ``--json``)."""
    from exodesign.cor.bounds import protocol_bound
    from exodesign.cor.planning import planned_uncertainty

    device = load_device(args)
    bound = protocol_bound(device, args.side, args.cor_mm, protocol=args.protocol,
                           errors=args.errors, n_samples=args.n_samples)
    out: dict[str, Any] = {"protocol": args.protocol, "errors": args.errors, **bound.to_json()}
    plan = None
    if args.errors != "none":
        plan = planned_uncertainty(device, args.side, args.cor_mm, protocol=args.protocol,
                                   errors=args.errors, n_samples=args.n_samples)
        out["planned"] = plan.to_json()
    if args.json:
        emit_json(out)
        return 0
    sd = ", ".join("unobservable" if v is None else f"{v:.3f}" for v in out["cor_sd_mm"])
    print(f"KCR bound (sensor white noise only): COR SD [{sd}] mm, RMS {out['rms_mm']:.3f} mm "
          f"({out['n_points']} samples, protocol {args.protocol}, errors {args.errors})")
    if plan is not None:
        p = out["planned"]
        psd = ", ".join("undetermined" if v is None else f"{v:.3f}" for v in p["cor_sd_mm"])
        v = p["verdicts"]
        print(f"planned (what the fit reports, median of {p['n_trials']} simulated trials with "
              f"errors {args.errors}): COR SD [{psd}] mm, RMS {p['rms_mm']:.3f} mm; their RMS "
              f"error {p['error_rms_mm']:.3f} mm; verdicts {v['good']} good, "
              f"{v['doubtful']} doubtful, {v['unusable']} unusable")
    return 0
