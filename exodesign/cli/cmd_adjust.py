"""``exodesign adjust``: best reachable settings for measured CORs, and what to do on the scales.

Inputs (docs/cli.md): ``--cor-mm X,Y,Z`` (the COR in the side's KCF at the current setting, i.e.
the misalignment) or ``--trial FILE`` (fitted here), with ``--side``; bilateral
``--cor-right-mm``/``--cor-left-mm`` (or ``--trial-right``/``--trial-left``); a saved
``exodesign fit --json`` with ``--fit FILE --side S`` or ``--fit-right``/``--fit-left`` (COR and
covariance carried, :mod:`exodesign.adjust.fit_json`); trials may be device logs (``--map``) or
ROS 2 bags; ``--setting-mm
NAME=V,...`` the current setting (default: centred, or the setting a trial file records). A COR
flag may be repeated (segment CORs, a migrating COR).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from exodesign.cli._common import (
    CommandLineError,
    add_device_flag,
    add_json_flag,
    add_method_flag,
    add_side_flag,
    add_trial_fit_flags,
    add_trial_source_flags,
    chance,
    elevation_range_deg,
    emit_json,
    load_device,
    non_negative_mm,
    probability,
    setting_display,
    setting_from_display,
    trial_fit_options,
    vector_mm,
)
from exodesign.cli._guards import warn
from exodesign.device.spec import SIDES, Side

if TYPE_CHECKING:
    from exodesign.adjust import Cor
    from exodesign.device import Device

# The library's default, ``exodesign.adjust.MIN_DOFF_GAIN`` (1 mm), is not imported here so
# that building the parser does not load the solvers; tests/test_cli_conventions.py checks that
# they agree.
_MIN_DOFF_GAIN_MM = 1.0
_MIN_CONFIDENCE = 0.75
"""``exodesign.adjust.recommend.MIN_CONFIDENCE``, likewise (the same test)."""


def _names(text: str) -> list[str]:
    return [n.strip() for n in text.split(",") if n.strip()]


def register(sub: Any) -> None:
    """Add the ``adjust`` subcommand."""
    p = sub.add_parser(
        "adjust", help="best reachable adjustment settings, with instructions for the scales",
        description="Best reachable settings of the adjustment axes for measured shoulder "
        "CORs (each in its KCF at the current setting): the on-body plan first, the full plan, "
        "active bounds with the travel they would need, and instructions for the scales.")
    p.add_argument("--cor-mm", type=vector_mm, action="append", metavar="X,Y,Z",
                   help="COR in the --side KCF at the current setting, mm (repeatable)")
    p.add_argument("--trial", type=Path, metavar="FILE", help="trial CSV of the --side arm")
    p.add_argument("--fit", type=Path, metavar="FIT.json",
                   help="a saved 'exodesign fit --json' of the --side arm (COR and covariance)")
    add_side_flag(p, "the arm of --cor-mm / --trial / --fit")
    p.add_argument("--cor-right-mm", type=vector_mm, action="append", metavar="X,Y,Z",
                   help="right COR in kcf_right, mm (repeatable)")
    p.add_argument("--cor-left-mm", type=vector_mm, action="append", metavar="X,Y,Z",
                   help="left COR in kcf_left, mm (repeatable)")
    p.add_argument("--trial-right", type=Path, metavar="FILE", help="trial CSV of the right arm")
    p.add_argument("--trial-left", type=Path, metavar="FILE", help="trial CSV of the left arm")
    p.add_argument("--fit-right", type=Path, metavar="FIT.json",
                   help="saved 'exodesign fit --json' of the right arm")
    p.add_argument("--fit-left", type=Path, metavar="FIT.json",
                   help="saved 'exodesign fit --json' of the left arm")
    p.add_argument("--setting-mm", type=setting_display, metavar="NAME=V,...",
                   help="current setting (mm; degrees for rotary axes); default: centred, or "
                   "the setting the trial file records")
    p.add_argument("--continuous", action="store_true",
                   help="continuous settings instead of the scales' notches")
    p.add_argument("--objective", choices=("rms", "mean", "worst"), default="rms",
                   help="how the misalignments of the CORs and sides combine: root-mean-square "
                   "(default), mean or worst")
    p.add_argument("--uncertainty", choices=("nominal", "expected", "robust"),
                   default="nominal", help="use the fitted COR covariance (trials and saved "
                   "fits): expected (least expected true misalignment) or robust (least "
                   "--confidence percentile of it, kept only where it lowers that percentile "
                   "by 1 mm against the expected plan; otherwise the expected plan)")
    p.add_argument("--confidence", type=probability, default=0.95,
                   help="the percentile --uncertainty robust minimises (default 0.95)")
    p.add_argument("--lock", type=_names, default=[], metavar="NAME,...",
                   help="axes that must not move")
    p.add_argument("--min-doff-gain-mm", type=non_negative_mm,
                   default=_MIN_DOFF_GAIN_MM, metavar="MM",
                   help="gain that justifies taking the device off (default "
                   f"{_MIN_DOFF_GAIN_MM:g} mm)")
    p.add_argument("--hold-unobservable", action="store_true",
                   help="accept a trial whose COR is not observable along some direction: the "
                   "KCF is held there and only the observable part is optimised")
    p.add_argument("--accept-unusable", action="store_true",
                   help="give instructions even from a fit whose verdict is 'unusable' (by "
                   "default that is refused, exit 2)")
    p.add_argument("--working-range-deg", type=elevation_range_deg, metavar="LO:HI",
                   help="align for work with the arm between LO and HI degrees of elevation "
                   "(0 = arm down, 90 = horizontal): the target is the centre averaged over the "
                   "range (the fit's migration rate, else the literature's), and the "
                   "misalignment no static setting removes there (the floor) is reported; "
                   "needs --trial or a saved fit")
    p.add_argument("--prior-sd-mm", type=_prior_sd, default=None, metavar="S|X,Y,Z",
                   help="where the centre was expected before the trial: at the KCF origin "
                   "of the measured setting (the device sized from body measurements) within "
                   "this SD, mm (one, or per KCF axis); each COR is combined with it and the "
                   "plan uses the posterior (needs a covariance: --trial or --fit; "
                   "docs/adjustment_and_studies.md)")
    p.add_argument("--min-gain-mm", type=non_negative_mm, default=1.0, metavar="MM",
                   help="a side's own scales move only when that gains at least this much "
                   "expected misalignment under its COR's covariance (default 1 mm, a fifth "
                   "of a notch; 0: any gain; CORs without a covariance are taken as exact)")
    p.add_argument("--min-confidence", type=chance, default=_MIN_CONFIDENCE, metavar="P",
                   help="likewise, a side's own scales move only when the move leaves it "
                   f"better than not moving with at least this probability under its COR's "
                   f"covariance (default {_MIN_CONFIDENCE:g}; 0: any)")
    add_method_flag(p, flag="--fit-method", help="COR estimator for trials")
    add_trial_fit_flags(p, prefix="trials (the covariance --uncertainty uses): ")
    add_trial_source_flags(p)
    add_device_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def _fit(device: Device, path: Path, side: Side | None, method: str | None,
         args: argparse.Namespace) -> tuple[Side, Cor, dict[str, Any], list[str]]:
    """The COR of a trial file (``exodesign.cor.fit_file``), with its recorded setting."""
    from exodesign.adjust import Cor
    from exodesign.cor.fit_file import fit_file
    from exodesign.exceptions import TrialError

    result = fit_file(path, device=device, side=side, method=method,
                      log_map=args.map, topic=args.topic, drop_invalid=args.drop_invalid,
                      options=trial_fit_options(args))
    if result.trial is None or result.side is None:
        raise TrialError("--trial needs a trial (CSV, device log or ROS 2 bag), this is a "
                         "points file", path=str(path))
    cor = Cor.from_fit(result.fit, label=f"{result.side} COR ({path})",
                       setting=result.setting,
                       shoulder=args.shoulder or result.trial.shoulder or "human")
    return result.side, cor, result.to_json(), [f"{path}: {w}" for w in result.warnings]


def _saved_fit(device: Device, path: Path, side: Side | None
               ) -> tuple[Side, Cor, dict[str, Any], list[str]]:
    """A COR and its covariance (and recorded setting) from a saved ``fit --json`` file."""
    import dataclasses

    from exodesign.adjust.fit_json import read_fit_json
    from exodesign.exceptions import AdjustmentError, DeviceError

    saved = read_fit_json(path)
    if side is None and saved.side is None:
        raise CommandLineError(f"adjust: --fit {path}: the file does not name the arm; give "
                               f"--side right|left")
    if side is not None and saved.side is not None and saved.side != side:
        raise AdjustmentError(f"{path}: the fit is of the {saved.side} arm, not the {side}")
    arm: Side = side if side is not None else saved.side  # type: ignore[assignment]
    cor = saved.cor
    if saved.setting_mm is not None:
        try:
            setting = setting_from_display(device, saved.setting_mm)
        except DeviceError as exc:  # an unknown axis or a value outside its range
            raise AdjustmentError(f"{path}: field 'setting_mm': {exc}") from None
        cor = dataclasses.replace(cor, setting=setting)
    notes = [f"{path}: {w}" for w in saved.data.get("warnings", []) if isinstance(w, str)]
    if "misalignment_mm" not in saved.data:
        notes.append(f"{path}: a points fit: its COR is taken to be in the {arm} KCF")
    return arm, cor, saved.data, notes


def _inputs(args: argparse.Namespace) -> list[tuple[Side, str, Any]]:
    """(side, kind, value) for every COR source, after checking the flag combination."""
    single = args.cor_mm is not None or args.trial is not None or args.fit is not None
    per_side = any(getattr(args, k) is not None for k in
                   ("cor_right_mm", "cor_left_mm", "trial_right", "trial_left", "fit_right",
                    "fit_left"))
    if single and per_side:
        raise CommandLineError("adjust: use either --cor-mm/--trial with --side, or the "
                               "per-side flags --cor-right-mm/--cor-left-mm/--trial-right/"
                               "--trial-left, not both")
    if not single and not per_side:
        raise CommandLineError("adjust: give a COR: --cor-mm X,Y,Z with --side, --trial FILE, "
                               "--fit FIT.json, or --cor-right-mm/--cor-left-mm "
                               "(--trial-right/--trial-left, --fit-right/--fit-left)")
    out: list[tuple[Side, str, Any]] = []
    if single:
        if sum(v is not None for v in (args.cor_mm, args.trial, args.fit)) > 1:
            raise CommandLineError("adjust: --cor-mm, --trial and --fit are alternatives; give "
                                   "one")
        if args.fit is not None:
            out.append((args.side, "fit", args.fit))
        elif args.cor_mm is not None:
            if args.side is None:
                raise CommandLineError("adjust: --cor-mm needs --side right|left")
            out += [(args.side, "cor", v) for v in args.cor_mm]
        else:
            out.append((args.side, "trial", args.trial))
        return out
    if args.side is not None:
        raise CommandLineError("adjust: --side goes with --cor-mm/--trial; the per-side flags "
                               "name their side")
    for side in SIDES:
        cors = getattr(args, f"cor_{side}_mm")
        trial = getattr(args, f"trial_{side}")
        fit = getattr(args, f"fit_{side}")
        if sum(v is not None for v in (cors, trial, fit)) > 1:
            raise CommandLineError(f"adjust: --cor-{side}-mm, --trial-{side} and --fit-{side} "
                                   f"are alternatives; give one")
        out += [(side, "cor", v) for v in cors or []]
        if trial is not None:
            out.append((side, "trial", trial))
        if fit is not None:
            out.append((side, "fit", fit))
    return out


def run(args: argparse.Namespace) -> int:
    """Recommend settings; print instructions (text) or the JSON object (``--json``)."""
    from exodesign.adjust import Cor, recommend
    from exodesign.adjust.prior import CorPrior

    device = load_device(args)
    sources = _inputs(args)
    cors: dict[Side, list[Cor]] = {}
    fits: dict[str, list[dict[str, Any]]] = {}
    notes: list[str] = []
    for side, kind, value in sources:
        if kind == "cor":
            cors.setdefault(side, []).append(Cor(value))
            continue
        if kind == "fit":
            fitted_side, cor, fit_json, fit_notes = _saved_fit(device, value, side)
        else:
            fitted_side, cor, fit_json, fit_notes = _fit(device, value, side, args.fit_method,
                                                         args)
        cors.setdefault(fitted_side, []).append(cor)
        fits.setdefault(fitted_side, []).append(fit_json)
        notes += fit_notes
    current = None if args.setting_mm is None else setting_from_display(device, args.setting_mm)
    working = None
    if args.working_range_deg is not None:
        from exodesign.adjust.working_range import WorkingRange

        working = WorkingRange.from_deg(*args.working_range_deg)
    adj = recommend(device, {str(s): v for s, v in cors.items()}, current,
                    stepped=not args.continuous, objective=args.objective,
                    uncertainty=args.uncertainty, confidence=args.confidence,
                    lock=args.lock, min_doff_gain=args.min_doff_gain_mm * 1e-3,
                    unobservable="hold" if args.hold_unobservable else "error",
                    accept_unusable=args.accept_unusable, working_range=working,
                    prior=None if args.prior_sd_mm is None else CorPrior(args.prior_sd_mm),
                    min_gain=args.min_gain_mm * 1e-3, min_confidence=args.min_confidence)
    out = adj.to_json()
    out["warnings"] = notes + out["warnings"]
    if "prior" in out:
        _drop_prior_advice(out)
    out["cors_mm"] = {s: [[round(float(v) * 1e3, 6) + 0.0 for v in c.position] for c in cs]
                      for s, cs in cors.items()}
    if fits:
        out["fit"] = fits
    if args.json:
        emit_json(out)
        return 0
    for w in out["warnings"]:
        warn(w)
    print(_text(out))
    return 0


def _prior_sd(text: str) -> Any:
    """``S`` or ``X,Y,Z`` mm → SDs (3,) m, each in (0, 200] mm."""
    import math

    import numpy as np

    parts = text.split(",")
    try:
        values = [float(v) for v in parts]
    except ValueError:
        values = []
    if len(values) not in (1, 3) or not all(math.isfinite(v) and 0 < v <= 200 for v in values):
        raise argparse.ArgumentTypeError(f"expected one SD or three (X,Y,Z) in mm, each above 0 "
                                         f"and at most 200, got {text!r}"[:200])
    return np.broadcast_to(np.asarray(values) * 1e-3, (3,)).copy()


def _range(p: Mapping[str, Any]) -> str:
    """A prediction's expected value, 95 % range and chance of helping (empty without one).

    ``expected 6.1 mm, 95 % range 2.0–11.3 mm, 82 % chance better than not moving`` (the
    chance only where the plan moves).
    """
    if p.get("expected_mm") is None:
        return ""
    chance = "" if p.get("p_better") is None else \
        f", {100 * p['p_better']:.0f} % chance better than not moving"
    return (f"expected {p['expected_mm']:.1f} mm, 95 % range {p['low_95_mm']:.1f}–"
            f"{p['high_95_mm']:.1f} mm{chance}")


def _drop_prior_advice(out: dict[str, Any]) -> None:
    """Take "adjust with the sizing as a prior" out of the fits' words: it is being done."""
    from exodesign.cor.quality import PRIOR_ADVICE

    def drop(text: str) -> str:
        return text.replace(f"; or {PRIOR_ADVICE}", "").replace(f": {PRIOR_ADVICE}", "")

    out["warnings"] = [drop(w) for w in out["warnings"]]
    for qs in out["cor_quality"].values():
        for q in qs:
            if q.get("reason"):
                q["reason"] = drop(q["reason"])


