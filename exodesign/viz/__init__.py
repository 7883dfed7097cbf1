"""Visualisation: meshcat scenes (live and static HTML) and matplotlib figures.

Three groups: :mod:`~exodesign.viz.plumbing` (meshcat: the in-process window, the live server,
static HTML, headless rendering, primitives, framing), :mod:`~exodesign.viz.scenes` (a COR
fit, a population, the device) and :mod:`~exodesign.viz.figures` (matplotlib); ``palette``
(colours, legend entries) and ``boxes`` (the adjustment box geometry) serve scenes and figures.

Importing this package is cheap: meshcat, Pinocchio's visualiser and matplotlib load only when
a name that needs them is first used, so ``import exodesign`` never pulls them in.

Scenes (every scene opens upright, the camera on the shoulder, with a legend)::

    from exodesign.viz import fit_scene, write_html, serve
    scene = fit_scene(device, "right", points_kcf, centre_kcf, radius,
                      recommended_setting=plan)       # SI: m, and settings in m
    scene.write_html("scene.html")                    # self-contained, opens offline
    with serve(scene) as server:                      # live, on 127.0.0.1 only
        print(server.url)

Figures (matplotlib, Agg)::

    from exodesign.viz import error_grid_figure, adjustment_space_figure, save_figure
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "Scene": "exodesign.viz.scenes.scene",
    "View": "exodesign.viz.plumbing.framing",
    "fit_scene": "exodesign.viz.scenes.fit",
    "bilateral_fit_scene": "exodesign.viz.scenes.fit",
    "ArmFit": "exodesign.viz.scenes.fit",
    "arm_fit": "exodesign.viz.scenes.fit",
    "scene_png": "exodesign.viz.plumbing.browser",
    "accommodation_curves_figure": "exodesign.viz.figures.redesign",
    "pareto_figure": "exodesign.viz.figures.redesign",
    "cor_cloud_figure": "exodesign.viz.figures.redesign",
    "population_scene": "exodesign.viz.scenes.population",
    "AdjustmentBox": "exodesign.viz.boxes",
    "adjustment_box": "exodesign.viz.boxes",
    "write_html": "exodesign.viz.plumbing.static",
    "scene_html": "exodesign.viz.plumbing.static",
    "LiveServer": "exodesign.viz.plumbing.server",
    "serve": "exodesign.viz.plumbing.server",
    "render_png": "exodesign.viz.plumbing.browser",
    "find_chromium": "exodesign.viz.plumbing.browser",
    "error_grid_figure": "exodesign.viz.figures.paper",
    "adjustment_space_figure": "exodesign.viz.figures.paper",
    "save_figure": "exodesign.viz.figures.paper",
    "VisualisationError": "exodesign.exceptions",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'exodesign.viz' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
