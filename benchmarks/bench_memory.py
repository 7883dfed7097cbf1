"""Benchmark: time and peak memory of ``exodesign fit`` and ``exodesign study`` against size.

Run on demand:  python benchmarks/bench_memory.py [--quick] [--out FILE.md]

Each command runs in a fresh process on files of 10k, 100k and 1M rows (``study``: up to the
400k rows of the most subjects it takes; ``--quick``: 10k and 100k); the wall time and the
peak resident memory (``VmHWM`` of that one child, read at its exit) are measured. Baselines
in the same run, like for like:

* the fixed cost of the process: ``python -c "import exodesign.cli"`` (interpreter, numpy,
  pinocchio): what every command pays before it reads a byte;
* what a user would do instead to merely load the same file: ``numpy.loadtxt`` of its numeric
  columns, in a fresh process too;
* for ``fit``, the reader's strict line-by-line path (the one that names a bad row), which was
  the only path before, timed in-process on the same text.

Linearity is shown as the cost per row between sizes (memory above the fixed cost, and time);
a linear command has about the same per-row cost at every size. The refusals up front are
shown too: a request too large for the machine exits 2 at once, with its estimate.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from exodesign.device import Device
from exodesign.limits import MAX_STUDY_SUBJECTS
from exodesign.population import ansur_population, write_population_csv
from exodesign.simulate import csv_truth, simulate_trial
from exodesign.trial import write_trial_csv

PY = sys.executable


_PEAK = """
import atexit, runpy, sys
def _peak():
    with open("/proc/self/status", encoding="ascii") as f:
        kb = next(int(ln.split()[1]) for ln in f if ln.startswith("VmHWM:"))
    sys.stderr.write(f"\\nVMHWM_KB {kb}\\n")
atexit.register(_peak)
what, sys.argv = sys.argv[1], sys.argv[2:]
if what == "-m":
    runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
else:
    exec(what)
"""


def measure(argv: list[str]) -> tuple[float, float, int]:
    """Wall time (s), peak RSS (bytes) and exit status of one fresh child process.

    ``argv`` is ``["-m", module, args...]`` or ``[code, args...]``. The peak is the child's own
    ``VmHWM`` (``/proc/self/status``, read at exit): ``ru_maxrss`` would also count the memory
    of the parent it was forked from.
    """
    t = time.perf_counter()
    proc = subprocess.run([PY, "-c", _PEAK, *argv], stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True, check=False)
    dt = time.perf_counter() - t
    kb = [int(ln.split()[1]) for ln in proc.stderr.splitlines() if ln.startswith("VMHWM_KB ")]
    if not kb:
        raise SystemExit(f"{argv}: no peak memory reported (exit {proc.returncode})")
    return dt, kb[-1] * 1024.0, proc.returncode


def trial_file(folder: Path, n: int) -> Path:
    """A simulated trial CSV of ``n`` samples (spiral, sensor noise, seed 0)."""
    path = folder / f"trial_{n}.csv"
    trial = simulate_trial(Device.default(), "right", np.array([0.010, 0.005, 0.0]),
                           n_samples=n, seed=0)
    write_trial_csv(dataclasses.replace(trial, truth=csv_truth(trial.truth)), path)
    return path


def population_file(folder: Path, rows: int) -> Path:
    """A population CSV of ``rows`` shoulders (``rows / 2`` resampled ANSUR II people)."""
    path = folder / f"population_{rows}.csv"
    write_population_csv(ansur_population(n=rows // 2, seed=0), path)
    return path


def strict_read_time(path: Path) -> float:
    """Seconds of the strict line-by-line trial reader on ``path``'s text (in-process)."""
    from exodesign.trial import read as reader

    text = reader._read_text(path)
    t = time.perf_counter()
    reader._table_strict(text, str(path), reader.TRIAL_COLUMNS)
    return time.perf_counter() - t


def fast_read_time(path: Path) -> float:
    """Seconds of the trial reader as used (the fast path for a well-formed file)."""
    from exodesign.trial import read as reader

    text = reader._read_text(path)
    t = time.perf_counter()
    assert reader._table_fast(text, reader.TRIAL_COLUMNS) is not None
    return time.perf_counter() - t


def _header_line(path: Path) -> int:
    """1-based line number of the header row (comment lines come before it)."""
    with open(path, encoding="utf-8") as f:
        for k, line in enumerate(f, start=1):
            if line.strip() and not line.lstrip().startswith("#"):
                return k
    raise SystemExit(f"{path}: no header")