def _fit_line(q: Mapping[str, Any]) -> str:
    sd = q["sd_mm"]
    sds = ", ".join(f"{a} {'n/a' if v is None else f'{v:.2f}' if v < 10 else f'{v:.1f}'}"
                    for a, v in zip("xyz", sd, strict=True))
    sd_text = f"SD {sds} mm" if any(v is not None for v in sd) else "no covariance"
    if q["verdict"] is None:
        return f"{q['label']}: no fit (a COR given directly), {sd_text}"
    return f"{q['label']}: {q['verdict']}, {sd_text} ({q['reason']})"


def _floor_line(out: Mapping[str, Any]) -> str:
    """The working range, the target's shift and the floor, as one line."""
    lo, hi = out["working_range_deg"]
    rms, worst = out["misalignment_floor_mm"], out["misalignment_floor_max_mm"]
    if isinstance(rms, dict):
        floor = "; ".join(f"{s} {rms[s]:.1f} mm RMS (max {worst[s]:.1f} mm)" for s in rms)
    else:
        floor = f"{rms:.1f} mm RMS (max {worst:.1f} mm)"
    shifts = ", ".join(f"{t['label']} moved {_norm(t['target_shift_mm']):.1f} mm"
                       for ts in out["working_range"].values() for t in ts)
    return (f"  aligned for {lo:g}–{hi:g}° of elevation ({shifts}); no static setting does "
            f"better than {floor} over that range (the centre migrates)")


