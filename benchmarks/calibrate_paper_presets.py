"""Calibrate the ``paper-2d`` / ``paper-3d`` error presets against the seed paper's mock-ups.

Target (Ott et al. 2025, Sect. 5): the paper's pipeline — a Kasa circle (2D) or sphere (3D)
fit of the raw contact points — gave 0.84 ± 0.24 mm over the 2D grid (77 presets × 3
repetitions; 0.40 ± 0.04 mm at the [0, 0] preset) and 7.97 ± 1.30 mm over the 3D grid (98
presets). The issue asks for the mean within ±20 %.

Method. The sensor and mechanism magnitudes are set from physical reasoning (see
``exodesign/simulate/presets.py``) and shared between the mock-ups where the hardware is
shared; the one quantity the paper does not state, the angular range the fit covered ("a small
angular range", Sect. 4.2), is then scanned and the half-angle whose Kasa mean is closest to
the paper's is taken (``PAPER_MOCKUPS`` in ``exodesign/simulate/protocols.py``). A
one-at-a-time sensitivity table shows what each source contributes, and the final section runs
the committed presets and motions on the full grids.

Run: ``python benchmarks/calibrate_paper_presets.py [--out FILE]`` (about a minute); the output
is committed as ``benchmarks/results/paper_presets.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from exodesign import Device
from exodesign.cor.paper_pipeline import paper_pipeline
from exodesign.simulate import (
    ERROR_PRESETS,
    ErrorModel,
    grid_runs,
    paper_grid_2d,
    paper_grid_3d,
    simulate_trial,
)
from exodesign.simulate.protocols import PAPER_MOCKUPS, Protocol

DEVICE = Device.default()
PAPER = {"paper-2d": (0.84, 0.24, 0.40, 0.04), "paper-3d": (7.97, 1.30, None, None)}
GRIDS = {"paper-2d": (paper_grid_2d, 3, 0), "paper-3d": (paper_grid_3d, 1, 10_000)}
SCAN = {"paper-2d": np.arange(12.5, 17.51, 0.5), "paper-3d": np.arange(7.0, 9.01, 0.1)}
N_ZERO = 30
ZERO_SEED = 50_000


NOTES = [
    "### Reading the result", "",
    "- Both means are reproduced (the issue's target). The 3D error is Kasa's known small-range "
    "bias: over a cap of 7.9° the algebraic fit pulls the centre towards the points by several "
    "mm per 0.1 mm of slide noise (section 3: slide noise ×2 gives 26 mm), the same on every "
    "preset, hence the paper's small SD; play and backlash add the growth with the preset's "
    "size that the paper reports.",
    "- 2D: the zero preset's mean (0.41 mm over 30 seeds) is the slide noise alone (section 3: "
    "without slide noise it is 0), as the paper says (\"only mechanical play ... and sensor "
    "inaccuracies\"); the growth with the preset's size is the rack backlash, the paper's "
    "first-named cause. NOT reproduced: the SD (0.74 vs 0.24 mm) and the zero preset's "
    "repeatability (SD 0.29 over 30 seeds vs the paper's 0.04 over 3). The tail comes from "
    "the presets along X (the link at zero angle): over a ±14.5° arc about X their slide moves "
    "only |x|(1 − cos 14.5°) = 3 % of |x|, comparable to the 0.1 mm backlash, so the slide "
    "reading hardly moves and Kasa sees a circle about the KCF origin (error ≈ |x|). A small "
    "zero-preset SD needs a repeatable error at zero misalignment, which none of the "
    "simulator's sources produces there (offsets, play and l_init errors rotate or rescale a "
    "circle about the origin); the paper's 0.40 ± 0.04 suggests a deterministic part, e.g. "
    "in the reference measurement of the preset, which is not modelled.", ""]


def kasa_error_mm(dim: str, trial, cor: np.ndarray) -> float:
    """The paper's pipeline: Kasa on the raw contact points; 2D error in the plane of motion."""
    return paper_pipeline(DEVICE, trial, cor, planar=dim == "paper-2d").error * 1e3


