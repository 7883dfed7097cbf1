"""Self-contained static HTML of a scene: meshcat's ``static_html()`` plus a legend.

meshcat's static export inlines its viewer (three.js) and replays the scene tree from data
URLs, so the file opens offline in any browser with WebGL. exodesign adds the scene's title
to the page title and a legend panel (top left) with the colour key, values and how to move
the camera.
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import TYPE_CHECKING

from exodesign.exceptions import VisualisationError
from exodesign.files import write_text_atomic
from exodesign.viz.palette import LegendEntry, css

if TYPE_CHECKING:
    from exodesign.viz.scenes.scene import Scene

HELP = "drag: orbit · right-drag: pan · wheel: zoom · Open Controls: show/hide objects"

_STYLE = """
#exodesign-legend {
  position: absolute; left: 12px; top: 12px; max-width: 430px; padding: 10px 14px;
  background: rgba(255, 255, 255, 0.88); border: 1px solid #b8bcc4; border-radius: 6px;
  font: 14px/1.45 -apple-system, "Segoe UI", "DejaVu Sans", Helvetica, Arial, sans-serif;
  color: #1d1f23; pointer-events: none; user-select: none;
}
#exodesign-legend h1 { font-size: 15px; margin: 0 0 6px 0; font-weight: 600; }
#exodesign-legend .row { display: flex; align-items: center; gap: 8px; }
#exodesign-legend .sw { flex: none; width: 14px; height: 14px; display: inline-block; }
#exodesign-legend .dot { border-radius: 50%; }
#exodesign-legend .line { height: 4px; border-radius: 2px; }
#exodesign-legend .note { color: #4a4e57; font-size: 12.5px; margin-top: 4px; }
#exodesign-legend .help { color: #6a6e77; font-size: 12px; margin-top: 6px; }
"""


def _swatch(entry: LegendEntry) -> str:
    style = f"background:{css(entry.colour)};opacity:{max(entry.opacity, 0.35):.2f}"
    return f'<span class="sw {entry.mark}" style="{style}"></span>'


def legend_html(title: str, legend: list[LegendEntry], notes: list[str]) -> str:
    """The legend panel (a ``<style>`` and a ``<div>``) for a scene."""
    rows = "".join(f'<div class="row">{_swatch(e)}<span>{html.escape(e.label)}</span></div>'
                   for e in legend)
    extra = "".join(f'<div class="note">{html.escape(n)}</div>' for n in notes)
    return (f"<style>{_STYLE}</style><div id=\"exodesign-legend\"><h1>{html.escape(title)}"
            f"</h1>{rows}{extra}<div class=\"help\">{html.escape(HELP)}</div></div>")


def decorate(page: str, title: str, legend: list[LegendEntry], notes: list[str], *,
             with_legend: bool = True) -> str:
    """Put ``title`` in a meshcat page's ``<title>`` and the legend before ``</body>``."""
    page = page.replace("<title>MeshCat</title>", f"<title>{html.escape(title)}</title>", 1)
    if with_legend:
        cut = page.rfind("</body>")
        if cut < 0:
            raise VisualisationError("meshcat's page has no </body>: cannot add the legend")
        page = page[:cut] + legend_html(title, legend, notes) + "\n" + page[cut:]
    return page


def scene_html(scene: Scene, *, legend: bool = True) -> str:
    """The scene as one self-contained HTML document (meshcat's ``static_html()``)."""
    return decorate(scene.vis.static_html(), scene.title, scene.legend, scene.notes,
                    with_legend=legend)



def write_html(scene: Scene, path: str | Path, *, legend: bool = True) -> Path:
    """Write the scene's static HTML to ``path`` atomically; returns the path."""
    return write_text_atomic(path, scene_html(scene, legend=legend))
