"""The live meshcat server of a scene, listening on 127.0.0.1 only.

meshcat's own server (``meshcat.servers.zmqserver``) starts a separate process, opens a
ZeroMQ socket for the scene commands and a web server that tornado binds on every interface.
Here the scene tree already lives in this process (:mod:`exodesign.viz.plumbing.window`), so
the server is just meshcat's web application — its viewer files and its websocket handler,
which sends the scene tree to each browser that connects — served by tornado on a socket bound
to the loopback address. Nothing else listens. The page at ``/static/`` is meshcat's viewer
page with the scene's title and legend.
"""

from __future__ import annotations

import asyncio
import socket
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import tornado.httpserver
import tornado.netutil
import tornado.web

from exodesign.exceptions import VisualisationError
from exodesign.viz.plumbing._meshcat import VIEWER_ROOT, StaticFileHandlerNoCache, WebSocketHandler
from exodesign.viz.plumbing.static import decorate
from exodesign.viz.scenes.scene import Scene

HOST = "127.0.0.1"
#: First port tried when none is asked for (meshcat's own default web port).
DEFAULT_PORT = 7000
PORT_ATTEMPTS = 100


class _PageHandler(tornado.web.RequestHandler):
    """Serves the viewer page (meshcat's ``index.html`` with the scene's legend)."""

    def initialize(self, page: str) -> None:
        self.page = page

    def get(self) -> None:
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Cache-Control", "no-store")
        self.write(self.page)


class QuietWebSocketHandler(WebSocketHandler):
    """meshcat's websocket handler without its ``opened:``/``closed:`` lines on stderr.

    Those lines would land in the middle of a session's progress line; the handler does the
    same as meshcat's otherwise (the bridge's pool, the scene sent on open).
    """

    def open(self) -> None:
        """Join the bridge's pool and receive the scene."""
        self.bridge.websocket_pool.add(self)
        self.bridge.send_scene(self)

    def on_close(self) -> None:
        """Leave the bridge's pool."""
        self.bridge.websocket_pool.discard(self)


def _quiet_log(handler: Any) -> None:
    """Tornado's request log, off: a live view must not write to the terminal it shares."""


def viewer_page(scene: Scene, *, legend: bool = True) -> str:
    """The viewer page of meshcat (it connects back over a websocket), with the legend.

    ``legend=False``: without it (a live view brings its own, which it refreshes).
    """
    index = (Path(VIEWER_ROOT) / "index.html").read_text(encoding="utf-8")
    return decorate(index, scene.title, scene.legend, scene.notes, with_legend=legend)


def _bind(port: int | None) -> list[socket.socket]:
    if port is not None:
        try:
            return tornado.netutil.bind_sockets(port, address=HOST)
        except OSError as exc:
            raise VisualisationError(f"cannot listen on {HOST}:{port} ({exc.strerror})") from exc
    for p in range(DEFAULT_PORT, DEFAULT_PORT + PORT_ATTEMPTS):
        try:
            return tornado.netutil.bind_sockets(p, address=HOST)
        except OSError:
            continue
    raise VisualisationError(f"no free port on {HOST} in {DEFAULT_PORT}.."
                             f"{DEFAULT_PORT + PORT_ATTEMPTS - 1}; pass a port")


class LiveServer:
    """A live meshcat viewer of ``scene`` on ``http://127.0.0.1:<port>/static/``.

    The socket is bound when the server is made (so :attr:`url` is known and a busy port is
    an error right away); :meth:`serve_forever` or :meth:`start` then serves it. Do not change
    the scene from another thread while it is served.

    Args:
        scene: the scene to serve.
        port: the TCP port; ``None`` tries 7000, 7001, …; 0 lets the system choose.

    Raises:
        VisualisationError: the port is busy, or no port is free.
    """

    def __init__(self, scene: Scene, port: int | None = None) -> None:
        window: Any = scene.vis.window
        if not hasattr(window, "bridge"):
            raise VisualisationError("only scenes drawn in exodesign's in-process window can "
                                     "be served")
        self.scene = scene
        self.app = tornado.web.Application([
            (r"/static/", _PageHandler, {"page": viewer_page(scene)}),
            (r"/static/index.html", _PageHandler, {"page": viewer_page(scene)}),
            (r"/static/(.*)", StaticFileHandlerNoCache, {"path": VIEWER_ROOT}),
            (r"/", QuietWebSocketHandler, {"bridge": window.bridge}),
        ], log_function=_quiet_log)
        self._sockets = _bind(port)
        self.port: int = int(self._sockets[0].getsockname()[1])
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()

    @property
    def url(self) -> str:
        """The page to open in a browser."""
        return f"http://{HOST}:{self.port}/static/"

    @property
    def addresses(self) -> list[tuple[str, int]]:
        """The local addresses the server listens on (all loopback)."""
        return [s.getsockname()[:2] for s in self._sockets]

    def _serve(self) -> None:
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        self._loop = loop
        server = tornado.httpserver.HTTPServer(self.app)
        server.add_sockets(self._sockets)
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            server.stop()
            loop.run_until_complete(server.close_all_connections())
            loop.close()
            self._loop = None

    def serve_forever(self) -> None:
        """Serve on this thread until interrupted (Ctrl-C raises ``KeyboardInterrupt``)."""
        self._serve()

    def start(self) -> LiveServer:
        """Serve on a background thread; returns once the server accepts connections."""
        if self._thread is not None:
            raise VisualisationError("the server is already running")
        self._thread = threading.Thread(target=self._serve, name="exodesign-view", daemon=True)
        self._thread.start()
        self._ready.wait()
        return self

    def call_soon(self, callback: Any) -> None:
        """Run ``callback()`` on the server's event loop (thread-safe; the server must run)."""
        loop = self._loop
        if loop is None:
            raise VisualisationError("the server is not running")
        loop.call_soon_threadsafe(callback)

    def stop(self) -> None:
        """Stop a server started with :meth:`start` and close its socket."""
        loop, thread = self._loop, self._thread
        if loop is not None and thread is not None:
            loop.call_soon_threadsafe(loop.stop)
            thread.join()
        self._thread = None
        for s in self._sockets:
            s.close()


@contextmanager
def serve(scene: Scene, port: int | None = None) -> Iterator[LiveServer]:
    """Serve ``scene`` live on a background thread for the duration of a ``with`` block."""
    server = LiveServer(scene, port).start()
    try:
        yield server
    finally:
        server.stop()