def run_grid(dim: str, model: ErrorModel, proto: Protocol) -> dict[str, np.ndarray]:
    """Kasa errors (mm) over the paper's grid, the preset sizes, and extra zero-preset trials."""
    make, reps, base = GRIDS[dim]
    errs, size, zero_grid, preset = [], [], [], []
    for run in grid_runs(make(), reps, base_seed=base):
        preset.append(tuple((np.round(run.cor_kcf * 1e3, 6) + 0.0).tolist()))
        t = simulate_trial(DEVICE, "right", run.cor_kcf, protocol=proto, errors=model,
                           seed=run.seed)
        errs.append(kasa_error_mm(dim, t, run.cor_kcf))
        size.append(float(np.linalg.norm(run.cor_kcf) * 1e3))
        if not np.any(run.cor_kcf):
            zero_grid.append(errs[-1])
    zero = [kasa_error_mm(dim, simulate_trial(DEVICE, "right", np.zeros(3), protocol=proto,
                                              errors=model, seed=ZERO_SEED + k), np.zeros(3))
            for k in range(N_ZERO)]
    return {"e": np.array(errs), "size": np.array(size), "zero_grid": np.array(zero_grid),
            "zero": np.array(zero), "preset": np.array(preset)}


def stats_row(label: str, r: dict[str, np.ndarray]) -> str:
    e, z, zg = r["e"], r["zero"], r["zero_grid"]
    return (f"| {label} | {e.mean():.3f} ± {e.std(ddof=1):.3f} | {np.median(e):.3f} | "
            f"{np.percentile(e, 90):.3f} | {e.max():.3f} | {zg.mean():.3f} ± "
            f"{zg.std(ddof=1) if zg.size > 1 else 0.0:.3f} | {z.mean():.3f} ± "
            f"{z.std(ddof=1):.3f} |")


HEADER = ["| {} | Kasa mean ± SD | median | 90th pct | max | zero preset (grid) | "
          f"zero preset ({N_ZERO} seeds) |", "|---|---|---|---|---|---|---|"]


def scaled(model: ErrorModel, kind: str, factor: float) -> ErrorModel:
    """The model with every magnitude of the sources of ``kind`` multiplied by ``factor``."""
    out = []
    for s in model.sources:
        if s.kind == kind:
            fields = {f.name: getattr(s, f.name) * factor for f in dataclasses.fields(s)
                      if isinstance(getattr(s, f.name), float)}
            s = dataclasses.replace(s, **fields)
        out.append(s)
    return ErrorModel(f"{model.name}×{factor:g} {kind}", tuple(out))


