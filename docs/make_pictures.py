"""Make the pictures in docs/ that the README shows, from simulated trials (seeded).

    python docs/make_pictures.py            # all of them (the scenes need Debian's chromium)

* ``scene.png``               — the meshcat scene of one fit (static HTML, headless Chromium)
* ``population.png``          — ANSUR II shoulders, the adjustment box and a redesigned box
* ``figure_error_grid.png``   — COR error over the paper's 3D preset grid (as its figure 6)
* ``figure_adjustment_space.png`` — segment CORs of two trials, before/after (as figure 8)
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from exodesign import Device
from exodesign.adjust import recommend
from exodesign.cor import fit_trial
from exodesign.cor.segments import fit_segments
from exodesign.simulate import grid_runs, paper_grid_3d, simulate_trial
from exodesign.viz import (
    adjustment_space_figure,
    error_grid_figure,
    fit_scene,
    population_scene,
    render_png,
    save_figure,
)
from exodesign.viz.figures.paper import TrialCors

OUT = Path(__file__).resolve().parent
#: The example wearer's right-shoulder COR in the KCF at the centred setting, m.
MISALIGNMENT = np.array([0.034, -0.032, 0.024])


def log(message: str) -> None:
    """Progress on stderr."""
    print(message, file=sys.stderr, flush=True)


def scene_picture(device: Device, tmp: Path) -> None:
    """``scene.png``: one trial's fit, with the recommended setting (before/after)."""
    trial = simulate_trial(device, "right", MISALIGNMENT, protocol="paper-circle",
                           errors="field", seed=7)
    fit = fit_trial(trial, device)
    plan = recommend(device, {"right": fit}, trial.setting)
    scene = fit_scene(device, "right", fit.points, fit.centre, fit.radius,
                      setting=trial.setting, recommended_setting=plan.setting,
                      title="COR fit — right arm, simulated trial (paper's circle, field errors)")
    html = scene.write_html(tmp / "scene.html")
    render_png(html, OUT / "scene.png")
    log(f"scene.png: misalignment {np.linalg.norm(fit.centre) * 1e3:.1f} mm, residual after "
        f"the recommendation {plan.residual['right'] * 1e3:.1f} mm")


def adjustment_figure(device: Device) -> None:
    """``figure_adjustment_space.png``: two trials' segment CORs, as the paper's figure 8."""
    first = simulate_trial(device, "right", MISALIGNMENT, protocol="paper-circle",
                           errors="field", seed=11)
    seg1 = fit_segments(first, device)
    plan = recommend(device, {"right": seg1.centres})
    cor_torso = device.kcf_origin()["right"] + MISALIGNMENT
    second = simulate_trial(device, "right", cor_torso=cor_torso, setting=plan.setting,
                            protocol="paper-circle", errors="field", seed=12)
    seg2 = fit_segments(second, device)
    fig = adjustment_space_figure(
        device, "right",
        [TrialCors("(a) first trial: centred setting", seg1.centres),
         TrialCors("(b) second trial: recommended setting", seg2.centres, plan.setting)],
        planes=(("z", "x"), ("z", "y")))
    save_figure(fig, OUT / "figure_adjustment_space.png")
    log(f"figure_adjustment_space.png: {len(seg1.centres)} + {len(seg2.centres)} segments")


def error_figure(device: Device) -> None:
    """``figure_error_grid.png``: fit error over the paper's 3D presets (its figure 6)."""
    presets, estimates = [], []
    for run in grid_runs(paper_grid_3d((0.0, -5.0)), repetitions=2, base_seed=100):
        trial = simulate_trial(device, "right", run.cor_kcf, protocol="paper-circle",
                               errors="paper-3d", seed=run.seed, n_samples=600)
        presets.append(run.cor_kcf)
        estimates.append(fit_trial(trial, device).centre)
    fig = error_grid_figure(np.array(presets), np.array(estimates),
                            note="simulated: paper-circle protocol, 'paper-3d' sensor errors, "
                                 "600 samples, default (ml) fit; 2 runs per preset")
    save_figure(fig, OUT / "figure_error_grid.png")
    log(f"figure_error_grid.png: {fig.get_suptitle()}")


def population_picture(device: Device, tmp: Path) -> None:
    """``population.png``: ANSUR II right shoulders, the current and a redesigned box."""
    from exodesign.population import ansur_population
    from exodesign.redesign import Accommodator
    from exodesign.redesign.optimise import optimise_ranges

    people = ansur_population(n=400, seed=3)
    acc = Accommodator(device, people, tolerance=0.010)
    now = acc.evaluate()
    design = optimise_ranges(acc, target=0.9)
    # a person is accommodated when one setting serves both shoulders: colour both alike
    ok = dict(zip(acc.subjects.ids, now.accommodated, strict=True))
    shoulder_ok = np.array([ok[s] for s in people.subject])
    scene = population_scene(device, people.cor, people.side, ranges=design.ranges,
                             accommodated=shoulder_ok, side="right",
                             title=f"ANSUR II: {acc.n} people, right shoulders; "
                                   f"{now.fraction:.0%} accommodated within 10 mm, "
                                   f"{design.fraction:.0%} redesigned")
    html = scene.write_html(tmp / "population.html")
    render_png(html, OUT / "population.png")
    log(f"population.png: {now.fraction:.3f} → {design.fraction:.3f}")


if __name__ == "__main__":
    dev = Device.default()
    with tempfile.TemporaryDirectory() as folder:
        for step in (lambda: scene_picture(dev, Path(folder)), lambda: adjustment_figure(dev),
                     lambda: error_figure(dev), lambda: population_picture(dev, Path(folder))):
            t0 = time.perf_counter()
            step()
            log(f"  ({time.perf_counter() - t0:.1f} s)")
