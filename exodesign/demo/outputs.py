"""The demo's pictures: figures (matplotlib, Agg) and the meshcat scene (static HTML)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from exodesign.device import Device, Side

if TYPE_CHECKING:
    from exodesign.demo.pipeline import WearerResult
    from exodesign.redesign.study import Study


def write_figures(device: Device, wearers: list[WearerResult], study: Study,
                  folder: Path) -> list[Path]:
    """Adjustment space per wearer (as fig. 8 of Ott et al.), accommodation, Pareto, COR cloud."""
    from exodesign.viz import adjustment_space_figure, save_figure
    from exodesign.viz.figures.paper import TrialCors
    from exodesign.viz.figures.redesign import write_study_figures

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for w in wearers:
        side: Side = "right" if "right" in w.arms else "left"
        arm = w.arms[side]
        fig = adjustment_space_figure(
            device, side,
            [TrialCors("(a) first trial: centred setting", arm.segments_first, None),
             TrialCors("(b) second trial: recommended setting", arm.segments_second,
                       w.adjustment.setting)],
            planes=(("z", "x"), ("z", "y")),
            title=f"{w.subject}, {side} arm: segment CORs and the adjustment range")
        written.append(save_figure(fig, folder / f"adjustment_space_{w.subject}.png"))
    written += write_study_figures(study, folder)
    return written


def write_scene(device: Device, wearer: WearerResult, path: Path) -> Path:
    """The bilateral fit of one wearer's first trials, with the recommended setting."""
    from exodesign.viz import arm_fit, bilateral_fit_scene

    residual = ", ".join(f"{s} {v * 1e3:.1f} mm" for s, v in wearer.adjustment.residual.items())
    scene = bilateral_fit_scene(
        device, {s: arm_fit(a.first) for s, a in wearer.arms.items()},
        setting=device.centred_setting(), recommended_setting=wearer.adjustment.setting,
        title=f"exodesign demo — {wearer.subject}, first trial (centred setting)",
        notes=(f"recommended plan: {wearer.adjustment.recommended}; residual {residual}",))
    scene.write_html(path)
    return path
