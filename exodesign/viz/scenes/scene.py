"""A meshcat scene with what a person needs to read it: title, legend, framing.

A :class:`Scene` owns a ``meshcat.Visualizer`` drawing into an in-process window
(:mod:`exodesign.viz.plumbing.window`), the camera view it opened with, and its legend. The
builders (:func:`~exodesign.viz.scenes.fit.fit_scene`,
:func:`~exodesign.viz.scenes.population.population_scene`) fill it;
:mod:`exodesign.viz.plumbing.static` writes it as a self-contained HTML file and
:mod:`exodesign.viz.plumbing.server` serves it live.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy.typing as npt

from exodesign.viz.palette import GRID, GRID_AXIS, LegendEntry
from exodesign.viz.plumbing import primitives
from exodesign.viz.plumbing._meshcat import meshcat
from exodesign.viz.plumbing.framing import View, frame
from exodesign.viz.plumbing.window import visualizer


@dataclass
class Scene:
    """A framed meshcat scene with its legend.

    Attributes:
        vis: the meshcat visualiser (in-process window); add to it freely.
        root: the node whose frame is the device's torso frame; content goes under it.
        view: the camera view the scene opens with.
        title: one line on top of the legend.
        legend: the legend entries, in order.
        notes: plain lines under the legend (grid size, what cannot be shown, …).
    """

    vis: meshcat.Visualizer
    root: meshcat.Visualizer
    view: View
    title: str
    legend: list[LegendEntry] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @classmethod
    def framed(cls, view: View, title: str) -> Scene:
        """An empty scene, already framed on ``view``."""
        vis = visualizer()
        root = frame(vis, view)
        return cls(vis=vis, root=root, view=view, title=title)

    def add_grid(self, centre: npt.ArrayLike, half_extent: float,
                 spacing: float | None = None) -> float:
        """A horizontal grid (torso X–Z plane) through ``centre``; returns its spacing (m).

        Without ``spacing``, the smallest of 10, 20, 50 or 100 mm that gives at most eight
        squares either side; a note in the legend says which.
        """
        if spacing is None:
            spacing = next((s for s in (0.01, 0.02, 0.05) if half_extent / s <= 8.0), 0.1)
        primitives.grid(self.root["grid"], centre, half_extent, spacing, GRID, GRID_AXIS)
        self.notes.append(f"grid: {spacing * 1e3:g} mm squares (horizontal)")
        return spacing

    def blank(self) -> Scene:
        """The same framing, title and legend with no content.

        The reference picture of the browser test: what the scene looks like without objects.
        """
        empty = Scene.framed(self.view, self.title)
        empty.legend, empty.notes = list(self.legend), list(self.notes)
        return empty

    def static_html(self, *, legend: bool = True) -> str:
        """The scene as one self-contained HTML document (:mod:`exodesign.viz.plumbing.static`)."""
        from exodesign.viz.plumbing.static import scene_html

        return scene_html(self, legend=legend)

    def write_html(self, path: str | Path, *, legend: bool = True) -> Path:
        """Write :meth:`static_html` to ``path`` atomically; returns the path."""
        from exodesign.viz.plumbing.static import write_html

        return write_html(self, path, legend=legend)
