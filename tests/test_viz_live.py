"""The live view of a session: content and legend replaced while a browser is connected."""

from __future__ import annotations

import asyncio
import urllib.request

import numpy as np
import umsgpack
from tornado.websocket import websocket_connect

from exodesign.viz.scenes.fit import fit_scene
from exodesign.viz.scenes.live import LiveView, add_ellipsoid


def _scene(device, n, title):
    rng = np.random.default_rng(n)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    centre = np.array([0.01, -0.005, 0.02])
    pts = centre + 0.17 * d
    scene = fit_scene(device, "right", pts, centre, 0.17, title=title,
                      notes=[f"instruction for {n} points"])
    pose = device.kcf_pose()["right"]
    add_ellipsoid(scene, pose.rotation @ centre + pose.translation, np.diag([4e-6, 1e-6, 9e-6]))
    return scene


async def _messages(ws, timeout=2.0):
    out = []
    while True:
        try:
            msg = await asyncio.wait_for(ws.read_message(), timeout)
        except TimeoutError:
            return out
        if msg is None:
            return out
        out.append(umsgpack.unpackb(msg))


def test_update_reaches_a_connected_browser(device):
    view = LiveView(_scene(device, 40, "first"), port=0)
    try:
        page = urllib.request.urlopen(view.url, timeout=5).read().decode()
        assert 'id="exodesign-live"' in page and "instruction for 40 points" in page
        assert 'fetch("/legend"' in page

        async def run():
            ws = await websocket_connect(f"ws://127.0.0.1:{view.server.port}/")
            first = await _messages(ws)
            view.update(_scene(device, 80, "second"))
            second = await _messages(ws)
            ws.close()
            return first, second

        first, second = asyncio.run(run())
        delete = {"type": "delete", "path": "/meshcat/exodesign"}
        assert delete not in first and delete in second
        cut = second.index(delete)  # (a slow server may deliver the first scene's tail late)
        first, second = first + second[:cut], second[cut + 1:]
        assert any(m.get("path", "").startswith("/Cameras") for m in first)
        paths = {m["path"] for m in second}
        assert paths and all(p.startswith("/meshcat/exodesign") for p in paths)  # no camera
        assert any("COR 95 % ellipsoid" in p for p in paths)
        legend = urllib.request.urlopen(view.url.replace("/static/", "/legend"),
                                        timeout=5).read().decode()
        assert "instruction for 80 points" in legend and "semi-axes 8.39 × 5.59 × 2.80 mm" \
            in legend.replace("&#x27;", "'")
    finally:
        view.stop()
