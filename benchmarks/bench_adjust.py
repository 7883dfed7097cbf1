"""Adjustment benchmarks: warm latency of one recommendation, and the batch API on 10,000 shoulders.

Run on demand: ``python benchmarks/bench_adjust.py [--n 10000] [--subset 200]``. Every figure is
measured in the same run as its baseline (the naive way: a cvxpy problem rebuilt per shoulder,
or the full notch product without the bilateral decomposition), and the ratio is printed. The
naive per-shoulder loop is timed on ``--subset`` shoulders and extrapolated to all of them (said
so in the output); its answers are compared with the batch answers on that subset.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time

import cvxpy as cp
import numpy as np

from exodesign import Device
from exodesign.adjust import recommend, recommend_batch

SIDES = ("right", "left")


def shoulders(device: Device, n: int, seed: int) -> dict[str, np.ndarray]:
    """Torso-frame shoulder CORs: the centred KCF origins plus misalignments of ~25 mm SD."""
    rng = np.random.default_rng(seed)
    o = device.kcf_origin()
    return {s: o[s] + rng.normal(size=(n, 3)) * 0.025 for s in SIDES}


def naive_cvxpy(device: Device, h: dict[str, np.ndarray], objective: str
                ) -> tuple[float, np.ndarray]:
    """One shoulder pair, the naive way: build the problem from scratch, solve (continuous)."""
    q0 = device.setting_vector()
    o = device.kcf_origin()
    J = device.kcf_jacobian()
    dq = cp.Variable(q0.size)
    r = [cp.norm(o[s] + J[s] @ dq - h[s]) for s in SIDES]
    agg = (r[0] + r[1]) / 2 if objective == "mean" else cp.maximum(r[0], r[1])
    prob = cp.Problem(cp.Minimize(agg), [q0 + dq >= device.lower, q0 + dq <= device.upper])
    prob.solve(solver=cp.CLARABEL)
    return float(prob.value), q0 + dq.value


def naive_full_product(device: Device, cors: dict[str, np.ndarray]) -> float:
    """One stepped bilateral recommendation by the full notch product (no decomposition)."""
    grids = [np.arange(a.lower, a.upper + a.step / 2, a.step) for a in device.axes]
    Q = np.array(list(itertools.product(*grids)))
    q0 = device.setting_vector()
    J = device.kcf_jacobian()
    v = np.mean([np.linalg.norm((Q - q0) @ J[s].T - cors[s], axis=1) for s in SIDES], axis=0)
    return float(v.min())


def timed(fn, repeat: int) -> list[float]:  # type: ignore[no-untyped-def]
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def bench_latency(device: Device, repeat: int) -> None:
    rng = np.random.default_rng(1)
    cases = [{s: rng.normal(size=3) * 0.025 for s in SIDES} for _ in range(repeat)]
    recommend(device, cases[0], objective="mean")  # warm: cvxpy compilations, Pinocchio data
    it = iter(cases)
    t_rec = timed(lambda: recommend(device, next(it), objective="mean"), repeat)
    it = iter(cases)
    t_cont = timed(lambda: recommend(device, next(it), stepped=False, objective="mean"),
                   repeat)
    o = device.kcf_origin()
    it = iter(cases)
    t_naive = timed(lambda: naive_cvxpy(device, {s: o[s] + c for s, c in next(it).items()},
                                        "mean"), repeat)
    it = iter(cases[:20])
    t_prod = timed(lambda: naive_full_product(device, next(it)), 20)
    agree = max(abs(recommend(device, c, objective="mean").full.objective
                    - naive_full_product(device, c))
                for c in cases[:20])
    med = statistics.median
    print("one bilateral recommendation (warm, median over "
          f"{repeat} random shoulder pairs, misalignment SD 25 mm per axis)")
    print(f"  recommend(), stepped (on-body + full plan, bounds, instructions): "
          f"{med(t_rec) * 1e3:7.2f} ms")
    print(f"  recommend(), continuous (cvxpy + Clarabel, DPP re-solve):         "
          f"{med(t_cont) * 1e3:7.2f} ms")
    print(f"  naive: cvxpy problem rebuilt and solved (continuous, one plan):   "
          f"{med(t_naive) * 1e3:7.2f} ms  -> stepped recommend is "
          f"{med(t_naive) / med(t_rec):.1f}x faster")
    print(f"  naive: full notch product 7x9^4 (numpy, one plan):                "
          f"{med(t_prod) * 1e3:7.2f} ms  -> {med(t_prod) / med(t_rec):.1f}x; same optimum to "
          f"{agree * 1e3:.1e} mm on 20 cases")


def bench_batch(device: Device, n: int, subset: int) -> None:
    h = shoulders(device, n, 2)
    recommend_batch(device, {s: v[:10] for s, v in h.items()})  # warm
    t0 = time.perf_counter()
    stepped = recommend_batch(device, h)
    t_stepped = time.perf_counter() - t0
    t0 = time.perf_counter()
    cont = recommend_batch(device, h, stepped=False)
    t_cont = time.perf_counter() - t0
    t0 = time.perf_counter()
    naive = [naive_cvxpy(device, {s: h[s][i] for s in SIDES}, "worst") for i in range(subset)]
    t_naive = (time.perf_counter() - t0) / subset * n
    err = max(abs(v - cont.objective[i]) for i, (v, _) in enumerate(naive))
    t0 = time.perf_counter()
    o = device.kcf_origin()
    per = [recommend(device, {s: h[s][i] - o[s] for s in SIDES}, objective="worst")
           for i in range(subset)]
    t_per = (time.perf_counter() - t0) / subset * n
    err_step = max(abs(a.full.objective - stepped.objective[i]) for i, a in enumerate(per))
    print(f"\nbatch API, {n} bilateral shoulders (objective: worst side)")
    print(f"  recommend_batch, stepped (exact enumeration):        {t_stepped:8.3f} s")
    print(f"  recommend_batch, continuous (exact, vectorised):     {t_cont:8.3f} s")
    print(f"  naive per-shoulder cvxpy rebuild (continuous):       {t_naive:8.1f} s  "
          f"(timed on {subset}, extrapolated x{n / subset:g})")
    print(f"    ratio naive / batch continuous: {t_naive / t_cont:8.0f}x   "
          f"max objective difference on the subset: {err * 1e3:.1e} mm")
    print(f"    ratio naive / batch stepped:    {t_naive / t_stepped:8.0f}x")
    print(f"  per-shoulder recommend() loop (stepped, both plans): {t_per:8.1f} s  "
          f"(timed on {subset}, extrapolated)")
    print(f"    ratio loop / batch stepped:     {t_per / t_stepped:8.0f}x   "
          f"max objective difference: {err_step * 1e3:.1e} mm")
    acc = np.mean(stepped.objective <= 0.010)
    print(f"  accommodated within 10 mm (stepped, worst side): {acc:.3f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=10_000, help="shoulders in the batch")
    parser.add_argument("--subset", type=int, default=200, help="naive loop timed on this many")
    parser.add_argument("--repeat", type=int, default=200, help="latency samples")
    args = parser.parse_args()
    dev = Device.default()
    bench_latency(dev, args.repeat)
    bench_batch(dev, args.n, args.subset)
