"""``exodesign study``: accommodation of a population, per-bound stops, the recommended redesign.

``exodesign study FILE`` reads a population CSV; ``exodesign study --ansur`` uses the packaged
ANSUR II model instead (``--sex``, ``--female-share``, ``--n``, ``--scatter-mm``, ``--seed``).
``--figures DIR`` writes the accommodation curves, the Pareto front and the COR cloud;
``--export DIR`` writes the redesigned device (URDF + spec) that ``--device`` loads back.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from exodesign.cli._common import (
    CommandLineError,
    add_device_flag,
    add_force_flag,
    add_json_flag,
    elevation_range_deg,
    emit_json,
    load_device,
    number,
    positive_mm,
    seed,
    setting_display,
    setting_from_display,
)
from exodesign.cli.progress import ProgressBar
from exodesign.files import Outputs
from exodesign.population import (
    Population,
    ansur_population,
    read_population_csv,
    write_population_csv,
)

if TYPE_CHECKING:
    from exodesign.device import Device


def _scatter(text: str) -> tuple[float, float, float]:
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected SD or SDx,SDy,SDz in mm, got {text!r}") \
            from None
    if len(values) not in (1, 3) or not all(math.isfinite(v) and v >= 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected SD or SDx,SDy,SDz in mm (>= 0), got {text!r}")
    return (values[0],) * 3 if len(values) == 1 else (values[0], values[1], values[2])


def _positive_named(expected: str) -> Callable[[str], dict[str, float]]:
    """A parser of ``NAME=V,...`` with every ``V`` > 0; ``expected`` names ``V`` in errors."""
    def parse(text: str) -> dict[str, float]:
        out: dict[str, float] = {}
        for item in text.split(","):
            name, sep, value = item.partition("=")
            try:
                v = float(value)
            except ValueError:
                v = float("nan")
            if not sep or not name.strip() or not (math.isfinite(v) and v > 0):
                raise argparse.ArgumentTypeError(f"expected NAME={expected}, got {item!r}")
            out[name.strip()] = v
        return out

    return parse


_weights = _positive_named("WEIGHT (> 0)")
_values = _positive_named("STEP (mm, > 0)")


def _spans(text: str) -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        lo, colon, hi = value.partition(":")
        try:
            pair = (float(lo), float(hi))
        except ValueError:
            pair = (float("nan"), float("nan"))
        if not sep or not colon or not name.strip() or not all(math.isfinite(v) for v in pair) \
                or pair[0] >= pair[1]:
            raise argparse.ArgumentTypeError(f"expected NAME=LO:HI (mm, LO < HI), got {item!r}")
        out[name.strip()] = pair
    return out


def _names(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected NAME,... (axis names), got {text!r}")
    return names


def register(sub: Any) -> None:
    """Add the ``study`` subcommand."""
    p = sub.add_parser("study", help="population accommodation and range redesign",
                       description="Accommodation of a population of shoulder CORs by the "
                       "device, which bound stops whom, and the least added travel that "
                       "reaches the target accommodation.")
    p.add_argument("file", nargs="?", type=Path, metavar="FILE",
                   help="population CSV (subject, side, x_mm, y_mm, z_mm in the torso frame)")
    p.add_argument("--ansur", action="store_true",
                   help="use the packaged ANSUR II population model instead of FILE")
    p.add_argument("--sex", choices=("female", "male"), default=None,
                   help="keep one sex (ANSUR, or a FILE with a sex column)")
    p.add_argument("--female-share", type=number(float, low=0, high=1, what="a fraction in [0, 1]"),
                   default=None, metavar="F",
                   help="ANSUR: re-weight the sexes to this female fraction")
    p.add_argument("--n", type=number(int, low=1), default=None, metavar="N",
                   help="ANSUR: resample N people (real rows, with replacement)")
    p.add_argument("--scatter-mm", type=_scatter, default=None, metavar="SD[,SDy,SDz]",
                   help="ANSUR: per-shoulder normal scatter of the COR model, mm")
    p.add_argument("--seed", type=seed, default=0, help="ANSUR: seed of resampling and scatter "
                   "(also of the migration rates --working-range-deg draws)")
    p.add_argument("--tolerance-mm", type=positive_mm, default=10.0,
                   help="allowed misalignment, mm (default 10)")
    p.add_argument("--target", default=0.95,
                   type=number(float, low=0, high=1, low_open=True, what="a fraction in (0, 1]"),
                   help="accommodation the redesign must reach (default 0.95)")
    p.add_argument("--symmetric", action="store_true",
                   help="grow mirrored right/left axes alike")
    p.add_argument("--axis-weight", type=_weights, default=None, metavar="NAME=W,...",
                   help="cost per mm of added travel per axis (default 1)")
    p.add_argument("--max-extension-mm", type=positive_mm, default=None,
                   help="most any bound may grow, mm")
    p.add_argument("--time-limit", type=number(float, low=0, low_open=True, unit="s"),
                   default=60.0, metavar="S",
                   help="seconds per mixed-integer solve (default 60)")
    p.add_argument("--step-mm", type=_values, default=None, metavar="NAME=V,...",
                   help="what-if: notch pitch of these axes, mm (degrees for rotary axes); "
                   "it must divide the range")
    p.add_argument("--on-body", type=_names, default=None, metavar="NAME,...",
                   help="what-if: make these axes adjustable while the device is worn")
    p.add_argument("--range-mm", type=_spans, default=None, metavar="NAME=LO:HI,...",
                   help="what-if: range of these axes, mm (degrees for rotary axes); the "
                   "redesign and the Pareto front grow these ranges")
    p.add_argument("--setting-mm", type=setting_display, default=None, metavar="NAME=V,...",
                   help="current setting (mm; degrees for rotary axes) at which the axes that "
                   "need the device taken off stay for the on-body answers; default centred")
    p.add_argument("--working-range-deg", type=elevation_range_deg, default=None,
                   metavar="LO:HI", help="also report the misalignment floor over this range of "
                   "arm elevation (0 = arm down): what no static setting removes as the centre "
                   "migrates (rates drawn per shoulder from the literature's ranges), and the "
                   "share of people whose floor exceeds the tolerance")
    p.add_argument("--figures", type=Path, default=None, metavar="DIR",
                   help="write accommodation curves, Pareto front and COR cloud (PNG) here")
    p.add_argument("--export", type=Path, default=None, metavar="DIR",
                   help="write the redesigned device (URDF + spec TOML) here")
    p.add_argument("--export-name", default=None, metavar="NAME",
                   help="file stem of the exported device (default <device>-redesign)")
    p.add_argument("--save-population", type=Path, default=None, metavar="CSV",
                   help="also write the studied population as a population CSV")
    add_device_flag(p)
    add_force_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def _population(args: argparse.Namespace) -> Population:
    if args.ansur and args.file is not None:
        raise CommandLineError("study: give either FILE or --ansur, not both")
    if not args.ansur and args.file is None:
        raise CommandLineError("study: give a population FILE, or --ansur for the packaged "
                               "ANSUR II model")
    ansur_only = {"--female-share": args.female_share, "--n": args.n,
                  "--scatter-mm": args.scatter_mm}
    if not args.ansur:
        given = [k for k, v in ansur_only.items() if v is not None]
        if given:
            raise CommandLineError(f"study: {', '.join(given)} only apply with --ansur")
        pop = read_population_csv(args.file)
        return pop.where("sex", args.sex) if args.sex else pop
    if args.n is not None:
        from exodesign.limits import check_study_subjects

        check_study_subjects(args.n, "--n")
    return ansur_population(sex=args.sex, n=args.n, seed=args.seed,
                            female_share=args.female_share,
                            scatter_mm=args.scatter_mm or 0.0)


def _what_if(device: Device, args: argparse.Namespace) -> tuple[Device, dict[str, Any]]:
    """The device with the ``--step-mm`` / ``--on-body`` / ``--range-mm`` what-ifs applied."""
    from exodesign.redesign.whatif import what_if

    changes: dict[str, Any] = {}
    for flag, given in (("--step-mm", args.step_mm), ("--on-body", args.on_body),
                        ("--range-mm", args.range_mm)):
        for name in given or ():
            if name not in device.axis_names:
                raise CommandLineError(f"study: {flag}: unknown axis {name!r}; axes are "
                                       f"{', '.join(device.axis_names)}")
    if not (args.step_mm or args.on_body or args.range_mm):
        return device, changes
    step = {n: device.axis(n).from_display(v) for n, v in (args.step_mm or {}).items()}
    spans = {n: (device.axis(n).from_display(lo), device.axis(n).from_display(hi))
             for n, (lo, hi) in (args.range_mm or {}).items()}
    if args.step_mm:
        changes["step_mm"] = dict(args.step_mm)
    if args.on_body:
        changes["on_body"] = list(args.on_body)
    if args.range_mm:
        changes["range_mm"] = {n: list(v) for n, v in args.range_mm.items()}
    return what_if(device, step=step, on_body=args.on_body or (), ranges=spans), changes


def run(args: argparse.Namespace) -> int:
    """Run the study and print it (text, or one JSON object with ``--json``)."""
    device = load_device(args)
    outputs, staged = _outputs(args, device.name)
    with outputs:
        return _run(args, device, outputs, staged)


FIGURES = ("accommodation_curves.png", "pareto_front.png", "cor_cloud.png")
"""The files ``--figures DIR`` writes (see :func:`write_study_figures`)."""


def _outputs(args: argparse.Namespace, device_name: str) -> tuple[Outputs, dict[str, Path]]:
    """Check every output of the study before anything is computed or written."""
    outputs = Outputs(force=args.force)
    staged: dict[str, Path] = {}
    if args.figures is not None:
        staged["figures"] = outputs.files_in(args.figures, FIGURES, flag="--figures")
    if args.export is not None:
        stem = args.export_name or f"{device_name}-redesign"
        if not stem or any(c in stem for c in '/\\:*?"<>|') or stem.startswith(".") or \
                any(ord(c) < 32 for c in stem):
            raise CommandLineError(f"study: --export-name {stem!r} is not a plain file name")
        staged["export"] = outputs.files_in(args.export, (f"{stem}.urdf", f"{stem}.toml"),
                                            flag="--export")
    if args.save_population is not None:
        staged["population"] = outputs.file(args.save_population, flag="--save-population")
    return outputs, staged


def _run(args: argparse.Namespace, device: Any, outputs: Outputs,
         staged: dict[str, Path]) -> int:
    from exodesign.redesign.study import run_study

    device, changes = _what_if(device, args)
    pop = _population(args)
    weights = None
    if args.axis_weight:
        unknown = sorted(set(args.axis_weight) - set(device.axis_names))
        if unknown:
            raise CommandLineError(f"study: --axis-weight: unknown axis {unknown[0]!r}; axes "
                                   f"are {', '.join(device.axis_names)}")
        weights = np.array([args.axis_weight.get(n, 1.0) for n in device.axis_names])
    bar = ProgressBar(enabled=not args.json)
    ok = False
    try:
        study = run_study(device, pop, args.tolerance_mm * 1e-3, args.target,
                          symmetric=args.symmetric, axis_weights=weights,
                          max_extension=None if args.max_extension_mm is None
                          else args.max_extension_mm * 1e-3,
                          time_limit=args.time_limit, explore=args.figures is not None,
                          setting=None if args.setting_mm is None
                          else setting_from_display(device, args.setting_mm),
                          progress=bar)
        summary = study.to_json()
        if args.working_range_deg is not None:
            from exodesign.adjust.working_range import WorkingRange
            from exodesign.redesign.working_floor import population_floor

            working = WorkingRange.from_deg(*args.working_range_deg)
            summary["working_range"] = population_floor(
                pop, working, args.tolerance_mm * 1e-3, args.seed).to_json()
            summary["working_range_deg"] = summary["working_range"]["working_range_deg"]
        if changes:
            summary["what_if"] = changes
        if args.figures is not None:
            from exodesign.viz.figures.redesign import write_study_figures

            bar(1.0, "figures")
            written = write_study_figures(study, staged["figures"])
            summary["figures"] = [str(args.figures / p.name) for p in written]
        ok = True
    finally:
        bar.close(ok)
    if args.export is not None:
        from exodesign.redesign.export import export_device

        files = export_device(device, study.design.ranges, staged["export"], args.export_name,
                              note=f"Recommended for {study.design.target:.4g} accommodation at "
                                   f"{args.tolerance_mm:g} mm of {pop.source}.")
        summary["export"] = {"urdf": str(args.export / files.urdf.name),
                             "spec": str(args.export / files.spec.name)}
    if args.save_population is not None:
        write_population_csv(pop, staged["population"], comments=[pop.source])
        summary["population_csv"] = str(args.save_population)
    outputs.commit()
    if args.json:
        emit_json(summary)
        return 0
    print(_text(summary))
    return 0


SHOW_CI_BELOW = 1000
"""Populations with fewer (effective) subjects show each fraction's 95 % interval in the text."""


