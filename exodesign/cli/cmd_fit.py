"""``exodesign fit FILE``: the COR of a trial (CSV, device log, ROS 2 bag) or a points CSV."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from exodesign.cli._common import (
    add_device_flag,
    add_fit_file_flags,
    add_force_flag,
    add_json_flag,
    emit_json,
)
from exodesign.cli._guards import warn


def register(sub: Any) -> None:
    """Add the ``fit`` subcommand."""
    p = sub.add_parser("fit", help="estimate the COR of a trial or a points CSV")
    add_fit_file_flags(p, side_help="the arm of a trial (default: the file's '# side:' "
                       "comment); for points, the arm whose KCF they are in")
    p.add_argument("--repeat", type=Path, action="append", default=[], metavar="FILE",
                   help="another trial of the same arm at the same setting (may be given "
                   "more than once): the CORs are combined and checked for agreement")
    p.add_argument("--on-disagreement", choices=("widen", "refuse"), default="widen",
                   help="--repeat trials that disagree beyond their covariances: widen the "
                   "covariance by the spread between them (default) or refuse (exit 2)")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE.png",
                   help="write the fit-quality figure (residuals against time, covered part "
                   "of the sphere) of FILE's fit as a PNG")
    add_force_flag(p)
    add_device_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def _file_json(result: Any, device: Any, shoulder: str | None = None) -> dict[str, Any]:
    from exodesign.cli._common import setting_to_display

    out: dict[str, Any] = result.to_json()
    if result.side is not None:
        out["side"] = result.side
    if result.setting is not None and device is not None:
        out["setting_mm"] = setting_to_display(device, result.setting)
    if result.trial is not None:
        _elevation_keys(result, out, shoulder)
    return out


def _elevation_keys(result: Any, out: dict[str, Any], shoulder: str | None) -> None:
    """``shoulder`` and ``trial_elevation_mean_deg``: what ``adjust --working-range-deg`` needs."""
    import math

    from exodesign.cor.migration import trial_mean_elevation

    out["shoulder"] = shoulder or result.trial.shoulder or "human"
    elevation = trial_mean_elevation(result.fit)
    out["trial_elevation_mean_deg"] = (None if elevation is None
                                       else round(math.degrees(elevation), 6) + 0.0)


def run(args: argparse.Namespace) -> int:
    """Fit and print the COR (text, or the ``fit`` JSON of docs/cli.md with ``--json``)."""
    from exodesign.cli._common import device_or_none, fit_file_of
    from exodesign.files import Outputs

    outputs = Outputs(force=args.force)
    staged = None if args.plot is None else outputs.file(args.plot, flag="--plot")
    device = device_or_none(args)
    result = fit_file_of(args, device)
    fit = result.fit
    if result.trial is not None and device is None:
        from exodesign.device import Device

        device = Device.default()
    out = _file_json(result, device, args.shoulder)
    if args.repeat:
        out = _combined(args, result, device, out)
    if staged is not None:
        from exodesign.viz.figures.fit_quality import fit_quality_figure
        from exodesign.viz.figures.paper import save_figure

        figure = fit_quality_figure(fit)
        with outputs:
            save_figure(figure, staged)
            outputs.commit()
    if args.json:
        emit_json(out)
        return 0
    print("\n".join(_text(out)))
    for w in out["warnings"]:
        warn(w)
    return 0


def _combined(args: argparse.Namespace, first: Any, device: Any, out: dict[str, Any]
              ) -> dict[str, Any]:
    """The combined fit of ``FILE`` and the ``--repeat`` files, with each trial's own JSON."""
    import copy

    from exodesign.cli._common import fit_file_of
    from exodesign.cor.combine import combine, combined_verdict
    from exodesign.exceptions import TrialError

    results = [first]
    seen = {Path(first.path).resolve()}
    for path in args.repeat:
        if Path(path).resolve() in seen:
            raise TrialError("--repeat: this file is already in the combination (a trial "
                             "counted twice would halve its uncertainty)", path=str(path))
        seen.add(Path(path).resolve())
        again = copy.copy(args)
        again.file, again.side = path, first.side
        r = fit_file_of(again, device)
        if r.kind != first.kind:
            raise TrialError(f"--repeat: a {r.kind} file cannot be combined with the "
                             f"{first.kind} file {first.path}", path=str(path))
        if r.setting != first.setting:
            raise TrialError(f"--repeat: recorded at another setting than {first.path}; only "
                             f"trials at one setting can be combined", path=str(path))
        results.append(r)
    both, test = combine([r.fit for r in results], on_disagreement=args.on_disagreement)
    combined: dict[str, Any] = both.to_json()
    combined["consistency"] = test.to_json()
    verdicts = [r.fit.quality.verdict()[0] if r.fit.quality is not None else "good"
                for r in results]
    word, reason = combined_verdict(both, test, verdicts)
    combined["quality"] = {"verdict": word, "reason": reason}
    for key in ("side", "setting_mm"):
        if key in out:
            combined[key] = out[key]
    combined["trials"] = [{"file": str(r.path), **_file_json(r, device, args.shoulder)}
                          for r in results]
    return combined


def _text(out: dict[str, Any]) -> list[str]:
    cor = ", ".join("null" if v is None else f"{v:.2f}" for v in out["cor_mm"])
    sd = ", ".join("-" if v is None else f"{v:.2f}" for v in out["cor_sd_mm"])
    lines = [f"COR [{cor}] mm (SD [{sd}] mm), radius {out['radius_mm']:.2f} mm, "
             f"{out['n_points']} points, method {out['method']}"]
    if "misalignment_mm" in out and out["misalignment_mm"] is not None:
        lines.append(f"misalignment {out['misalignment_mm']:.2f} mm")
    if "quality" in out:
        q = out["quality"]
        lines.append(f"fit quality: {q['verdict']} ({q['reason']})")
        stated = [f"sensor zeros {q['zero_sd_deg']:g}°" if q.get("zero_sd_deg") else "",
                  f"slide timing {q['lag_sd_ms']:g} ms" if q.get("lag_sd_ms") else ""]
        if any(stated):
            lines.append(f"tolerances in the covariance: {', '.join(x for x in stated if x)} "
                         f"(alone √trace {q['tolerance_sd_mm']:.2f} mm)")
        if q.get("lag_curvature_ms2"):
            form = "a delay" if q["lag_form"] == "delay" else \
                "a first-order lag or a delay"
            lines.append(f"slide lag taken as {form}: the slide readings corrected by its "
                         f"second-order part ({q['lag_curvature_ms2']:.0f} ms²)")
    if "trials" in out:
        c = out["consistency"]
        lines.append(f"combined from {len(out['trials'])} trials: "
                     + ("they agree" if c["consistent"] else "they disagree")
                     + f" (chi-squared {c['chi2']:.1f} on {c['dof']} degrees of freedom, "
                     f"p = {c['p_value']:.2g})"
                     + ("" if c["consistent"] else
                        "; between-trial SD " + ", ".join(
                            f"{a} {v:.2f}" for a, v in zip("xyz", c["between_trial_sd_mm"],
                                                           strict=True))
                        + " mm in the covariance"))
    if "setting_mm" in out:
        lines.append("setting during the trial: " + ", ".join(
            f"{k}={v:g}" for k, v in out["setting_mm"].items()))
    for name, value in out.get("calibration", {}).items():
        if isinstance(value, list):
            shown = ", ".join("null" if v is None else f"{v:.4g}" for v in value)
            lines.append(f"calibration {name} = [{shown}]")
        else:
            lines.append(f"calibration {name} = {value:.4g}")
    return lines
