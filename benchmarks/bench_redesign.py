"""Benchmark: accommodation and redesign, each against what a user would pick instead.

Run on demand:  python benchmarks/bench_redesign.py [--quick] [--out FILE]

1. Accommodation of 100,000 shoulders (50,000 resampled ANSUR II people, both sides): the
   exact vectorised evaluation against what a cvxpy user would write, one *parametrised* SOCP
   built once and re-solved per person (continuous axes, the same answer; timed on a subset and
   extrapolated, as said in the output), same run.
2. Redesign for 95 % of the ANSUR population (6,068 people): the exact notch-lattice MILP
   against a greedy notch-by-notch search using the *same* fast exact evaluator (like for like:
   both get the package's evaluator), with the added travel each reaches.
3. The continuous-axis and scattered variants, with whether the answer is proven optimal
   (``optimal``): continuous axes are solved by a heuristic (a lattice MILP, then a convex
   refinement), not exactly.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import time
from contextlib import redirect_stdout
from pathlib import Path

import cvxpy as cp
import numpy as np
from environment import environment_lines

from exodesign import Device
from exodesign.population import ansur_population
from exodesign.redesign import Accommodator, AffineKcf, Ranges
from exodesign.redesign.explore import growth_curves, pareto_front
from exodesign.redesign.optimise import optimise_ranges
from exodesign.redesign.stops import bound_stops, mirrored_bounds

TOL = 0.010   # m


def best_of(fn, repeat: int = 5) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


class CachedSocp:
    """The per-person problem a cvxpy user would cache: built once per pattern of sides,
    the person's CORs and the ranges as parameters, re-solved per person (continuous)."""

    def __init__(self, kcf: AffineKcf) -> None:
        self.kcf = kcf
        self.problems: dict[tuple[bool, bool], tuple[cp.Problem, dict[str, object]]] = {}

    def _problem(self, present: tuple[bool, bool]) -> tuple[cp.Problem, dict[str, object]]:
        if present not in self.problems:
            n = self.kcf.n_axes
            q, t = cp.Variable(n), cp.Variable()
            lo, hi = cp.Parameter(n), cp.Parameter(n)
            h = {s: cp.Parameter(3) for s in range(2) if present[s]}
            cons = [q >= lo, q <= hi]
            cons += [cp.norm(self.kcf.origin0[s] + self.kcf.jacobian[s] @ q - h[s]) <= t
                     for s in h]
            self.problems[present] = (cp.Problem(cp.Minimize(t), cons),
                                      {"lo": lo, "hi": hi, "h": h, "t": t})
        return self.problems[present]

    def misalignment(self, cor: np.ndarray, present: np.ndarray, r: Ranges) -> np.ndarray:
        out = np.empty(cor.shape[0])
        for i in range(cor.shape[0]):
            prob, p = self._problem((bool(present[i, 0]), bool(present[i, 1])))
            p["lo"].value, p["hi"].value = r.lower, r.upper  # type: ignore[attr-defined]
            for s, par in p["h"].items():  # type: ignore[attr-defined]
                par.value = cor[i, s]
            prob.solve(solver=cp.CLARABEL)
            out[i] = p["t"].value  # type: ignore[attr-defined]
        return out


def greedy(acc: Accommodator, target: float) -> tuple[Ranges, int]:
    """Grow the bound group (a bound, or a right/left pair) that accommodates most per mm,
    one notch at a time (two when no single notch helps), until the target.

    Returns the ranges and the number of accommodation evaluations it needed.
    """
    r = acc.ranges()
    groups = mirrored_bounds(acc.kcf)
    evals = 1
    frac = acc.fraction(r)
    while frac < target:
        best = (0.0, r)
        for notches in (1, 2):
            for g in groups:
                e = np.zeros((2, acc.kcf.n_axes))
                for j, side in g.members:
                    e[side, j] = notches * acc.kcf.step[j]
                trial = r.extended(e[0], e[1])
                gain = (acc.fraction(trial) - frac) / e.sum()
                evals += 1
                if gain > best[0]:
                    best = (gain, trial)
            if best[0] > 0:
                break
        if best[0] <= 0:
            raise RuntimeError("greedy search is stuck")
        r = best[1]
        frac = acc.fraction(r)
    return r, evals