def _ci(s: dict[str, Any], key: str, sep: str = "; ") -> str:
    """``; 95 % CI 71.2-84.0 %`` for a small population, else ``''``."""
    if s["confidence"]["n_effective"] >= SHOW_CI_BELOW or f"{key}_ci95" not in s:
        return ""
    lo, hi = s[f"{key}_ci95"]
    text = f"95 % CI {lo * 100:.1f}-{hi * 100:.1f} %"
    return f"{sep}{text}" if sep == "; " else f" ({text})"


def _shares(s: dict[str, Any], suffix: str) -> str:
    """``95.1 % with the full plan (device off where needed), 23.8 % on-body; 71.3 % ...``."""
    full = s[f"accommodated_fraction{suffix}"] * 100
    body = s[f"accommodated_fraction_on_body{suffix}"] * 100
    doff = s[f"needs_doffing_fraction{suffix}"] * 100
    return (f"{full:.1f} % with the full plan (the device taken off where needed"
            f"{_ci(s, f'accommodated_fraction{suffix}')}), {body:.1f} % with the on-body plan "
            f"alone{_ci(s, f'accommodated_fraction_on_body{suffix}', ' ')}; {doff:.1f} % need "
            f"the device taken off")


def _after(a: dict[str, Any], b: dict[str, Any]) -> str:
    return (f"on-body mean {a['mean']:.1f}, median {a['p50']:.1f}, p95 {a['p95']:.1f} mm; "
            f"full mean {b['mean']:.1f}, median {b['p50']:.1f}, p95 {b['p95']:.1f} mm")


