"""A live meshcat view whose scene is replaced while browsers watch (``exodesign session``).

:class:`LiveView` serves a first scene on 127.0.0.1
(:class:`~exodesign.viz.plumbing.server.LiveServer`)
and :meth:`LiveView.update` swaps in a new one: connected browsers get the new content under the
scene root (the camera stays where the user put it), and the page's legend — where the notch
instructions are — is fetched again about once a second. Every scene is re-framed on the first
scene's view, so the content does not jump as the fit changes.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import numpy.typing as npt
import tornado.web
import umsgpack

from exodesign.viz.palette import COR, LegendEntry, hex_int
from exodesign.viz.plumbing._meshcat import mg, walk
from exodesign.viz.plumbing.framing import ROOT, frame
from exodesign.viz.plumbing.server import LiveServer, viewer_page
from exodesign.viz.plumbing.static import legend_html
from exodesign.viz.scenes.scene import Scene

CHI2_3_95 = 7.815
"""95 % quantile of χ² with 3 degrees of freedom: the COR's confidence ellipsoid."""

_POLL = """<script>
setInterval(function () {
  fetch("/legend", {cache: "no-store"}).then(function (r) { return r.ok ? r.text() : null; })
    .then(function (t) { if (t !== null) document.getElementById("exodesign-live").innerHTML = t; })
    .catch(function () {});
}, 1000);
</script>"""


def add_ellipsoid(scene: Scene, centre_torso: npt.ArrayLike, cov_torso: npt.ArrayLike) -> None:
    """Draw the COR's 95 % confidence ellipsoid (covariance in the torso frame, m²)."""
    cov = np.asarray(cov_torso, dtype=float)
    if cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
        return
    vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
    radii = np.sqrt(np.clip(vals, 0.0, None) * CHI2_3_95)
    if np.linalg.det(vecs) < 0:
        vecs[:, 2] *= -1
    T = np.eye(4)
    T[:3, :3] = vecs
    T[:3, 3] = np.asarray(centre_torso, dtype=float).reshape(3)
    node = scene.root["COR 95 % ellipsoid"]
    node.set_object(mg.Ellipsoid([float(max(r, 1e-5)) for r in radii]),
                    mg.MeshLambertMaterial(color=hex_int(COR), opacity=0.45, transparent=True,
                                           depthWrite=False))
    node.set_transform(T)
    scene.legend.append(LegendEntry("COR 95 % ellipsoid, semi-axes " + " × ".join(
        f"{r * 1e3:.2f}" for r in sorted(radii, reverse=True)) + " mm", COR, "dot", 0.45))


class _Legend(tornado.web.RequestHandler):
    def initialize(self, view: LiveView) -> None:
        self.view = view

    def get(self) -> None:
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Cache-Control", "no-store")
        self.write(self.view.legend)


class _Page(tornado.web.RequestHandler):
    def initialize(self, view: LiveView) -> None:
        self.view = view

    def get(self) -> None:
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Cache-Control", "no-store")
        self.write(self.view.page)


class LiveView:
    """Serve ``scene`` live on 127.0.0.1 and replace it with :meth:`update`.

    Args:
        scene: the first scene (its view frames every later one).
        port: the port (``None``: 7000 or the next free one; 0: any free one).

    Raises:
        VisualisationError: the port is busy.
    """

    def __init__(self, scene: Scene, port: int | None = None) -> None:
        self._view = scene.view
        self._bridge = scene.vis.window.bridge
        self._lock = threading.Lock()
        self.legend = legend_html(scene.title, scene.legend, scene.notes)
        page = viewer_page(scene, legend=False)  # one legend: the live one below
        cut = page.rfind("</body>")
        self.page = page[:cut] + f'<div id="exodesign-live">{self.legend}</div>\n{_POLL}\n' \
            + page[cut:]
        self.server = LiveServer(scene, port)
        # Rules added here are matched before the server's own ones (tornado's add_handlers).
        self.server.app.add_handlers(r".*", [(r"/static/", _Page, {"view": self}),
                                             (r"/static/index.html", _Page, {"view": self}),
                                             (r"/legend", _Legend, {"view": self})])
        self.server.start()
        self.updates = 0

    @property
    def url(self) -> str:
        """The page to open in a browser."""
        return self.server.url

    def update(self, scene: Scene) -> None:
        """Show ``scene`` instead (content and legend); safe to call from any thread."""
        frame(scene.vis, self._view)  # the first view: the content stays put
        new_tree = scene.vis.window.bridge.tree
        content = new_tree["meshcat"][ROOT]
        messages = [umsgpack.packb({"type": "delete", "path": f"/meshcat/{ROOT}"})]
        for node in walk(content):
            if node.object is not None:
                messages.append(node.object)
            messages.extend(node.properties)
            if node.transform is not None:
                messages.append(node.transform)
        legend = legend_html(scene.title, scene.legend, scene.notes)
        done = threading.Event()

        def swap() -> None:
            self._bridge.tree["meshcat"][ROOT] = content
            self.legend = legend
            for ws in list(self._bridge.websocket_pool):
                for m in messages:
                    ws.write_message(m, binary=True)
            done.set()

        self.server.call_soon(swap)
        done.wait(timeout=5.0)
        self.updates += 1

    def stop(self) -> None:
        """Stop serving."""
        self.server.stop()


def session_scene(device: Any, side: Any, fit: Any, setting: Any, plan: Any | None,
                  title: str, why_no_plan: str | None = None,
                  warnings: tuple[str, ...] | list[str] = ()) -> Scene:
    """The scene of one refit: the fit and its 95 % ellipsoid, and a plan's "after" device.

    The plan's instructions go into the legend (then ``warnings``); without a plan,
    ``why_no_plan`` says why.
    """
    from exodesign.viz.scenes.fit import fit_scene

    notes = list(plan.instructions) if plan is not None else \
        [f"no recommendation: {why_no_plan or 'the COR is not fully observable'}"]
    notes += [f"warning: {w}" for w in warnings]
    scene = fit_scene(device, side, fit.points, fit.centre, fit.radius, setting=setting,
                      recommended_setting=None if plan is None else plan.setting, title=title,
                      notes=notes)
    centre = np.asarray(fit.centre, dtype=float)
    if np.all(np.isfinite(centre)):
        pose = device.kcf_pose(setting)[side]
        R = np.asarray(pose.rotation)
        add_ellipsoid(scene, R @ centre + np.asarray(pose.translation),
                      R @ np.asarray(fit.covariance, dtype=float) @ R.T)
    return scene
