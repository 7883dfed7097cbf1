"""Benchmark: studies off the default geometry (width sliders tilted 20 degrees forward).

Run on demand:  python benchmarks/bench_general_study.py [--quick] [--out FILE]

1. Accommodation of the ANSUR II population (6,068 people, both shoulders) on the tilted
   device's notches: the exact vectorised notch search (``exodesign.redesign.notch_grid``)
   against a plain vectorised enumeration of the whole notch grid (every combination, every
   person, in chunks), same run, same answers checked.
2. ``run_study`` (accommodation, stops, redesign for 95 %) on the tilted device against the
   default device, same population, same run: the ratio is the speed target's measure.
   The iterative convex method inside it solves its cover programs by a working set: it is
   run again with the whole program at every step (the reference), same run, and both runs'
   designs are compared (the cheapest continuous design, the notch design chosen).
3. A device with a rotary adjustment axis (``tests/data/lucy_tilt``, right shoulder tilt in
   2.5 degree notches): accommodation by the rotary grid (``exodesign.redesign.rotary_grid``)
   against adjust's per-group notch search it replaced (same answers checked), and
   ``run_study`` on 300 right shoulders against the default device (the issue's case), and
   on all of ANSUR II (both shoulders; not with ``--quick``).
"""

from __future__ import annotations

import argparse
import io
import itertools
import math
import re
import tempfile
import time
from collections.abc import Callable
from contextlib import redirect_stdout
from pathlib import Path
from typing import TypeVar

import numpy as np
from environment import environment_lines

from exodesign import Device
from exodesign._resources import urdf_dir
from exodesign.population import ansur_population
from exodesign.redesign import Accommodator
from exodesign.redesign.accommodation import TIE
from exodesign.redesign.notches import notch_repair
from exodesign.redesign.optimise import ROUNDED, _peel_all
from exodesign.redesign.ranges import snap
from exodesign.redesign.stops import unbounded
from exodesign.redesign.study import run_study

TOL = 0.010   # m
TILT_DEG = 20.0


T = TypeVar("T")


def timed(fn: Callable[[], T]) -> tuple[T, float]:
    """``fn()`` and the seconds it took (one run: these are seconds-long calls)."""
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def tilted_device(folder: Path) -> Device:
    """The default device with both width sliders tilted ``TILT_DEG`` forward."""
    urdf = (urdf_dir() / "lucy_like.urdf").read_text()
    t = math.radians(TILT_DEG)
    for side, s in (("right", 1.0), ("left", -1.0)):
        urdf = re.sub(rf'(<joint name="width_{side}" type="prismatic">.*?<axis xyz=")[^"]*"',
                      rf'\g<1>{math.sin(t):.12f} 0 {s * math.cos(t):.12f}"', urdf, flags=re.S)
    (folder / "tilted.urdf").write_text(urdf)
    spec = (urdf_dir() / "lucy_like.toml").read_text()
    (folder / "tilted.toml").write_text(spec.replace("lucy_like.urdf", "tilted.urdf"))
    return Device.load(folder / "tilted.toml")


