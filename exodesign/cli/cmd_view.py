"""``exodesign view FILE``: a meshcat scene of a COR fit, live on 127.0.0.1 or as static HTML.

FILE is what ``exodesign fit`` takes: a trial CSV (with ``--side``, or a ``# side:`` comment)
or a points CSV. The scene shows the device at the trial's setting, the contact points, the
fitted sphere, the human COR and the misalignment vector and, for a trial, the recommended
setting (the "after" device and the residual vector). Without ``--html`` it serves the scene
on http://127.0.0.1:PORT/static/ (loopback only), prints that URL on stdout and serves until
Ctrl-C; with ``--html OUT`` it writes one self-contained HTML file and exits.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from exodesign.cli._common import (
    add_device_flag,
    add_fit_file_flags,
    add_force_flag,
    add_json_flag,
    emit_json,
    fit_file_of,
    info,
    load_device,
    port,
    setting_display,
    setting_from_display,
    setting_to_display,
)
from exodesign.cli._guards import flush_warnings, warn
from exodesign.files import Outputs


def register(sub: Any) -> None:
    """Add the ``view`` subcommand."""
    p = sub.add_parser("view", help="show a COR fit in a 3D scene (meshcat): live on "
                       "127.0.0.1, or --html OUT for a self-contained file")
    add_fit_file_flags(p, side_help="the arm (trials: required unless the file says; points: "
                       "draws the device with the points in that arm's KCF)")
    add_device_flag(p)
    add_force_flag(p)
    p.add_argument("--setting-mm", type=setting_display, default=None, metavar="NAME=V,...",
                   help="the device's setting during the trial (default: the file's, else "
                        "centred)")
    p.add_argument("--no-recommend", action="store_true",
                   help="do not show the recommended setting (before/after)")
    p.add_argument("--html", type=Path, default=None, metavar="OUT",
                   help="write a self-contained static HTML file instead of serving")
    p.add_argument("--port", type=port, default=None,
                   help="port of the live server on 127.0.0.1 (default: 7000 or the next free)")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Build the scene of the fit, then write it or serve it.

    With ``--json`` one JSON object goes to stdout: the ``fit``, the ``recommended_setting_mm``
    and the ``html`` file written (or the live server's ``url``, before serving). ``--html``
    follows the output policy (``docs/output-policy.md``): checked before the fit, written
    whole, an existing file replaced only with ``--force``.
    """
    outputs = Outputs(force=args.force)
    staged = None if args.html is None else outputs.file(args.html, flag="--html")
    device = load_device(args)
    setting = None if args.setting_mm is None else setting_from_display(device, args.setting_mm)
    with outputs:
        scene, out = build_scene(args, device, setting)
        if staged is not None:
            scene.write_html(staged)
            outputs.commit()
            out["html"] = str(args.html)
            if args.json:
                emit_json(out)
            else:
                info(f"exodesign view: wrote {args.html}")
            return 0
    return serve_until_interrupted(scene, args.port, out if args.json else None)


def build_scene(args: argparse.Namespace, device: Any, setting: dict[str, float] | None
                ) -> tuple[Any, dict[str, Any]]:
    """Read FILE, fit it, recommend (trials); the fit scene and the JSON summary."""
    from exodesign.adjust import Cor, recommend
    from exodesign.exceptions import AdjustmentError
    from exodesign.viz.scenes.fit import fit_scene

    result = fit_file_of(args, device)
    fit, side = result.fit, result.side
    notes = list(result.warnings)
    for line in notes:
        warn(line)
    if setting is None and result.setting is not None:
        setting = dict(result.setting)
    recommended = None
    if result.trial is not None and side is not None and not args.no_recommend:
        if all(fit.observable):
            cor = Cor.from_fit(fit, label=f"{side} COR ({args.file})", setting=result.setting)
            try:
                recommended = recommend(device, {side: cor}, setting).setting
            except AdjustmentError as exc:
                notes.append(f"no recommendation: {exc}")
        else:
            notes.append("no recommendation: the COR is not fully observable")
    name = Path(args.file).name
    what = f"{side} arm" if side else "points"
    title = f"{name}: COR fit, {what}, {fit.n_points} points ({fit.method})"
    scene = fit_scene(device if side else None, side, fit.points, fit.centre, fit.radius,
                      setting=setting, recommended_setting=recommended, title=title,
                      notes=notes)
    out: dict[str, Any] = {
        "file": str(args.file), "kind": result.kind, "side": side, "fit": result.to_json(),
        "setting_mm": None if setting is None or not side
        else setting_to_display(device, device.check_setting(setting)),
        "recommended_setting_mm": None if recommended is None
        else setting_to_display(device, recommended),
        "notes": notes}
    return scene, out


def serve_until_interrupted(scene: Any, port: int | None,
                            summary: dict[str, Any] | None = None) -> int:
    """Serve ``scene`` on 127.0.0.1 until Ctrl-C; the URL goes to stdout.

    With ``summary`` (``--json``) stdout gets that object with the ``url`` added instead.
    """
    from exodesign.viz.plumbing.server import LiveServer

    server = LiveServer(scene, port)
    if summary is None:
        print(server.url, flush=True)
    else:
        emit_json({**summary, "url": server.url})
        sys.stdout.flush()
    flush_warnings()        # the server runs until Ctrl-C: show the fit's warnings now
    info("exodesign view: serving on 127.0.0.1 only; press Ctrl-C to stop")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        info("exodesign view: stopped")
    finally:
        server.stop()
    return 0
