"""The planned uncertainty of ``exodesign bounds`` against fits of the same plan (issue 20).

For each error model, ``bounds`` plans a 50° spiral of 2000 samples with a 12, −5, 20 mm
misalignment: the white-noise KCR bound (the bound before issue 20, the only number it gave)
and the planned uncertainty (:func:`~exodesign.cor.planning.planned_uncertainty`, seeds
1–8). The check: 40 further simulated trials of the same plan (seeds 1001–1040, not the
planner's), fitted as ``exodesign fit`` would; their median reported SD (``√trace C``) and RMS
error against the truth. Target: planned / fitted SD within 0.5–2 for every preset.

Run: ``python benchmarks/bench_bounds.py [--mc N] [--out FILE]`` (N = 40 check trials).
"""

from __future__ import annotations

import math
import time

import numpy as np
from environment import environment_lines
from monte_carlo_cli import main_mc

from exodesign import Device
from exodesign.cor import fit_trial
from exodesign.cor.bounds import protocol_bound
from exodesign.cor.planning import planned_uncertainty
from exodesign.exceptions import FitError, SimulationError
from exodesign.simulate import simulate_trial

PRESETS = ("noise", "paper-3d", "correlated", "field", "migration-real", "field-linear",
           "cuff-lag", "cuff-slip")
PROTOCOLS = (("spiral", 30.0), ("spiral", 50.0), ("spiral", 70.0), ("spiral-return", 50.0),
             ("paper-circle", 50.0))
"""The plans compared under the moving shoulder (``field``) with ``bounds``' planned figure."""
COR = np.array([0.012, -0.005, 0.020])
PLAN = {"protocol": "spiral", "n_samples": 2000, "half_angle_deg": 50.0}


def run(mc: int) -> str:
    device = Device.default()
    lines = ["# Planned uncertainty (`exodesign bounds`) against fits of the same plan", "",
             f"Spiral 50°, 2000 samples, COR (12, −5, 20) mm; the check is {mc} further "
             "trials of the plan (seeds 1001 on), fitted by the default fit.", "",
             "| errors | KCR bound RMS mm | planned RMS SD mm | fitted: median RMS SD mm | "
             "fitted: RMS error mm | planned / fitted SD | KCR / fitted SD |",
             "|---|---|---|---|---|---|---|"]
    t0 = time.perf_counter()
    for errors in PRESETS:
        kcr = protocol_bound(device, "right", COR, errors=errors, **PLAN).rms
        plan = planned_uncertainty(device, "right", COR, errors=errors, **PLAN)
        sds, err2 = [], []
        for seed in range(1001, 1001 + mc):
            trial = simulate_trial(device, "right", COR, errors=errors, seed=seed, **PLAN)
            try:
                fit = fit_trial(trial, device)
            except FitError:
                continue
            truth = trial.truth["cor_path_m"].mean(axis=0)
            sds.append(math.sqrt(float(np.nansum(np.diag(fit.covariance)))))
            err2.append(float(np.nansum((fit.centre - truth) ** 2)))
        fitted = float(np.median(sds))
        lines.append(f"| {errors} | {kcr * 1e3:.3f} | {plan.rms * 1e3:.3f} | {fitted * 1e3:.3f} | "
                     f"{math.sqrt(np.mean(err2)) * 1e3:.3f} | {plan.rms / fitted:.2f} | "
                     f"{kcr / fitted:.3f} |")
    lines += ["", "Protocols compared under the moving shoulder (`field`), as `exodesign bounds "
              "--errors field --protocol P` does: the planned RMS SD and the planned fits' RMS "
              "error against their truth (the same 8 simulated trials), mm; 2000 samples, the "
              "same COR.", "",
              "| protocol | KCR bound RMS mm | planned RMS SD mm | planned fits: RMS error mm | "
              "refused (unusable) of 8 |", "|---|---|---|---|---|"]
    for protocol, half in PROTOCOLS:
        plan_p = {"protocol": protocol, "n_samples": 2000, "half_angle_deg": half}
        try:
            kcr = protocol_bound(device, "right", COR, errors="field", **plan_p).rms
            p = planned_uncertainty(device, "right", COR, errors="field", **plan_p)
        except SimulationError as exc:
            lines.append(f"| {protocol} {half:g}° | – | – | – | ({str(exc)[:60]}) |")
            continue
        lines.append(f"| {protocol} {half:g}° | {kcr * 1e3:.3f} | {p.rms * 1e3:.3f} | "
                     f"{p.error_rms * 1e3:.3f} | {p.verdicts['unusable']} |")
    lines += ["", f"Run time {time.perf_counter() - t0:.0f} s.", "", *environment_lines()]
    return "\n".join(lines) + "\n"


def main() -> None:
    main_mc(__doc__, run, 40, "bounds.md")


if __name__ == "__main__":
    main()
