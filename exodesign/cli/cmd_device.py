"""``exodesign device``: describe a device (axes, ranges, steps, KCF origins, l_init)."""

from __future__ import annotations

import argparse
from typing import Any

from exodesign.cli._common import add_device_flag, add_json_flag, emit_json, load_device


def register(sub: Any) -> None:
    """Add the ``device`` subcommand."""
    p = sub.add_parser("device", help="describe a device: adjustment axes, ranges, KCF origins")
    add_device_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the device description (text, or JSON with ``--json``)."""
    device = load_device(args)
    desc = device.to_json()
    if args.json:
        emit_json(desc)
        return 0
    lines = [f"device {desc['name']}  ({desc['spec']})", "adjustment axes:"]
    for a in desc["axes"]:
        step = f"step {a['step_mm']:g} {a['unit']}" if a["step_mm"] else "continuous"
        lines.append(f"  {a['name']:<14} {a['scope']:<6} [{a['lower_mm']:+g}, "
                     f"{a['upper_mm']:+g}] {a['unit']}, {step}, "
                     f"{'on body' if a['on_body'] else 'device off'}  (+ = {a['positive']})")
    for side, o in desc["kcf_origin_mm"].items():
        lines.append(f"kcf_{side} origin (centred): "
                     f"[{o[0]:.1f}, {o[1]:.1f}, {o[2]:.1f}] mm in torso")
    lines.append(f"l_init: {desc['l_init_mm']:g} mm")
    print("\n".join(lines))
    return 0
