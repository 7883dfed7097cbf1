"""Benchmark: building the redesign's notch-lattice program on finer and finer notches.

Run on demand:  python benchmarks/bench_notch_grid.py [--quick] [--out FILE]

The program's staircases (the least notch vectors that fit a person's side) were filtered by
comparing every pair, quadratic in the notches; they are now filtered by checking each
vector's one-notch-smaller neighbours, linear. Both are timed here in the same run on the same
problems (95 % of the ANSUR II population, the Lucy-like device with its side sliders' notch
pitch set finer), with the notch count the program refuses beyond (``MAX_LATTICE_NOTCHES``).
"""

from __future__ import annotations

import argparse
import io
import itertools
import time
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
from environment import environment_lines

import exodesign.redesign.milp as milp
from exodesign import Device
from exodesign.limits import MAX_LATTICE_NOTCHES
from exodesign.population import ansur_population
from exodesign.redesign import Accommodator
from exodesign.redesign.optimise import optimise_ranges
from exodesign.redesign.whatif import what_if


def quadratic_staircase(res: list[list[float]], budget: float) -> list[tuple[int, ...]]:
    """The former filter: every pair of candidate vectors compared (the reference)."""
    if not res:
        return [()] if budget >= -milp.TIE else []
    last = np.asarray(res[-1]) ** 2
    out = []
    for head in itertools.product(*(range(len(r)) for r in res[:-1])):
        left = budget - sum(res[j][k] ** 2 for j, k in enumerate(head))
        ok = np.flatnonzero(last <= left + milp.TIE)
        if ok.size:
            out.append((*head, int(ok[0])))
    return [v for v in out
            if not any(w != v and all(a <= b for a, b in zip(w, v, strict=True)) for w in out)]


def build_time(acc: Accommodator, staircase: object) -> tuple[float, int, int]:
    """Seconds to build the program (first build of one redesign), its variables, notches."""
    real_build, real_stair = milp.build_lattice_problem, milp._staircase
    seen: list[tuple[float, int, int]] = []

    def timed(*args, **kw):  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        problem = real_build(*args, **kw)
        seen.append((time.perf_counter() - start, problem.A.shape[1], int(args[5].sum())))
        raise StopIteration         # the build is what is measured, not the solve

    milp._staircase = staircase  # type: ignore[assignment]
    import exodesign.redesign.optimise as optimise
    optimise.build_lattice_problem = timed  # type: ignore[assignment]
    try:
        optimise_ranges(acc, 0.95, time_limit=5)
    except StopIteration:
        pass
    finally:
        milp._staircase = real_stair
        optimise.build_lattice_problem = real_build
    return seen[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two pitches, not four")
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args()
    device = Device.default()
    pop = ansur_population()
    pitches = (1.0, 0.1) if args.quick else (1.0, 0.1, 0.05, 0.02)
    buf = io.StringIO()
    with redirect_stdout(buf):
        print("# Notch-lattice program: build time against the notch pitch\n")
        print(*environment_lines(), sep="\n")
        print(f"\nANSUR II, {pop.n_subjects} people, target 95 %, tolerance 10 mm; the four "
              f"side sliders at the pitch shown; refused beyond {MAX_LATTICE_NOTCHES} notches.\n")
        print("| pitch, mm | notches | variables | build, linear filter (s) | "
              "build, quadratic filter (s) | ratio |")
        print("|---|---|---|---|---|---|")
        for pitch in pitches:
            steps = {a: pitch * 1e-3 for a in ("width_right", "depth_right", "width_left",
                                                "depth_left")}
            acc = Accommodator(what_if(device, step=steps), pop, 0.010)
            fast, n_var, notches = build_time(acc, milp._staircase)
            slow, _, _ = build_time(acc, quadratic_staircase)
            print(f"| {pitch:g} | {notches} | {n_var} | {fast:.2f} | {slow:.2f} | "
                  f"{slow / fast:.1f}x |")
    text = buf.getvalue()
    print(text, end="")
    if args.out is not None:
        args.out.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
