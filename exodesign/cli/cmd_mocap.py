"""``exodesign mocap FILE``: a functional joint centre from motion capture (TRC or C3D).

``--frame O,X,Y`` names the proximal frame's markers (origin O, x towards X, xy-plane through
Y), ``--markers`` the distal markers; ``--method score|sara|sphere`` (SCoRE by default).
With ``--device-markers FILE --side S`` the device's KCF is registered in the capture from
markers on the device (a CSV ``marker, x_mm, y_mm, z_mm`` in the torso frame) and the centre
is also given in that KCF (``centre_kcf_mm``), comparable with ``exodesign fit``'s ``cor_mm``.
"""

from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from exodesign.cli._common import (
    CommandLineError,
    add_device_flag,
    add_json_flag,
    emit_json,
    load_device,
    setting_display,
    setting_from_display,
)
from exodesign.cli._guards import warn
from exodesign.exceptions import MocapError


def _names(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",")]
    if not names or any(not n for n in names):
        raise argparse.ArgumentTypeError(f"expected comma-separated marker names, got {text!r}")
    return names


def register(sub: Any) -> None:
    """Add the ``mocap`` subcommand."""
    p = sub.add_parser("mocap", help="functional joint centre from motion capture (TRC, C3D)")
    p.add_argument("file", type=Path, metavar="FILE", help=".trc or .c3d marker file")
    p.add_argument("--frame", type=_names, required=True, metavar="O,X,Y",
                   help="proximal frame markers: origin O, x-axis towards X, xy-plane through Y")
    p.add_argument("--markers", type=_names, required=True, metavar="M1,M2,...",
                   help="distal markers (>= 3 for score/sara, >= 1 for sphere)")
    p.add_argument("--method", choices=("score", "sara", "sphere"), default="score",
                   help="SCoRE (default), SARA (hinge axis) or per-marker spheres")
    p.add_argument("--device-markers", type=Path, default=None, metavar="CSV",
                   help="markers on the device: CSV marker,x_mm,y_mm,z_mm in the torso frame; "
                   "adds the centre in the --side KCF")
    p.add_argument("--side", choices=("right", "left"), default=None,
                   help="the arm whose KCF --device-markers registers")
    p.add_argument("--setting-mm", type=setting_display, default=None, metavar="NAME=V,...",
                   help="the device's setting during the capture (default: centred)")
    add_device_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def read_device_markers(path: Path) -> dict[str, np.ndarray]:
    """Marker name → (3,) m in the torso frame, from a CSV ``marker, x_mm, y_mm, z_mm``.

    Raises:
        MocapError: unreadable file, a missing column, a bad number (names the line).
    """
    from exodesign.limits import check_length_mm
    from exodesign.reading import MAX_DOCUMENT_BYTES, read_input_text

    try:
        lines = read_input_text(path, max_bytes=MAX_DOCUMENT_BYTES).split("\n")
    except (OSError, UnicodeDecodeError) as exc:
        raise MocapError(f"{path}: cannot read the device markers ({exc})") from None
    rows = [(n, ln) for n, ln in enumerate(lines, start=1)
            if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise MocapError(f"{path}: empty file (expected marker,x_mm,y_mm,z_mm)")
    header = [h.strip().lower() for h in rows[0][1].split(",")]
    want = ("marker", "x_mm", "y_mm", "z_mm")
    missing = [c for c in want if c not in header]
    if missing:
        raise MocapError(f"{path}: row {rows[0][0]}: header lacks {', '.join(missing)}")
    idx = [header.index(c) for c in want]
    out: dict[str, np.ndarray] = {}
    for n, line in rows[1:]:
        f = [c.strip() for c in line.split(",")]
        if len(f) != len(header):
            raise MocapError(f"{path}: row {n}: {len(f)} fields, the header has {len(header)}")
        name = f[idx[0]]
        try:
            xyz = [float(f[i]) for i in idx[1:]]
        except ValueError:
            raise MocapError(f"{path}: row {n}: a coordinate is not a number") from None
        if not all(math.isfinite(v) for v in xyz) or not name or name in out:
            raise MocapError(f"{path}: row {n}: marker {name!r} is empty, repeated or not "
                             f"finite")
        try:
            for axis, v in zip(("x_mm", "y_mm", "z_mm"), xyz, strict=True):
                check_length_mm(v, axis)
        except ValueError as exc:
            raise MocapError(f"{path}: row {n}: marker {name!r}: {exc}") from None
        out[name] = np.array(xyz) * 1e-3
    if len(out) < 3:
        raise MocapError(f"{path}: {len(out)} device markers; registration needs at least 3")
    return out


def run(args: argparse.Namespace) -> int:
    """Compute the joint centre and print it (text, or one JSON object with ``--json``)."""
    from exodesign.mocap import functional_centre, read_markers, register_kcf, segment_frame
    from exodesign.mocap.analysis import complete_frames
    from exodesign.mocap.trc import MocapWarning

    if len(args.frame) != 3:
        raise CommandLineError(f"mocap: --frame needs three markers O,X,Y, got "
                               f"{len(args.frame)}")
    if args.device_markers is not None and args.side is None:
        raise CommandLineError("mocap: --device-markers needs --side right|left")
    if args.side is not None and args.device_markers is None:
        raise CommandLineError("mocap: --side goes with --device-markers")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MocapWarning)
        data = read_markers(args.file)
    result = functional_centre(data, args.frame, args.markers, args.method)
    out = result.to_json()
    out["frame"] = {"origin": args.frame[0], "x": args.frame[1], "xy": args.frame[2]}
    out["warnings"] = [str(w.message) for w in caught] + list(out["warnings"])
    if args.device_markers is not None:
        device = load_device(args)
        setting = None if args.setting_mm is None else setting_from_display(device,
                                                                            args.setting_mm)
        markers = read_device_markers(args.device_markers)
        names = list(args.frame) + list(markers)
        keep, _ = complete_frames(data, names)
        pts = data.points[keep]
        frame = segment_frame(*[pts[:, data.labels.index(m)] for m in args.frame])
        try:
            reg = register_kcf(device, args.side, markers,
                               pts[:, [data.labels.index(m) for m in markers]], frame, setting)
        except MocapError as exc:
            raise MocapError(f"{args.device_markers}: {exc}") from None
        kcf = reg.to_kcf(result.centre)
        cov = reg.rotation.T @ result.covariance @ reg.rotation
        out["side"] = args.side
        out["centre_kcf_mm"] = [round(float(v) * 1e3, 6) + 0.0 for v in kcf]
        out["centre_kcf_cov_mm2"] = [[round(float(v) * 1e6, 9) + 0.0 for v in row]
                                     for row in cov]
        out["registration_rms_mm"] = round(reg.rms_marker_mm, 6)
        out["registration_spread_mm"] = round(reg.spread_mm, 6)
    if args.json:
        emit_json(out)
        return 0
    c = ", ".join(f"{v:.2f}" for v in out["centre_mm"])
    sd = ", ".join(f"{v:.2f}" for v in out["centre_sd_mm"])
    lines = [f"centre [{c}] mm (SD [{sd}] mm) in the frame {','.join(args.frame)}, "
             f"{out['n_frames']} frames, method {args.method}"]
    if "centre_kcf_mm" in out:
        k = ", ".join(f"{v:.2f}" for v in out["centre_kcf_mm"])
        lines.append(f"in the {args.side} KCF: [{k}] mm (registration RMS "
                     f"{out['registration_rms_mm']:.2f} mm)")
    print("\n".join(lines))
    for w in out["warnings"]:
        warn(w)
    return 0
