"""meshcat, imported in one place without its import-time warning.

meshcat 0.3.2 imports pyzmq's deprecated ``zmq.eventloop.ioloop`` module, which warns on
import; every exodesign module takes meshcat from here so that warning is not shown to users.
"""

from __future__ import annotations

import warnings

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.servers.tree import SceneTree, walk
    from meshcat.servers.zmqserver import (
        VIEWER_ROOT,
        StaticFileHandlerNoCache,
        WebSocketHandler,
        ZMQWebSocketBridge,
    )

__all__ = ["VIEWER_ROOT", "SceneTree", "StaticFileHandlerNoCache", "WebSocketHandler",
           "ZMQWebSocketBridge", "meshcat", "mg", "walk"]