def plain_enumeration(acc: Accommodator) -> np.ndarray:
    """Every notch combination for every person (chunked): best worse-side misalignment."""
    kcf = acc.kcf
    values = [np.arange(lo, hi + 0.5 * st, st) for lo, hi, st in
              zip(kcf.lower, kcf.upper, kcf.step, strict=True)]
    grid = np.array(list(itertools.product(*values)))
    origins = kcf.origin(grid)                                       # (K, 2, 3)
    cor = np.nan_to_num(acc.subjects.cor)
    out = np.empty(acc.n)
    chunk = max(1, 2_000_000 // grid.shape[0])
    for start in range(0, acc.n, chunk):
        c = cor[start:start + chunk]                                 # (m, 2, 3)
        d = np.linalg.norm(origins[None] - c[:, None], axis=3)       # (m, K, 2)
        d = np.where(acc.present[start:start + chunk, None, :], d, -np.inf).max(axis=2)
        out[start:start + chunk] = d.min(axis=1)
    return out


def iterative_convex(acc: Accommodator, target: float, whole: bool
                     ) -> tuple[float, float, float, float]:
    """The redesign's iterative convex method by a working set or the whole programs.

    Returns the seconds, the cheapest continuous design's added travel (m), and the notch
    design chosen from the last ``ROUNDED``: its accommodation and added travel (m).
    """
    base = snap(acc.kcf, acc.ranges())
    now = acc.evaluate(base).accommodated
    cand = np.flatnonzero(~now & acc.evaluate(unbounded(acc, base)).accommodated)
    total = float(acc.weight.sum())
    need = target * total - float(acc.weight[now].sum()) - TIE * total
    w = np.ones(acc.kcf.n_axes)
    groups = np.arange(2 * acc.kcf.n_axes)
    t0 = time.perf_counter()
    designs = _peel_all(acc, base, cand, need, w, groups, None, lambda _f, _m: None, whole)
    rounded = [notch_repair(acc, base, r, target, w, groups) for r in designs[-ROUNDED:]]
    best = min(rounded, key=lambda r: (round(r.added_travel(base, w), 12), -acc.fraction(r)))
    seconds = time.perf_counter() - t0
    return seconds, designs[-1].added_travel(base), acc.fraction(best), best.added_travel(base)


def main(quick: bool) -> None:
    pop = ansur_population(n=1000, seed=1) if quick else ansur_population()
    with tempfile.TemporaryDirectory() as folder:
        dev = tilted_device(Path(folder))
        acc = Accommodator(dev, pop, TOL)
        print(f"== accommodation on the notches, tilted device: {acc.n} people ==")
        fast, t_fast = timed(acc.evaluate)
        plain, t_plain = timed(lambda: plain_enumeration(acc))
        n_grid = int(np.prod([a.n_notches for a in dev.axes]))
        print(f"exact vectorised notch search:      {t_fast * 1e3:8.1f} ms")
        print(f"plain enumeration ({n_grid} notches): {t_plain * 1e3:8.1f} ms")
        print(f"ratio plain / notch search:         {t_plain / t_fast:8.1f} x")
        print(f"max |difference|: {np.abs(fast.misalignment - plain).max() * 1e3:.2e} mm; "
              f"accommodated {fast.fraction:.4f}")
        print()
        print(f"== run_study for 95 %: {acc.n} people ==")
        ref, t_ref = timed(lambda: run_study(Device.default(), pop, TOL, 0.95))
        gen, t_gen = timed(lambda: run_study(dev, pop, TOL, 0.95))
        print(f"default device:  {t_ref:7.2f} s  (now {ref.current.fraction:.4f}, redesign "
              f"{ref.redesign.fraction:.4f}, {ref.design.method})")
        print(f"tilted sliders:  {t_gen:7.2f} s  (now {gen.current.fraction:.4f}, redesign "
              f"{gen.redesign.fraction:.4f}, {gen.design.method})")
        print(f"ratio tilted / default: {t_gen / t_ref:.1f} x")
        print("iterative convex method (95 %), working-set cover vs the whole program each step:")
        for label, whole in (("working set", False), ("whole", True)):
            sec, cont, frac, added = iterative_convex(acc, 0.95, whole)
            print(f"  {label:12s} {sec:6.2f} s  cheapest continuous design +{cont * 1e3:.4f} mm, "
                  f"on notches {frac:.4f} with +{added * 1e3:.1f} mm")
    print()
    rot = Device.load(Path(__file__).resolve().parents[1] / "tests" / "data" / "lucy_tilt.toml")
    sub = ansur_population(n=300 if quick else 1000, seed=2)
    acc_r = Accommodator(rot, sub, TOL)
    solver = acc_r._rotary
    assert solver is not None
    n = len(rot.axes)
    lo = np.broadcast_to(acc_r.kcf.lower, (acc_r.n, n))
    hi = np.broadcast_to(acc_r.kcf.upper, (acc_r.n, n))
    print(f"== rotary tilt: accommodation of {acc_r.n} people ==")
    cor, present = acc_r.subjects.cor, acc_r.present
    (fast_r, _), t_fast = timed(lambda: solver(cor, present, lo, hi))
    (slow_r, _), t_slow = timed(lambda: solver._by_groups(cor, present, lo, hi))
    print(f"rotary grid (vectorised):        {t_fast * 1e3:8.1f} ms")
    print(f"adjust's search per group:       {t_slow * 1e3:8.1f} ms")
    print(f"ratio group search / grid:       {t_slow / t_fast:8.1f} x; max |difference| "
          f"{np.abs(fast_r - slow_r).max() * 1e3:.2e} mm")
    right = ansur_population(n=300, seed=1).select_sides(("right",))
    _, t_ref = timed(lambda: run_study(Device.default(), right, TOL, 0.95))
    st, t_rot = timed(lambda: run_study(rot, right, TOL, 0.95))
    print(f"run_study, 300 right shoulders: default {t_ref:.2f} s, rotary {t_rot:.2f} s "
          f"({st.design.method}), ratio {t_rot / t_ref:.1f} x")
    if not quick:
        _, t_ref = timed(lambda: run_study(Device.default(), pop, TOL, 0.95))
        st, t_rot = timed(lambda: run_study(rot, pop, TOL, 0.95))
        print(f"run_study, all of ANSUR II ({pop.subjects.n} people): default {t_ref:.2f} s, "
              f"rotary {t_rot:.2f} s (redesign {st.redesign.fraction:.4f}), "
              f"ratio {t_rot / t_ref:.1f} x")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1,000 resampled people")
    parser.add_argument("--out", type=Path, default=None, help="also write the results here")
    args = parser.parse_args()
    buf = io.StringIO()
    with redirect_stdout(buf):
        main(quick=args.quick)
    print(buf.getvalue(), end="")
    if args.out is not None:
        text = ["# Studies off the default geometry (benchmarks/bench_general_study.py)", "",
                "Tilted width sliders against a plain enumeration and the default device, "
                "in the same run.", "", "```", buf.getvalue().rstrip("\n"), "```", "",
                *environment_lines()]
        args.out.write_text("\n".join(text) + "\n", encoding="utf-8")
