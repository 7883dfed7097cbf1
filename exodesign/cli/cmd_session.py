"""``exodesign session --follow LOG --map MAP --side S``: refit a log while it is recorded.

About once a second (``--interval``) the log's complete lines are re-read and the COR refitted;
a progress line on stderr shows the samples, the COR, its SD and the misalignment. When the file
has not grown for ``--idle`` seconds, or on Ctrl-C, the final fit and the recommended setting
are printed (text, or one JSON object with ``--json``, the keys of ``adjust --json`` plus
``fit``); ``--html OUT`` also writes the fit's scene, once, at the end. Nothing is written
while the session runs. ``--view`` serves a live meshcat view on 127.0.0.1
(:mod:`exodesign.viz.scenes.live`): the fit, its 95 % ellipsoid, the recommended KCF and the notch
instructions, updated at every refit.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from exodesign.cli._common import (
    add_device_flag,
    add_force_flag,
    add_json_flag,
    add_trial_fit_flags,
    emit_json,
    info,
    load_device,
    number,
    port,
    setting_display,
    setting_from_display,
    trial_fit_options,
)
from exodesign.cli._guards import warn

seconds = number(float, low=0, low_open=True, unit="s")


def register(sub: Any) -> None:
    """Add the ``session`` subcommand."""
    p = sub.add_parser("session", help="refit a device log while it is being recorded, then "
                       "recommend the setting")
    p.add_argument("--follow", type=Path, required=True, metavar="LOG",
                   help="the device log being written")
    p.add_argument("--map", type=Path, required=True, metavar="MAP.toml",
                   help="its log map (docs/formats.md)")
    p.add_argument("--side", choices=("right", "left"), required=True, help="the arm")
    p.add_argument("--drop-invalid", action="store_true",
                   help="drop rows with an empty or non-numeric cell (see fit --map)")
    p.add_argument("--setting-mm", type=setting_display, default=None, metavar="NAME=V,...",
                   help="the device's setting during the recording (default: centred)")
    p.add_argument("--interval", type=seconds, default=1.0, metavar="S",
                   help="least time between refits (default 1 s)")
    p.add_argument("--idle", type=seconds, default=5.0, metavar="S",
                   help="end when the log has not grown for this long (default 5 s)")
    p.add_argument("--view", action="store_true",
                   help="show the fit, its 95%% ellipsoid and the notch instructions live in a "
                   "meshcat viewer on 127.0.0.1 (the URL goes to stderr)")
    p.add_argument("--port", type=port, default=None,
                   help="port of the live view (default: 7000 or the next free)")
    p.add_argument("--html", type=Path, default=None, metavar="OUT",
                   help="at the end, write the final scene of the live view (fit, 95%% "
                   "ellipsoid, recommended KCF, instructions) as a self-contained HTML file "
                   "(checked before following; the output policy applies)")
    p.add_argument("--accept-unusable", action="store_true",
                   help="recommend a setting even when the final fit's verdict is 'unusable' "
                   "(by default that is refused, exit 2, after the final fit is printed)")
    add_trial_fit_flags(p)
    add_force_flag(p)
    add_device_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def _progress(update: Any) -> str:
    if update.fit is None:
        return f"{update.elapsed:6.1f} s  {update.n_samples:6d} samples  waiting: " \
               f"{update.error}"[:160]
    out = update.fit.to_json()
    cor = ", ".join("-" if v is None else f"{v:.1f}" for v in out["cor_mm"])
    sds = [v for v in out["cor_sd_mm"] if v is not None and math.isfinite(v)]
    sd = f"SD <= {max(sds):.2f} mm" if sds else "SD not determined"
    mis = out.get("misalignment_mm")
    shown = "not determined" if mis is None else f"{mis:.1f} mm"
    verdict = out.get("quality", {}).get("verdict")
    return (f"{update.elapsed:6.1f} s  {update.n_samples:6d} samples  COR [{cor}] mm  "
            f"{sd}  misalignment {shown}" + (f"  {verdict}" if verdict else ""))


def final_line(fit_json: dict[str, Any]) -> str:
    """``final fit: COR [..] mm, SD [..] mm from N samples; verdict good (reason)``."""
    cor = ", ".join("null" if v is None else f"{v:.2f}" for v in fit_json["cor_mm"])
    sd = ", ".join("n/a" if v is None else f"{v:.2f}" for v in fit_json["cor_sd_mm"])
    q = fit_json.get("quality")
    verdict = f"; verdict {q['verdict']} ({q['reason']})" if q else "; no verdict"
    return f"final fit: COR [{cor}] mm, SD [{sd}] mm from {fit_json['n_points']} samples{verdict}"


def run(args: argparse.Namespace) -> int:
    """Follow the log, then print the final fit and recommendation."""
    from exodesign.adjust import recommend
    from exodesign.cor import fit_trial
    from exodesign.exceptions import AdjustmentError, TrialError
    from exodesign.files import Outputs
    from exodesign.trial.follow import LogFollower, follow

    # The log may appear once recording starts, but its folder must be there.
    if not args.follow.parent.is_dir() or args.follow.is_dir():
        raise TrialError("no such folder for the log, or the log is a folder",
                         path=str(args.follow))
    outputs = Outputs(force=args.force)
    staged = None if args.html is None else outputs.file(args.html, flag="--html")
    device = load_device(args)
    setting = None if args.setting_mm is None else setting_from_display(device, args.setting_mm)
    follower = LogFollower(args.follow, args.map, side=args.side, device=device,
                           drop_invalid=args.drop_invalid)
    width = [0]
    live: list[Any] = []
    title = f"{args.follow.name}: live COR fit, {args.side} arm"

    def draw(fit: Any) -> None:
        from exodesign.exceptions import ExodesignError
        from exodesign.viz.scenes.live import LiveView, session_scene

        why = None
        try:
            plan = recommend(device, {args.side: fit}, setting,
                             accept_unusable=args.accept_unusable)
        except ExodesignError as exc:
            plan, why = None, str(exc)
        scene = session_scene(device, args.side, fit, setting, plan,
                              f"{title} ({fit.n_points} samples)", why)
        if live:
            live[0].update(scene)
        else:
            live.append(LiveView(scene, args.port))
            info(f"\nexodesign session: live view on {live[0].url} (127.0.0.1 only)")

    def show(update: Any) -> None:
        if args.view and update.fit is not None:
            draw(update.fit)
        line = _progress(update)
        pad = max(0, width[0] - len(line))
        width[0] = len(line)
        sys.stderr.write("\r" + line + " " * pad)
        sys.stderr.flush()

    info(f"exodesign session: following {args.follow} (Ctrl-C or {args.idle:g} s without "
         f"new data ends it)")
    options = trial_fit_options(args)
    _, interrupted = follow(follower, lambda t: fit_trial(t, device, options=options),
                            interval=args.interval, idle=args.idle, on_update=show)
    if width[0]:
        sys.stderr.write("\n")
    info("exodesign session: " + ("interrupted; " if interrupted else "the log stopped "
                                  "growing; ") + "final fit")
    trial = follower.read()
    fit = fit_trial(trial, device)
    fit_json = fit.to_json()
    try:
        adj = recommend(device, {args.side: fit}, setting, accept_unusable=args.accept_unusable)
    except AdjustmentError:
        info(final_line(fit_json))  # stderr: stdout stays empty when no answer is given
        raise
    finally:
        if live:
            live[0].stop()
    out = adj.to_json()
    out["warnings"] = list(follower.warnings) + list(fit.warnings) \
        + out["warnings"]
    out["fit"] = fit_json
    out["interrupted"] = interrupted
    if staged is not None:
        from exodesign.viz.scenes.live import session_scene

        scene = session_scene(device, args.side, fit, setting, adj,
                              f"{args.follow.name}: COR fit, {args.side} arm, {fit.n_points} "
                              f"samples (session)", warnings=out["warnings"])
        with outputs:
            scene.write_html(staged)
            outputs.commit()
        info(f"exodesign session: wrote {args.html}")
    if args.json:
        emit_json(out)
        return 0
    from exodesign.cli.cmd_adjust import _text

    for w in out["warnings"]:
        warn(w)
    print(_text(out))
    print(final_line(fit_json))
    return 0
