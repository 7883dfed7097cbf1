"""Motion-capture validation: the device's COR fit against a functional (SCoRE) centre.

What a lab does to validate the exoskeleton's COR estimate: film the trial with optical motion
capture, compute the shoulder's functional joint centre from an upper-arm marker cluster in a
thorax frame (SCoRE, Ehrig et al. 2006; per-marker spheres for comparison), register the
device's KCF in the capture from markers on the device's back frame, and compare the centre
with `exodesign fit`'s `cor_mm` in that KCF. Here the wearer is the digital mock-up: each
simulated trial (default protocol and sensor errors) is filmed with 0.5 mm marker noise and
skin motion of the arm markers, written to a C3D file with ezc3d and read back, so the file
path a lab uses is the one measured.

1. SCoRE on a synthetic cluster with a known centre (no skin, marker noise, skin motion).
2. The mock-up, both arms, for skin-motion amplitudes 0, 5 and 10 mm: errors against the
   simulator's truth of the device fit and of the mocap centres, and their difference (what
   a lab sees without a truth).

Run:
    python studies/mocap_validation.py            # 12 wearers x 2 arms x 3 skin levels, ~1 min
    python studies/mocap_validation.py --quick    # 2 wearers, one skin level (the test)

Writes mocap_validation.md into --out (default studies/results/). Deterministic.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from exodesign import Device
from exodesign.cor import fit_trial
from exodesign.files import write_text_atomic
from exodesign.mocap import functional_centre, read_markers, register_kcf, segment_frame
from exodesign.mocap.c3d import write_c3d
from exodesign.mocap.synthetic import (
    ARM_MARKERS,
    DEVICE_MARKERS_TORSO,
    DISTAL_MARKERS,
    mockup_capture,
    synthetic_capture,
)
from exodesign.simulate import simulate_trial

RESULTS = Path(__file__).resolve().parent / "results"
FRAME = ("SJN", "C7", "PX")      # thorax frame: origin sternal notch, x towards C7, xy via PX
ARM = tuple(ARM_MARKERS)
MARKER_SD_M = 0.5e-3
COR_RANGE_MM = 20.0              # misalignments drawn uniformly in a ±20 mm cube
METHODS = ("score", "sphere")


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def synthetic_rows(seed: int) -> list[tuple[str, float, float]]:
    """(case, error mm, reported SD mm) of SCoRE on the synthetic cluster."""
    out = []
    for case, kw in (("no noise", {}), ("0.5 mm marker noise", {"marker_sd": MARKER_SD_M}),
                     ("0.5 mm noise + 8 mm skin motion",
                      {"marker_sd": MARKER_SD_M, "skin": 8e-3})):
        errs, sds = [], []
        for k in range(10):
            data, centre = synthetic_capture(n_frames=400, seed=seed + k, **kw)
            res = functional_centre(data, ("O", "X", "Y"), tuple(DISTAL_MARKERS), "score")
            errs.append(np.linalg.norm(res.centre - centre) * 1e3)
            sds.append(np.sqrt(np.trace(res.covariance)) * 1e3)
        out.append((case, float(np.mean(errs)), float(np.mean(sds))))
    return out


def mockup_rows(device: Device, n_wearers: int, skins_mm: tuple[float, ...], seed: int,
                folder: Path) -> list[dict[str, object]]:
    rng = np.random.default_rng(seed)
    rows: list[dict[str, object]] = []
    for w in range(n_wearers):
        for side in ("right", "left"):
            cor = rng.uniform(-COR_RANGE_MM, COR_RANGE_MM, size=3) * 1e-3
            trial = simulate_trial(device, side, cor, seed=seed + 10 * w + (side == "left"),
                                   n_samples=600)
            fit = fit_trial(trial, device)
            for skin in skins_mm:
                cap = mockup_capture(device, trial, marker_sd=MARKER_SD_M, skin=skin * 1e-3,
                                     seed=seed + 100 * w + int(skin))
                path = write_c3d(folder / f"w{w}_{side}_{skin:g}.c3d", cap)
                data = read_markers(path)
                frame = segment_frame(*(data.points[:, data.labels.index(m)] for m in FRAME))
                reg = register_kcf(device, side, DEVICE_MARKERS_TORSO,
                                   data.select(list(DEVICE_MARKERS_TORSO)), frame,
                                   trial.setting)
                row: dict[str, object] = {"side": side, "skin": skin,
                                          "fit": np.linalg.norm(fit.centre - cor) * 1e3,
                                          "reg": reg.rms_marker_mm}
                for method in METHODS:
                    res = functional_centre(data, FRAME, ARM, method)
                    c = reg.to_kcf(res.centre)
                    row[method] = np.linalg.norm(c - cor) * 1e3
                    row[f"{method}_vs_fit"] = np.linalg.norm(c - fit.centre) * 1e3
                    row[f"{method}_sd"] = np.sqrt(np.trace(res.covariance)) * 1e3
                rows.append(row)
    return rows


def _ms(values: list[float]) -> str:
    a = np.asarray(values, dtype=float)
    return f"{a.mean():.2f} ± {a.std(ddof=1) if a.size > 1 else 0.0:.2f}"


def report(synth: list[tuple[str, float, float]], rows: list[dict[str, object]],
           n_wearers: int, skins: tuple[float, ...], quick: bool) -> str:
    lines = [
        "# Motion-capture validation of the device's COR fit",
        "",
        f"`python studies/mocap_validation.py{' --quick' if quick else ''}`: deterministic "
        f"(seeded). Errors are 3D distances in mm, mean ± SD.",
        "",
        "## 1. SCoRE on a synthetic cluster with a known centre",
        "",
        "Four distal markers 12-24 cm from the centre rotate ±30-40° about three axes while "
        "the proximal frame sways 5° and 20 mm in the lab; 400 frames, 10 seeds. 'reported SD' "
        "is the root trace of the block-jackknife covariance.",
        "",
        "| case | error of SCoRE (mm) | reported SD (mm) |",
        "|---|---|---|",
    ]
    lines += [f"| {case} | {err:.4f} | {sd:.4f} |" for case, err, sd in synth]
    lines += [
        "",
        "## 2. The digital mock-up: device fit and mocap centre in one frame (the KCF)",
        "",
        f"{n_wearers} wearers × 2 arms, misalignment uniform in ±{COR_RANGE_MM:g} mm per "
        f"axis; default protocol and sensor errors (600 samples at 100 Hz). Capture: thorax "
        f"frame {','.join(FRAME)}, four upper-arm markers, four device markers, "
        f"{MARKER_SD_M * 1e3:g} mm marker noise, through a C3D file (ezc3d). 'skin' is the "
        f"peak skin-motion amplitude of the arm markers. 'vs fit' is what a lab sees: the "
        f"distance between the mocap centre and `fit`'s `cor_mm`.",
        "",
        "| skin (mm) | device fit vs truth | SCoRE vs truth | SCoRE vs fit | SCoRE reported SD "
        "| sphere vs truth | sphere vs fit | registration RMS |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for skin in skins:
        sel = [r for r in rows if r["skin"] == skin]

        def col(key: str, sel: list[dict[str, object]] = sel) -> list[float]:
            return [float(r[key]) for r in sel]

        lines.append(f"| {skin:g} | {_ms(col('fit'))} | {_ms(col('score'))} | "
                     f"{_ms(col('score_vs_fit'))} | {_ms(col('score_sd'))} | "
                     f"{_ms(col('sphere'))} | {_ms(col('sphere_vs_fit'))} | "
                     f"{_ms(col('reg'))} |")
    def mean(key: str, skin: float) -> float:
        return float(np.mean([float(r[key]) for r in rows if r["skin"] == skin]))

    lo, hi = min(skins), max(skins)
    lines += [
        "",
        f"Reading: at {lo:g} mm skin motion SCoRE lies {mean('score_vs_fit', lo):.2f} mm from "
        f"the device fit on average (device fit vs truth {mean('fit', lo):.2f} mm); at "
        f"{hi:g} mm it is {mean('score', hi):.2f} mm from the truth while its jackknife SD "
        f"says {mean('score_sd', hi):.2f} mm: skin motion follows the arm's motion, so every "
        f"block of frames shares its bias and the SD does not cover it. A mocap-vs-device "
        f"difference of that size is the mocap's error, not the device's. The per-marker "
        f"spheres ({mean('sphere', hi):.2f} mm at {hi:g} mm) fare "
        f"{'better' if mean('sphere', hi) < mean('score', hi) else 'worse'} than SCoRE under "
        f"this skin model (each marker slides in proportion to a random mix of the arm's "
        f"angles; a simple model of ours, not a measured soft-tissue artefact).",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 wearers, one skin level (the test)")
    ap.add_argument("--out", type=Path, default=RESULTS, help="output folder")
    ap.add_argument("--seed", type=int, default=2026)
    args = ap.parse_args(argv)
    n_wearers = 2 if args.quick else 12
    skins = (5.0,) if args.quick else (0.0, 5.0, 10.0)
    t0 = time.perf_counter()
    device = Device.default()
    args.out.mkdir(parents=True, exist_ok=True)
    synth = synthetic_rows(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        rows = mockup_rows(device, n_wearers, skins, args.seed, Path(tmp))
    write_text_atomic(args.out / "mocap_validation.md",
                      report(synth, rows, n_wearers, skins, args.quick))
    log(f"done in {time.perf_counter() - t0:.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