def what_if_sentences(changes: dict[str, Any], units: dict[str, str]) -> list[str]:
    """The what-ifs applied, one sentence each (``width_right in notches of 2.5 mm``)."""
    out = [f"{name} in notches of {v:g} {units.get(name, 'mm')}"
           for name, v in changes.get("step_mm", {}).items()]
    out += [f"{name} adjustable while the device is worn" for name in changes.get("on_body", [])]
    out += [f"{name} ranging from {lo:+g} to {hi:+g} {units.get(name, 'mm')}"
            for name, (lo, hi) in changes.get("range_mm", {}).items()]
    return out


def _floor_lines(w: dict[str, Any], tolerance_mm: float) -> list[str]:
    """The working range's floor over the population, as sentences."""
    lo, hi = w["working_range_deg"]
    f, m = w["misalignment_floor_mm"], w["misalignment_floor_max_mm"]
    share, share_max = (100 * w["floor_exceeds_tolerance_fraction"],
                        100 * w["floor_max_exceeds_tolerance_fraction"])
    lines = [f"working range {lo:g}–{hi:g}° of elevation: the centre migrates, and no static "
             f"setting does better than a floor of median {f['p50']:.1f} mm RMS (p95 "
             f"{f['p95']:.1f} mm; at the literature's nominal rate {w['nominal_floor_mm']:.1f} "
             f"mm), up to median {m['p50']:.1f} mm at the range's ends",
             f"  {share:.1f} % of people have an RMS floor above the {tolerance_mm:g} mm "
             f"tolerance ({share_max:.1f} % at the range's ends): no range redesign "
             f"accommodates them over this range"]
    if share > 0:
        lines.append("  a passive degree of freedom that follows the centre would (ranges "
                     "cannot)")
    return lines


