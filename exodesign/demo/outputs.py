"""The demo's pictures: figures (matplotlib, Agg) and one meshcat scene per wearer (HTML)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from exodesign.device import Device, Side

if TYPE_CHECKING:
    from exodesign.demo.session import WearerResult
    from exodesign.redesign.study import Study


def write_figures(device: Device, wearers: list[WearerResult], study: Study,
                  folder: Path) -> list[Path]:
    """Adjustment space per wearer (as fig. 8 of Ott et al.), accommodation, Pareto, COR cloud.

    Each panel shows a trial's segment CORs, their mean, and the trial's fitted COR (the
    report's): the mean of plain per-segment sphere fits is not the whole-trial fit, and the
    panel titles say how far apart they are.
    """
    from exodesign.cor.segments import fit_segments
    from exodesign.viz import adjustment_space_figure, save_figure
    from exodesign.viz.figures.paper import TrialCors

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for w in wearers:
        side: Side = "right" if "right" in w.arms else "left"
        arm = w.arms[side]
        first, second = (fit_segments(t.trial, device).centres for t in (arm.first, arm.second))
        where = "sized setting" if w.sized else "centred setting"
        fig = adjustment_space_figure(
            device, side,
            [TrialCors(f"(a) first trial: {where}", first, arm.first.setting,
                       fitted_kcf=arm.first.fit.centre),
             TrialCors("(b) check trial: recommended setting", second,
                       arm.second.setting, fitted_kcf=arm.second.fit.centre)],
            planes=(("z", "x"), ("z", "y")), recommended_setting=w.adjustment.setting,
            title=f"{w.subject}, {side} arm: segment CORs, fitted COR and the adjustment range")
        written.append(save_figure(fig, folder / f"adjustment_space_{w.subject}.png"))
    from exodesign.viz.figures.redesign import write_study_figures

    written += write_study_figures(study, folder)
    return written


def write_scenes(device: Device, wearers: list[WearerResult], folder: Path) -> list[Path]:
    """One scene per wearer: the first trials' fits with the final setting."""
    from exodesign.viz import arm_fit, bilateral_fit_scene

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for w in wearers:
        verdicts = ", ".join(f"{s} {a.first.fit.quality.verdict()[0]}" for s, a in w.arms.items()
                             if a.first.fit.quality is not None)
        truth = "; ".join(
            f"{s} {a.true_misalignment['measured'] * 1e3:.1f} → "
            f"{a.true_misalignment['final'] * 1e3:.1f} mm" for s, a in w.arms.items())
        scene = bilateral_fit_scene(
            device, {s: arm_fit(a.first.fit) for s, a in w.arms.items()},
            setting=w.measured_setting, recommended_setting=w.final.setting,
            title=f"exodesign demo — {w.subject}, first trials",
            notes=(f"fits: {verdicts}", f"final plan: {w.final.recommended}",
                   f"true misalignment (simulation): {truth}"))
        path = folder / f"{w.subject}.html"
        scene.write_html(path)
        written.append(path)
    return written
