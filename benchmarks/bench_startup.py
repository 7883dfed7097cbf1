"""Start-up time of the command line against a bare ``import numpy, scipy.optimize``.

A user's alternative to ``exodesign fit POINTS.csv --json`` is a ten-line script that imports
NumPy and SciPy's optimiser and fits a sphere; the command's start-up should cost little more
than that import. Measured in the same run, interleaved, each command started ``--repeat``
times as a fresh process (wall clock, ``perf_counter``), the median reported:

* baseline: ``python -c "import numpy, scipy.optimize"``;
* ``python -m exodesign --help`` (target: at most 1.3× the baseline);
* ``python -m exodesign fit POINTS.csv --json`` on 200 points (round trip: start, read, fit,
  print; target: at most 1.5× the baseline);
* ``python -m exodesign fit TRIAL.csv --json`` on a simulated 1000-sample trial of the
  default device (read, the self-calibrating fit, its covariance; target: at most 1.5× the
  baseline; the device's chains come from its Pinocchio-built cache, so Pinocchio is not
  imported);
* ``python -c "import exodesign.cli"``, for reference.

It also lists which heavy modules (cvxpy, scipy.stats, scipy.signal, yourdfpy, Pinocchio,
matplotlib, meshcat) each command loads. The checkout this file is in is measured
(``PYTHONPATH``), or the one ``--root`` names (e.g. an older commit, for a before/after
comparison).

Run: ``python benchmarks/bench_startup.py [--repeat K] [--root DIR] [--out FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from environment import environment_lines

ROOT = Path(__file__).resolve().parents[1]  # the checkout measured (--root)
HEAVY = ("cvxpy", "scipy.stats", "scipy.signal", "yourdfpy", "pinocchio", "matplotlib",
         "meshcat")
TARGETS = {"help": 1.3, "fit": 1.5, "trial": 1.5}


def _points_csv(folder: Path) -> Path:
    rng = np.random.default_rng(2025)
    d = rng.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = np.array([12.0, -20.0, 30.0]) + 180.0 * d + rng.normal(scale=0.5, size=(200, 3))
    path = folder / "points.csv"
    path.write_text("x_mm,y_mm,z_mm\n" + "\n".join(",".join(f"{v:.4f}" for v in p)
                                                   for p in pts) + "\n")
    return path


def _trial_csv(folder: Path) -> Path:
    """A simulated trial of the default device, written by the checkout measured."""
    path = folder / "trial.csv"
    subprocess.run([sys.executable, "-m", "exodesign", "simulate", "--cor-mm", "12,-18,6",
                    "--side", "right", "--seed", "1", "--out", str(path)],
                   capture_output=True, env=_env(), cwd=ROOT, check=True)
    return path


def _env() -> dict[str, str]:
    extra = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *([extra] if extra else [])])}


def _time(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, env=_env(), cwd=ROOT)
    elapsed = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {done.stderr.decode()[-500:]}")
    return elapsed


def _heavy(argv: list[str]) -> list[str]:
    """The heavy modules ``exodesign ARGV`` loads (run in-process in a fresh interpreter)."""
    code = ("import sys, json, contextlib, io\nfrom exodesign.cli import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n    main({argv!r})\n"
            f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_env(), cwd=ROOT, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    global ROOT
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--root", type=Path, default=ROOT, help="the checkout to measure")
    ap.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = ap.parse_args()
    ROOT = args.root.resolve()
    with tempfile.TemporaryDirectory() as tmp:
        points = _points_csv(Path(tmp))
        trial = _trial_csv(Path(tmp))
        py = sys.executable
        cases = {
            "baseline": ("`python -c \"import numpy, scipy.optimize\"` (baseline)",
                         [py, "-c", "import numpy, scipy.optimize"], None),
            "help": ("`exodesign --help`", [py, "-m", "exodesign", "--help"], ["--help"]),
            "fit": ("`exodesign fit POINTS.csv --json` (200 points)",
                    [py, "-m", "exodesign", "fit", str(points), "--json"],
                    ["fit", str(points), "--json"]),
            "trial": ("`exodesign fit TRIAL.csv --json` (1000-sample trial, default device)",
                      [py, "-m", "exodesign", "fit", str(trial), "--json"],
                      ["fit", str(trial), "--json"]),
            "import": ("`python -c \"import exodesign.cli\"`",
                       [py, "-c", "import exodesign.cli"], None),
        }
        times: dict[str, list[float]] = {k: [] for k in cases}
        for _ in range(2):  # warm the file cache
            for _, cmd, _ in cases.values():
                _time(cmd)
        for _ in range(args.repeat):
            for key, (_, cmd, _) in cases.items():
                times[key].append(_time(cmd))
        heavy = {k: (_heavy(argv) if argv is not None else None)
                 for k, (_, _, argv) in cases.items()}
    base = statistics.median(times["baseline"])
    lines = ["# Start-up time (benchmarks/bench_startup.py)", "",
             f"Each command started {args.repeat} times as a fresh process, interleaved with "
             f"the baseline in the same run; median (min) wall-clock seconds; ratio = median / "
             f"baseline median.", "",
             "| command | median s (min) | × baseline | target | heavy modules loaded |",
             "|---|---|---|---|---|"]
    verdicts = []
    for key, (label, _, _) in cases.items():
        med = statistics.median(times[key])
        ratio = med / base
        target = TARGETS.get(key)
        mark = "" if target is None else f"≤ {target:g}× ({'met' if ratio <= target else 'MISSED'})"
        if target is not None:
            verdicts.append(ratio <= target)
        mods = "-" if heavy[key] is None else (", ".join(heavy[key]) or "none")
        lines.append(f"| {label} | {med:.3f} ({min(times[key]):.3f}) | {ratio:.2f}× | {mark} | "
                     f"{mods} |")
    lines += ["", f"Checkout measured: {ROOT.name} (the commit below is the benchmark's own).",
              *environment_lines()]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out is not None:
        args.out.write_text(text, encoding="utf-8")
    if not all(verdicts):
        sys.exit(1)


if __name__ == "__main__":
    main()