def section(title: str, fn: Callable[[], list[str]]) -> list[str]:
    t0 = time.perf_counter()
    lines = fn()
    print(f"{title}: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return lines


def scan(dim: str) -> tuple[list[str], float]:
    model = ERROR_PRESETS[dim]
    committed = PAPER_MOCKUPS[dim]
    target = PAPER[dim][0]
    lines = [f"### {dim}: Kasa error versus the half-angle of the motion", "",
             *[h.format("half-angle") for h in HEADER]]
    best, best_gap = float("nan"), np.inf
    for half in SCAN[dim]:
        proto = dataclasses.replace(committed, half_angle_deg=float(round(half, 2)))
        r = run_grid(dim, model, proto)
        lines.append(stats_row(f"{half:.1f}°", r))
        gap = abs(r["e"].mean() - target)
        if gap < best_gap:
            best, best_gap = float(round(half, 2)), gap
        print(lines[-1], file=sys.stderr)
    lines += ["", f"Closest to the paper's mean {target} mm: half-angle **{best:g}°**; "
              f"committed in `PAPER_MOCKUPS[{dim!r}]`: {committed.half_angle_deg:g}°.", ""]
    return lines, best


def sensitivity(dim: str) -> list[str]:
    model = ERROR_PRESETS[dim]
    proto = PAPER_MOCKUPS[dim]
    lines = [f"### {dim}: one source at a time (half-angle {proto.half_angle_deg:g}°)", "",
             *[h.format("error model") for h in HEADER]]
    lines.append(stats_row("committed", run_grid(dim, model, proto)))
    for s in model.sources:
        for factor in (0.0, 2.0):
            label = f"{s.kind} ×{factor:g}"
            lines.append(stats_row(label, run_grid(dim, scaled(model, s.kind, factor), proto)))
            print(lines[-1], file=sys.stderr)
    return [*lines, ""]


def final(dim: str) -> list[str]:
    model = ERROR_PRESETS[dim]
    proto = PAPER_MOCKUPS[dim]
    r = run_grid(dim, model, proto)
    mean, sd, zmean, zsd = PAPER[dim]
    e = r["e"]
    ok = abs(e.mean() / mean - 1.0) <= 0.2
    edges = [0, 5, 10, 20, 40]
    bins = []
    for lo, hi in itertools.pairwise(edges):
        m = (r["size"] >= lo) & (r["size"] < hi)
        if m.any():
            bins.append(f"{lo}–{hi} mm: {e[m].mean():.2f} (n = {int(m.sum())})")
    params = "; ".join(f"{p['kind']} " + ", ".join(f"{k} {v:g}" for k, v in p.items()
                                                  if k != "kind") for p in model.params())
    lines = [f"### {dim}", "",
             f"- error model: {params}",
             f"- motion: `{type(proto).__name__}` {proto.params()}, 1000 samples, right arm",
             f"- Kasa mean {e.mean():.3f} mm vs the paper's {mean} mm: ratio "
             f"{e.mean() / mean:.3f} → **{'within' if ok else 'OUTSIDE'} ±20 %**",
             f"- SD {e.std(ddof=1):.3f} mm vs the paper's {sd} mm (ratio "
             f"{e.std(ddof=1) / sd:.2f}); median {np.median(e):.3f} mm",
             "- mean error by preset size |c|: " + "; ".join(bins)]
    presets, inverse = np.unique(r["preset"], axis=0, return_inverse=True)
    per = np.array([e[inverse.reshape(-1) == k].mean() for k in range(len(presets))])
    worst = np.argsort(per)[::-1][:6]
    lines.append("- worst presets (mean over repetitions): " + "; ".join(
        f"[{', '.join(f'{v:g}' for v in presets[k])}] mm: {per[k]:.2f}" for k in worst))
    if zmean is not None:
        zg = r["zero_grid"]
        lines.append(f"- zero preset: {zg.mean():.3f} ± {zg.std(ddof=1):.3f} mm over the "
                     f"grid's {zg.size} repetitions, {r['zero'].mean():.3f} ± "
                     f"{r['zero'].std(ddof=1):.3f} mm over {N_ZERO} more seeds; the paper: "
                     f"{zmean} ± {zsd} mm")
    else:
        lines.append(f"- zero preset (not reported by the paper): {r['zero'].mean():.3f} ± "
                     f"{r['zero'].std(ddof=1):.3f} mm over {N_ZERO} seeds")
    return [*lines, ""]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).parent / "results" / "paper_presets.md")
    args = ap.parse_args()
    t0 = time.perf_counter()
    lines = ["# Calibration of the paper-2d / paper-3d presets "
             "(benchmarks/calibrate_paper_presets.py)", "",
             "Errors in mm of a Kasa fit of the raw contact points (the paper's pipeline; 2D: a "
             "circle in the points' plane, error in that plane). Grids: 2D 77 presets × 3 "
             "repetitions (seeds 0–230), 3D 98 presets × 1 (seeds 10000–10097); the zero preset "
             f"also over {N_ZERO} extra seeds ({ZERO_SEED}–{ZERO_SEED + N_ZERO - 1}).", "",
             "## 1. Final check of the committed presets and motions", ""]
    for dim in ("paper-2d", "paper-3d"):
        lines += section(f"final {dim}", lambda dim=dim: final(dim))
    lines += NOTES
    lines += ["## 2. Scan of the angular range (the calibrated quantity)", ""]
    for dim in ("paper-2d", "paper-3d"):
        lines += section(f"scan {dim}", lambda dim=dim: scan(dim)[0])
    lines += ["## 3. Sensitivity: each source switched off (×0) or doubled (×2)", ""]
    for dim in ("paper-2d", "paper-3d"):
        lines += section(f"sensitivity {dim}", lambda dim=dim: sensitivity(dim))
    lines.append(f"Total {time.perf_counter() - t0:.0f} s.")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
