"""``exodesign simulate``: write a synthetic trial CSV with its ground truth as comments."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from exodesign import __version__
from exodesign.cli._common import (
    CommandLineError,
    add_device_flag,
    add_force_flag,
    add_json_flag,
    add_protocol_flags,
    add_side_flag,
    emit_json,
    info,
    load_device,
    number,
    seed,
    setting_display,
    setting_from_display,
    vector_mm,
)
from exodesign.files import Outputs
from exodesign.simulate.simulator import DEFAULT_RATE_HZ


def register(sub: Any) -> None:
    """Add the ``simulate`` subcommand."""
    p = sub.add_parser("simulate", help="write a synthetic trial CSV (digital mock-up)",
                       description="Simulate one trial of one arm for a shoulder COR given in "
                       "the KCF at the setting, and write it as a trial CSV with the ground "
                       "truth as '#' comment lines.")
    p.add_argument("--cor-mm", type=vector_mm, metavar="X,Y,Z",
                   help="human COR in the side's KCF at the setting (the misalignment), mm")
    add_side_flag(p, "the arm")
    add_protocol_flags(p)  # --list describes the protocols and error models
    p.add_argument("--seed", type=seed, default=0, help="random seed (default 0)")
    p.add_argument("--out", type=Path, metavar="FILE", help="the trial CSV to write")
    p.add_argument("--rate-hz", type=number(float, low=0, low_open=True, unit="Hz"),
                   default=DEFAULT_RATE_HZ, metavar="F",
                   help=f"sampling rate, Hz (default {DEFAULT_RATE_HZ:g})")
    p.add_argument("--setting-mm", type=setting_display, default={}, metavar="NAME=V,...",
                   help="the adjustment setting during the trial (default: centred)")
    p.add_argument("--list", action="store_true",
                   help="list the protocols and error presets, and exit")
    add_device_flag(p)
    add_force_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def _list(as_json: bool) -> int:
    from exodesign.simulate import DEFAULT_ERRORS, DEFAULT_PROTOCOL, ERROR_PRESETS, PROTOCOLS

    protocols = {name: cls.description for name, cls in PROTOCOLS.items()}
    presets = {name: m.description for name, m in ERROR_PRESETS.items()}
    if as_json:
        emit_json({"protocols": protocols, "errors": presets,
                   "default_protocol": DEFAULT_PROTOCOL, "default_errors": DEFAULT_ERRORS})
        return 0
    lines = ["protocols (--protocol):"]
    lines += [f"  {n:<13} {d}" for n, d in protocols.items()]
    lines += ["error presets (--errors):"]
    lines += [f"  {n:<13} {d}" for n, d in presets.items()]
    print("\n".join(lines))
    return 0


def run(args: argparse.Namespace) -> int:
    """Simulate the trial and write it (a JSON summary with ``--json``)."""
    from exodesign.simulate import csv_truth, simulate_trial
    from exodesign.trial import write_trial_csv

    if args.list:
        return _list(args.json)
    missing = [flag for flag, value in (("--cor-mm", args.cor_mm), ("--side", args.side),
                                        ("--out", args.out)) if value is None]
    if missing:
        raise CommandLineError(f"simulate: the following arguments are required: "
                               f"{', '.join(missing)}")
    out: Path = args.out
    outputs = Outputs(force=args.force)
    staged = outputs.file(out, "--out")
    device = load_device(args)
    setting = setting_from_display(device, args.setting_mm)
    trial = simulate_trial(device, args.side, args.cor_mm, protocol=args.protocol,
                           errors=args.errors, seed=args.seed, n_samples=args.n_samples,
                           rate_hz=args.rate_hz, setting=setting)
    comments = {"generator": f"exodesign {__version__} simulate", "device": device.name,
                "rate_hz": args.rate_hz}
    with outputs:
        write_trial_csv(dataclasses.replace(trial, truth=csv_truth(trial.truth)), staged,
                        comments=comments)
        outputs.commit()
    truth = trial.truth
    summary = {"out": str(out), "side": trial.side, "n_samples": trial.n_samples,
               "rate_hz": args.rate_hz, "protocol": truth["protocol"],
               "errors": truth["errors"], "seed": truth["seed"],
               "cor_kcf_mm": truth["cor_kcf_mm"], "cor_torso_mm": truth["cor_torso_mm"],
               "radius_mm": truth["radius_mm"], "l_init_mm": device.l_init * 1e3,
               "l_init_true_mm": truth["l_init_true_mm"]}
    if args.json:
        emit_json(summary)
    else:
        info(f"wrote {out}: {trial.n_samples} samples of the {trial.side} arm, protocol "
             f"{truth['protocol']}, errors {truth['errors']}, seed {truth['seed']}")
    return 0
