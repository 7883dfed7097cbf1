"""An in-process meshcat window: a scene tree kept in memory, no server, no sockets.

``meshcat.Visualizer(window=...)`` normally talks over ZeroMQ to a server process that keeps
the scene tree and answers ``static_html()``. :class:`SceneWindow` hands every command straight
to meshcat's own bridge object (``ZMQWebSocketBridge.handle_zmq``) in this process instead, so
meshcat's ``static_html()`` works with nothing listening anywhere, and the same tree can later
be served live (:mod:`exodesign.viz.plumbing.server`).

meshcat names every geometry and material with a time-based UUID; the window renames them in
order of first appearance, so the same scene gives the same bytes every time.
"""

from __future__ import annotations

import re
from typing import Any

import umsgpack

from exodesign.viz.plumbing._meshcat import SceneTree, ZMQWebSocketBridge, meshcat

_UUID = re.compile(r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$")


class _Reply:
    """Stands in for the bridge's ZeroMQ reply socket: keeps the last reply."""

    def __init__(self) -> None:
        self.last = b""

    def send(self, data: bytes) -> None:
        self.last = data


class SceneBridge(ZMQWebSocketBridge):
    """meshcat's bridge without its sockets: the scene tree plus the websocket pool.

    Only :meth:`handle_zmq`, :meth:`send_scene` and :meth:`make_app` of the parent are used;
    the live server (:mod:`exodesign.viz.plumbing.server`) adds the listening socket itself.
    """

    def __init__(self) -> None:  # the parent binds sockets: not called on purpose
        self.host = "127.0.0.1"
        self.websocket_pool: set[Any] = set()
        self.tree = SceneTree()
        self.zmq_socket = _Reply()

    def command(self, frames: list[bytes]) -> bytes:
        """Handle one command (as the server would from ZeroMQ) and return its reply."""
        self.handle_zmq(frames)
        return self.zmq_socket.last


class SceneWindow:
    """A meshcat window whose scene lives in this process (see the module docstring)."""

    def __init__(self) -> None:
        self.bridge = SceneBridge()
        self.web_url: str | None = None
        self.zmq_url: str | None = None
        self._names: dict[str, str] = {}

    def _stable(self, obj: Any) -> Any:
        """Replace meshcat's random UUIDs by stable ones, consistently across commands."""
        if isinstance(obj, dict):
            return {k: self._stable(v) for k, v in obj.items()}
        if isinstance(obj, list):
            return [self._stable(v) for v in obj]
        if isinstance(obj, str) and _UUID.match(obj):
            if obj not in self._names:
                self._names[obj] = f"00000000-0000-4000-8000-{len(self._names) + 1:012x}"
            return self._names[obj]
        return obj

    def send(self, command: Any) -> None:
        """Apply one meshcat command (``SetObject``, ``SetTransform``, …) to the scene tree."""
        data = self._stable(command.lower())
        reply = self.bridge.command([data["type"].encode("utf-8"), data["path"].encode("utf-8"),
                                     umsgpack.packb(data)])
        if reply != b"ok":
            raise RuntimeError(f"meshcat rejected a {data['type']} command: {reply!r}")

    def get_scene(self) -> str:
        """The self-contained static HTML of the current scene, made by meshcat's bridge."""
        return self.bridge.command([b"get_scene"]).decode("utf-8")

    def close(self) -> None:
        """Nothing to close: there is no server."""


def visualizer() -> meshcat.Visualizer:
    """A ``meshcat.Visualizer`` drawing into a fresh in-process :class:`SceneWindow`."""
    return meshcat.Visualizer(window=SceneWindow())
