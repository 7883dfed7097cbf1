"""Adjustment benchmarks, like for like: one recommendation, and the batch API on 10,000 shoulders.

Run on demand: ``python benchmarks/bench_adjust.py [--n 10000] [--subset 200] [--out FILE]``.
Every figure is measured in the same run as its baseline, and each ratio compares two ways of
computing *the same answer*:

* one bilateral recommendation, **stepped** (on-body plan and full plan, on the notches):
  ``recommend()`` against the full notch product in numpy for the same two plans;
* one bilateral recommendation, **continuous** (the same two plans): ``recommend(stepped=False)``
  against what a cvxpy user would write: one *parametrised* problem per plan, built once and
  re-solved per person with new COR parameters (Clarabel);
* many shoulders, **stepped** (full plan): ``recommend_batch`` against a per-shoulder loop over
  the full notch product;
* many shoulders, **continuous** (full plan): ``recommend_batch(stepped=False)`` against a
  per-shoulder loop re-solving the cached parametrised cvxpy problem.

The per-shoulder loops are timed on ``--subset`` shoulders and extrapolated (said so in the
output); their answers are compared with the package's on the same shoulders.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import cvxpy as cp
import numpy as np
from environment import environment_lines

from exodesign import Device
from exodesign.adjust import recommend, recommend_batch

SIDES = ("right", "left")


def shoulders(device: Device, n: int, seed: int) -> dict[str, np.ndarray]:
    """Torso-frame shoulder CORs: the centred KCF origins plus misalignments of ~25 mm SD."""
    rng = np.random.default_rng(seed)
    o = device.kcf_origin()
    return {s: o[s] + rng.normal(size=(n, 3)) * 0.025 for s in SIDES}


class CachedCvxpy:
    """The continuous problem a cvxpy user would cache: built once, COR as a parameter.

    ``solve(cors_kcf)`` returns the objective (m) of one plan: all axes (``full``) or only the
    axes adjustable while worn (``on_body``), objective the mean or the worst of the two sides.
    """

    def __init__(self, device: Device, objective: str, plan: str) -> None:
        q0 = device.setting_vector()
        J = device.kcf_jacobian()
        self.h = {s: cp.Parameter(3) for s in SIDES}
        dq = cp.Variable(q0.size)
        r = [cp.norm(J[s] @ dq - self.h[s]) for s in SIDES]
        agg = (r[0] + r[1]) / 2 if objective == "mean" else cp.maximum(r[0], r[1])
        cons = [q0 + dq >= device.lower, q0 + dq <= device.upper]
        if plan == "on_body":
            off = [i for i, a in enumerate(device.axes) if not a.on_body]
            cons.append(dq[off] == 0)
        self.problem = cp.Problem(cp.Minimize(agg), cons)

    def solve(self, cors_kcf: dict[str, np.ndarray]) -> float:
        for s in SIDES:
            self.h[s].value = cors_kcf[s]
        self.problem.solve(solver=cp.CLARABEL)
        return float(self.problem.value)


class NotchProduct:
    """The stepped problem in numpy: every combination of notches, the best one kept."""

    def __init__(self, device: Device, plan: str) -> None:
        q0 = device.setting_vector()
        grids = [np.arange(a.lower, a.upper + a.step / 2, a.step)
                 if plan == "full" or a.on_body else np.array([q0[i]])
                 for i, a in enumerate(device.axes)]
        self.dQ = np.array(list(itertools.product(*grids))) - q0
        self.J = device.kcf_jacobian()

    def solve(self, cors_kcf: dict[str, np.ndarray], objective: str) -> float:
        d = [np.linalg.norm(self.dQ @ self.J[s].T - cors_kcf[s], axis=1) for s in SIDES]
        v = (d[0] + d[1]) / 2 if objective == "mean" else np.maximum(d[0], d[1])
        return float(v.min())


def timed(fn: Callable[[], object], repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def bench_latency(device: Device, repeat: int) -> list[str]:
    rng = np.random.default_rng(1)
    cases = [{s: rng.normal(size=3) * 0.025 for s in SIDES} for _ in range(repeat)]
    naive_cont = {p: CachedCvxpy(device, "mean", p) for p in ("on_body", "full")}
    naive_step = {p: NotchProduct(device, p) for p in ("on_body", "full")}
    # Warm both sides: cvxpy compilations, Pinocchio data.
    recommend(device, cases[0], objective="mean")
    recommend(device, cases[0], objective="mean", stepped=False)
    for p in naive_cont:
        naive_cont[p].solve(cases[0])

    def run(fn: Callable[[dict[str, np.ndarray]], object]) -> list[float]:
        it = iter(cases)
        return timed(lambda: fn(next(it)), repeat)

    t_step = run(lambda c: recommend(device, c, objective="mean"))
    t_step_naive = run(lambda c: [naive_step[p].solve(c, "mean") for p in naive_step])
    t_cont = run(lambda c: recommend(device, c, objective="mean", stepped=False))
    t_cont_naive = run(lambda c: [naive_cont[p].solve(c) for p in naive_cont])
    agree_step = agree_cont = 0.0
    for c in cases[:50]:
        a = recommend(device, c, objective="mean")
        agree_step = max(agree_step, abs(a.on_body.objective - naive_step["on_body"].solve(
            c, "mean")), abs(a.full.objective - naive_step["full"].solve(c, "mean")))
        a = recommend(device, c, objective="mean", stepped=False)
        agree_cont = max(agree_cont, abs(a.on_body.objective - naive_cont["on_body"].solve(c)),
                         abs(a.full.objective - naive_cont["full"].solve(c)))
    med = statistics.median
    return [
        f"one bilateral recommendation, both plans (on-body and full), objective mean of the "
        f"sides; warm, median over {repeat} random shoulder pairs (misalignment SD 25 mm per "
        f"axis)",
        "  stepped:",
        f"    recommend()                                          {med(t_step) * 1e3:7.2f} ms",
        f"    naive: full notch product, numpy, the same two plans {med(t_step_naive) * 1e3:7.2f}"
        f" ms  -> recommend is {med(t_step_naive) / med(t_step):.1f}x as fast; same optimum to "
        f"{agree_step * 1e3:.1e} mm on 50 cases",
        "  continuous:",
        f"    recommend(stepped=False)                             {med(t_cont) * 1e3:7.2f} ms",
        f"    naive: cached parametrised cvxpy, re-solved, 2 plans {med(t_cont_naive) * 1e3:7.2f}"
        f" ms  -> recommend is {med(t_cont_naive) / med(t_cont):.2f}x as fast; same optimum to "
        f"{agree_cont * 1e3:.1e} mm on 50 cases",
    ]


def bench_batch(device: Device, n: int, subset: int) -> list[str]:
    h = shoulders(device, n, 2)
    o = device.kcf_origin()
    kcf = [{s: h[s][i] - o[s] for s in SIDES} for i in range(subset)]
    recommend_batch(device, {s: v[:10] for s, v in h.items()})  # warm
    recommend_batch(device, {s: v[:10] for s, v in h.items()}, stepped=False)
    t0 = time.perf_counter()
    stepped = recommend_batch(device, h)
    t_stepped = time.perf_counter() - t0
    t0 = time.perf_counter()
    cont = recommend_batch(device, h, stepped=False)
    t_cont = time.perf_counter() - t0
    product = NotchProduct(device, "full")
    t0 = time.perf_counter()
    naive_step = [product.solve(c, "worst") for c in kcf]
    t_naive_step = (time.perf_counter() - t0) / subset * n
    cached = CachedCvxpy(device, "worst", "full")
    cached.solve(kcf[0])  # warm: the compilation is paid once, as a user's cache would
    t0 = time.perf_counter()
    naive_cont = [cached.solve(c) for c in kcf]
    t_naive_cont = (time.perf_counter() - t0) / subset * n
    err_step = max(abs(v - stepped.objective[i]) for i, v in enumerate(naive_step))
    err_cont = max(abs(v - cont.objective[i]) for i, v in enumerate(naive_cont))
    acc = np.mean(stepped.objective <= 0.010)
    return [
        f"batch API, {n} bilateral shoulders, full plan, objective worst side "
        f"(per-shoulder loops timed on {subset} shoulders and extrapolated x{n / subset:g})",
        "  stepped:",
        f"    recommend_batch                                      {t_stepped:8.3f} s",
        f"    naive: per-shoulder full notch product (numpy)        {t_naive_step:8.2f} s  -> "
        f"{t_naive_step / t_stepped:.0f}x; max objective difference {err_step * 1e3:.1e} mm",
        "  continuous:",
        f"    recommend_batch(stepped=False)                       {t_cont:8.3f} s",
        f"    naive: per-shoulder cached parametrised cvxpy          {t_naive_cont:8.2f} s  -> "
        f"{t_naive_cont / t_cont:.0f}x; max objective difference {err_cont * 1e3:.1e} mm",
        f"  accommodated within 10 mm (stepped, worst side): {acc:.3f}",
    ]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000, help="shoulders in the batch")
    parser.add_argument("--subset", type=int, default=200, help="naive loops timed on this many")
    parser.add_argument("--repeat", type=int, default=200, help="latency samples")
    parser.add_argument("--out", type=Path, default=None, help="also write the results here")
    args = parser.parse_args()
    dev = Device.default()
    lines = [*bench_latency(dev, args.repeat), "", *bench_batch(dev, args.n, args.subset)]
    print("\n".join(lines))
    if args.out is not None:
        text = ["# Adjustment benchmark (benchmarks/bench_adjust.py)", "",
                "Like-for-like pairs measured in the same run; ratio = baseline time / "
                "exodesign time.", "", "```", *lines, "```", "", *environment_lines()]
        args.out.write_text("\n".join(text) + "\n", encoding="utf-8")