def mb(x: float) -> str:
    return f"{x / 1e6:,.0f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10k and 100k rows only")
    ap.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = ap.parse_args()
    sizes = (10_000, 100_000) if args.quick else (10_000, 100_000, 1_000_000)
    # a study takes at most MAX_STUDY_SUBJECTS people (two rows each): its largest file is that
    study_sizes = (10_000, 100_000) if args.quick else (10_000, 100_000, 2 * MAX_STUDY_SUBJECTS)
    lines: list[str] = []

    def say(text: str = "") -> None:
        print(text, flush=True)
        lines.append(text)

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t0, base_rss, _ = measure(["import exodesign.cli"])
        say("# Memory and time against size (`benchmarks/bench_memory.py`)")
        say()
        say(f"Fixed cost of a process (`python -c 'import exodesign.cli'`): {t0:.2f} s, "
            f"{mb(base_rss)} MB peak RSS. Machine: {os.cpu_count()} cores, shared.")
        for command in ("fit", "study"):
            say()
            say(f"## exodesign {command}")
            say()
            if command == "fit":
                say("| rows | file MB | time s | peak MB | above fixed MB | bytes/row | "
                    "loadtxt s | loadtxt MB | peak / loadtxt | strict read s | read s | "
                    "strict / read |")
                say("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
            else:
                say("| rows | file MB | time s | peak MB | above fixed MB | bytes/row | "
                    "loadtxt s | loadtxt MB | peak / loadtxt |")
                say("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
            per_row = []
            for n in sizes if command == "fit" else study_sizes:
                if command == "fit":
                    path = trial_file(folder, n)
                    argv = ["-m", "exodesign", "fit", str(path), "--json"]
                    cols = "0,1,2,3"
                else:
                    path = population_file(folder, n)
                    argv = ["-m", "exodesign", "study", str(path), "--json",
                            "--time-limit", "120"]
                    cols = "2,3,4"
                dt, rss, code = measure(argv)
                if code != 0:
                    raise SystemExit(f"{' '.join(argv)} exited {code}")
                skip = _header_line(path)
                lt, lrss, code = measure(["import numpy, sys; numpy.loadtxt(sys.argv[0], "
                                          f"delimiter=',', comments='#', skiprows={skip}, "
                                          f"usecols=({cols}))", str(path)])
                if code != 0:
                    raise SystemExit(f"numpy.loadtxt of {path} exited {code}")
                above = rss - base_rss
                per_row.append((n, dt, above))
                row = (f"| {n:,} | {path.stat().st_size / 1e6:.1f} | {dt:.2f} | {mb(rss)} | "
                       f"{mb(above)} | {above / n:,.0f} | {lt:.2f} | {mb(lrss)} | "
                       f"{rss / lrss:.2f} |")
                if command == "fit":
                    strict, fast = strict_read_time(path), fast_read_time(path)
                    row += f" {strict:.2f} | {fast:.2f} | {strict / fast:.1f} |"
                say(row)
                path.unlink()
            say()
            for (n1, t1, m1), (n2, t2, m2) in itertools.pairwise(per_row):
                say(f"- {n1:,} → {n2:,} rows ({n2 / n1:g}×): time ×{t2 / t1:.1f}, memory "
                    f"above the fixed cost ×{m2 / max(m1, 1.0):.1f}; per added row "
                    f"{(t2 - t1) / (n2 - n1) * 1e6:.1f} µs and {(m2 - m1) / (n2 - n1):,.0f} B.")
        say()
        say("## Refused up front (exit 2, one line, nothing computed)")
        say()
        for argv in (["simulate", "--cor-mm=10,0,0", "--side", "right", "--out",
                      str(folder / "x.csv"), "--n-samples", "100000000000000"],
                     ["bounds", "--cor-mm=10,0,0", "--n-samples", "1000000000000"],
                     ["study", "--ansur", "--n", "1000000000"],
                     ["study", "--ansur", "--step-mm", "width_right=0.008,depth_right=0.008,"
                      "width_left=0.008,depth_left=0.008"]):
            t = time.perf_counter()
            proc = subprocess.run([PY, "-m", "exodesign", *argv], capture_output=True,
                                  text=True, check=False)
            say(f"- `exodesign {' '.join(a if 'x.csv' not in a else 'x.csv' for a in argv)}`"
                f": exit {proc.returncode} after {time.perf_counter() - t:.2f} s: "
                f"{proc.stderr.strip()}")
    if args.out is not None:
        args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