def _norm(v: list[float]) -> float:
    return float(sum(x * x for x in v)) ** 0.5


def _text(out: Mapping[str, Any]) -> str:
    res = out["residual_mm"]
    before = out["residual_before_mm"]
    pred = out.get("prediction", {})
    plan = {"none": "no change", "on_body": "on-body plan", "full": "full plan"}
    lines = [f"fit {_fit_line(q)}" for qs in out["cor_quality"].values() for q in qs]
    if isinstance(res, dict):
        mis = "; ".join(f"{s} {before[s]:.1f} → {res[s]:.1f} mm"
                        + (f" ({r})" if (r := _range(pred.get(s, {}))) else "") for s in res)
        lines.append(f"misalignment: {mis} ({plan[out['recommended']]})")
    else:
        lines.append(f"misalignment: {before:.1f} → {res:.1f} mm at the fitted COR "
                     f"({plan[out['recommended']]})" if pred.get("expected_mm") is not None
                     else f"misalignment: {before:.1f} → {res:.1f} mm "
                     f"({plan[out['recommended']]})")
        if _range(pred):
            basis = "the fits combined with the prior" if "prior" in out else \
                "the fit's covariance alone; what the sizing knew would enter with --prior-sd-mm"
            lines.append(f"  true misalignment after: {_range(pred)} ({basis})")
    if out["uncertainty"] != "nominal":
        key = f"{out['uncertainty']}_mm"
        body = out[out["recommended"]] if out["recommended"] in ("on_body", "full") else None
        if body is not None and key in body:
            v = body[key]
            what = ("expected misalignment" if out["uncertainty"] == "expected" else
                    f"{100 * out['confidence']:g}th percentile of the misalignment")
            vals = (", ".join(f"{s} {x:.1f} mm" for s, x in v.items()) if isinstance(v, dict)
                    else f"{v:.1f} mm")
            lines.append(f"  plan made for the {what}: {vals}")
    if "working_range_deg" in out:
        lines.append(_floor_line(out))
    if "prior" in out:
        sd = out["prior"]["sd_mm"]
        sds = f"{sd[0]:g}" if len(set(sd)) == 1 else "/".join(f"{v:g}" for v in sd)
        lines.append(f"  planned on the fits combined with the prior (centre expected at the "
                     f"KCF origin ± {sds} mm); the COR and SDs above are the combination's")
    lines += [f"  {i + 1}. {step}" for i, step in enumerate(out["instructions"])]
    for text in out["limits"]:
        lines.append(f"at limit: {text}")
    if out["recommended"] == "on_body" and out["doffing_gain_mm"] > 0:
        lines.append(f"taking the device off would gain {out['doffing_gain_mm']:.2f} mm "
                     f"({out['objective']} misalignment)")
    return "\n".join(lines)