def _text(s: dict[str, Any]) -> str:
    p = s["population"]
    lines = [f"population: {p['n_subjects']} subjects, {p['n_shoulders']} shoulders "
             f"({p['source']})",
             f"device {s['device']}, tolerance {s['tolerance_mm']:g} mm"]
    if "what_if" in s:
        lines.append("what-if: " + "; ".join(what_if_sentences(s["what_if"],
                                                                s.get("units", {}))))
    lines.append(f"current ranges: {_shares(s, '')} ({s['n_accommodated']} subjects "
                 f"accommodated)")
    lines.append(f"redesigned ranges: {_shares(s, '_redesign')}")
    after = s["misalignment_after_mm"]
    lines.append("misalignment after adjustment (worse shoulder), today: "
                 + _after(after["on_body"], after["full"]))
    if "on_body_redesign" in after:
        lines.append("misalignment after adjustment (worse shoulder), redesigned: "
                     + _after(after["on_body_redesign"], after["full_redesign"]))
    for name, g in s.get("by_sex", {}).items():
        lines.append(f"  {name}: {g['accommodated_fraction'] * 100:.1f} % now, "
                     f"{g['accommodated_fraction_redesign'] * 100:.1f} % redesigned "
                     f"({g['n_subjects']} subjects)")
    lines.append("bounds that stop people (not accommodated, best setting beyond the bound):")
    for axis, bounds in s["stops"].items():
        for bound, st in bounds.items():
            if st["n_stopped"]:
                lines.append(f"  {axis:<14} {bound:<5} stops {st['n_stopped']:>5} by median "
                             f"{st['beyond_median_mm']:.1f} mm (max {st['beyond_max_mm']:.1f});"
                             f" {st['group']} alone frees {st['n_freed_with_group']}")
    if not s["target_reached"]:
        lines.append(f"target {s['target'] * 100:g} % cannot be reached: any ranges accommodate "
                     f"at most {s['best_reachable_fraction'] * 100:.1f} %")
    lines.append(f"redesign for {s['redesign_target'] * 100:.4g} % ({s['redesign']['method']}"
                 f"{', proven least travel' if s['redesign']['optimal'] else ''}): adds "
                 f"{s['added_travel_mm']:g} mm, accommodates "
                 f"{s['accommodated_fraction_redesign'] * 100:.1f} %"
                 f"{_ci(s, 'accommodated_fraction_redesign', ' ')}")
    for axis, (lo, hi) in s["ranges_mm"].items():
        old = s["current_ranges_mm"][axis]
        add = s["added_mm"][axis]
        unit = s.get("units", {}).get(axis, "mm")
        lines.append(f"  {axis:<14} [{old[0]:+g}, {old[1]:+g}] -> [{lo:+g}, {hi:+g}] {unit}"
                     f"{f'  (+{add[0]:g} below, +{add[1]:g} above)' if any(add) else ''}")
    if "working_range" in s:
        lines += _floor_lines(s["working_range"], s["tolerance_mm"])
    for w in s["warnings"]:
        lines.append(f"warning: {w}")
    for key in ("figures",):
        for f in s.get(key, []):
            lines.append(f"wrote {f}")
    if "export" in s:
        lines.append(f"wrote {s['export']['urdf']} and {s['export']['spec']}")
    return "\n".join(lines)
