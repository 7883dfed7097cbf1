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
import math
import sys
import warnings
from pathlib import Path
from typing import Any

from exodesign.cli._common import (
    add_device_flag,
    add_force_flag,
    add_json_flag,
    emit_json,
    info,
    load_device,
    positive_mm,
    setting_display,
    setting_from_display,
)
from exodesign.cor import METHODS
from exodesign.files import Outputs


def register(sub: Any) -> None:
    """Add the ``view`` subcommand."""
    p = sub.add_parser("view", help="show a COR fit in a 3D scene (meshcat): live on "
                       "127.0.0.1, or --html OUT for a self-contained file")
    p.add_argument("file", type=Path, metavar="FILE", help="trial CSV or points CSV")
    p.add_argument("--side", choices=("right", "left"), default=None,
                   help="the arm (trials: required unless the file says; points: draws the "
                        "device with the points in that arm's KCF)")
    add_device_flag(p)
    p.add_argument("--l-init-mm", type=positive_mm, default=None, metavar="MM",
                   help="initial interface length of the trial, mm (default: the file's, else "
                        "the device's)")
    p.add_argument("--method", choices=tuple(METHODS), default=None,
                   help="estimator (default: ml for trials, geometric for points)")
    p.add_argument("--setting-mm", type=setting_display, default=None, metavar="NAME=V,...",
                   help="the device's setting during the trial (default: the file's, else "
                        "centred)")
    p.add_argument("--no-recommend", action="store_true",
                   help="do not show the recommended setting (before/after)")
    p.add_argument("--html", type=Path, default=None, metavar="OUT",
                   help="write a self-contained static HTML file instead of serving")
    p.add_argument("--port", type=int, default=None,
                   help="port of the live server on 127.0.0.1 (default: 7000 or the next free)")
    add_force_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Build the scene of the fit, then write it or serve it."""
    from exodesign.exceptions import VisualisationError

    if args.port is not None and not 0 <= args.port <= 65535:
        raise VisualisationError(f"--port must be 0..65535, got {args.port}")
    if args.l_init_mm is not None and not (math.isfinite(args.l_init_mm) and args.l_init_mm > 0):
        raise VisualisationError(f"--l-init-mm must be a positive length, got {args.l_init_mm}")
    outputs = Outputs(force=args.force)
    staged = None if args.html is None else outputs.file(args.html, flag="--html")
    device = load_device(args)
    setting = None if args.setting_mm is None else setting_from_display(device, args.setting_mm)
    with outputs:
        scene = build_scene(args, device, setting)
        if staged is not None:
            scene.write_html(staged)
            outputs.commit()
            if args.json:
                emit_json({"html": str(args.html), "file": str(args.file)})
            else:
                info(f"exodesign view: wrote {args.html}")
            return 0
    return serve_until_interrupted(scene, args.port, as_json=args.json)


def build_scene(args: argparse.Namespace, device: Any, setting: dict[str, float] | None) -> Any:
    """Read FILE, fit it, recommend (trials) and return the fit scene."""
    from exodesign.cor import fit_points, fit_trial
    from exodesign.exceptions import TrialError
    from exodesign.trial import TrialWarning, read_points_csv, read_trial_csv, sniff_csv_kind
    from exodesign.viz.scene_fit import fit_scene

    l_init = None if args.l_init_mm is None else args.l_init_mm * 1e-3
    notes: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TrialWarning)
        kind = sniff_csv_kind(args.file)
        if kind == "trial":
            trial = read_trial_csv(args.file, side=args.side, device=device, l_init=l_init)
            fit = fit_trial(trial, device, method=args.method, l_init=l_init)
            side = trial.side
            if setting is None and trial.setting is not None:
                setting = dict(trial.setting)
        else:
            if l_init is not None:
                raise TrialError("--l-init-mm applies to trial files, this is a points file",
                                 path=str(args.file))
            fit = fit_points(read_points_csv(args.file), method=args.method)
            side = args.side
    notes.extend(str(w.message) for w in caught if issubclass(w.category, TrialWarning))
    notes.extend(fit.warnings)
    for line in notes:
        info(f"exodesign view: warning: {line}")
    observable = bool(all(fit.observable))
    recommended = None
    if kind == "trial" and observable and not args.no_recommend:
        from exodesign.adjust import recommend

        cors: dict[str, Any] = {side: fit}
        recommended = recommend(device, cors, setting).setting
    elif kind == "trial" and not observable:
        notes.append("no recommendation: the COR is not fully observable")
    name = Path(args.file).name
    what = f"{side} arm" if side else "points"
    title = f"{name}: COR fit, {what}, {fit.n_points} points ({fit.method})"
    return fit_scene(device if side else None, side, fit.points, fit.centre, fit.radius,
                     setting=setting, recommended_setting=recommended, title=title, notes=notes)


def serve_until_interrupted(scene: Any, port: int | None, as_json: bool = False) -> int:
    """Serve ``scene`` on 127.0.0.1 until Ctrl-C; the URL (or ``{"url": ...}``) goes to stdout."""
    from exodesign.viz.server import LiveServer

    server = LiveServer(scene, port)
    if as_json:
        emit_json({"url": server.url})
        sys.stdout.flush()
    else:
        print(server.url, flush=True)
    info("exodesign view: serving on 127.0.0.1 only; press Ctrl-C to stop")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        info("exodesign view: stopped")
    finally:
        server.stop()
    return 0