def main(quick: bool) -> None:
    device = Device.default()
    kcf = AffineKcf.from_device(device)
    print("== accommodation: 100,000 shoulders (50,000 people, bilateral) ==")
    big = ansur_population(n=50_000, seed=1, scatter_mm=5.0)
    acc = Accommodator(kcf, big, TOL)
    kc = dataclasses.replace(kcf, axes=tuple(dataclasses.replace(a, step=0.0)
                                             for a in kcf.axes))
    accc = Accommodator(kc, big, TOL)
    t_build = best_of(lambda: Accommodator(kcf, big, TOL), 3)
    t_step = best_of(lambda: acc.evaluate())
    t_cont = best_of(lambda: accc.evaluate())
    sub = 60 if quick else 300
    cached = CachedSocp(kc)
    cached.misalignment(accc.subjects.cor[:2], accc.present[:2], accc.ranges())  # compile once
    t0 = time.perf_counter()
    naive = cached.misalignment(accc.subjects.cor[:sub], accc.present[:sub], accc.ranges())
    t_naive_sub = time.perf_counter() - t0
    t_naive = t_naive_sub / sub * accc.n
    agree = float(np.abs(naive - accc.evaluate().misalignment[:sub]).max())
    print(f"set-up (targets from 100,000 CORs):     {t_build * 1e3:8.1f} ms")
    print(f"exact, notched (default device):        {t_step * 1e3:8.1f} ms")
    print(f"exact, continuous axes:                 {t_cont * 1e3:8.1f} ms")
    print(f"cached parametrised cvxpy loop, continuous: {t_naive_sub:.2f} s for {sub} people -> "
          f"{t_naive:.0f} s extrapolated to {accc.n}")
    print(f"ratio cvxpy loop / exact (continuous):  {t_naive / t_cont:8.0f} x")
    print(f"max |cvxpy - exact| on the subset:      {agree * 1e3:.2e} mm")
    print(f"accommodated at 10 mm (5 mm scatter):   {acc.evaluate().fraction:.4f}")

    print("\n== redesign: ANSUR II population (6,068 people) for 95 % ==")
    pop = ansur_population()
    acc = Accommodator(device, pop, TOL)
    res: dict[str, object] = {}
    t_milp = best_of(lambda: res.setdefault("d", optimise_ranges(acc, 0.95)), 1 if quick else 3)
    d = optimise_ranges(acc, 0.95)
    print(f"default device now: {acc.fraction():.4f} accommodated")
    print(f"MILP: {t_milp:.2f} s, adds {d.added_travel * 1e3:g} mm, reaches {d.fraction:.4f},"
          f" proven optimal: {d.optimal} (lower bound {d.lower_bound * 1e3:g} mm)")
    print(f"   ranges (mm): {d.ranges.to_mm()}")
    t_greedy = best_of(lambda: greedy(acc, 0.95), 1 if quick else 3)
    g, evals = greedy(acc, 0.95)
    print(f"greedy, same fast evaluator: {t_greedy:.2f} s, {evals} evaluations, adds "
          f"{g.added_travel(acc.ranges()) * 1e3:g} mm, reaches {acc.fraction(g):.4f}")
    print(f"ratio MILP / greedy time:               {t_milp / t_greedy:8.1f} x  (the MILP also "
          f"proves the least travel; the greedy does not)")

    t0 = time.perf_counter()
    dc = optimise_ranges(Accommodator(kc, pop, TOL), 0.95)
    t_c = time.perf_counter() - t0
    print(f"continuous-axis variant ({dc.method}): {t_c:.1f} s, adds "
          f"{dc.added_travel * 1e3:.2f} mm, reaches {dc.fraction:.4f}, proven optimal "
          f"{dc.optimal} (heuristic)")
    noisy = Accommodator(device, ansur_population(scatter_mm=5.0, seed=3), TOL)
    t0 = time.perf_counter()
    dn = optimise_ranges(noisy, 0.90, time_limit=120)
    t_n = time.perf_counter() - t0
    print(f"with 5 mm per-shoulder scatter, for 90 %: {t_n:.1f} s, adds "
          f"{dn.added_travel * 1e3:g} mm, reaches {dn.fraction:.4f}, optimal {dn.optimal}")
    ds = optimise_ranges(acc, 0.95, symmetric=True)
    print(f"symmetric design: adds {ds.added_travel * 1e3:g} mm, {ds.ranges.to_mm()}")

    print("\n== exploration (ANSUR) ==")
    t = best_of(lambda: bound_stops(acc), 3)
    print(f"per-bound stops:   {t * 1e3:.0f} ms")
    t = best_of(lambda: growth_curves(acc), 3)
    print(f"growth curves:     {t * 1e3:.0f} ms")
    if not quick:
        t0 = time.perf_counter()
        front = pareto_front(acc)
        print(f"Pareto front:      {time.perf_counter() - t0:.1f} s, {len(front.designs)} designs")
        for x in front.designs:
            print(f"   +{x.added_travel * 1e3:5.0f} mm -> {x.fraction:.4f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller subsets, no Pareto front")
    parser.add_argument("--out", type=Path, default=None, help="also write the results here")
    args = parser.parse_args()
    buf = io.StringIO()
    with redirect_stdout(buf):
        main(quick=args.quick)
    print(buf.getvalue(), end="")
    if args.out is not None:
        text = ["# Redesign benchmark (benchmarks/bench_redesign.py)", "",
                "Each figure against what a user would pick instead, in the same run.", "",
                "```", buf.getvalue().rstrip("\n"), "```", "", *environment_lines()]
        args.out.write_text("\n".join(text) + "\n", encoding="utf-8")
