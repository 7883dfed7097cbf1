"""The live meshcat server: loopback only, serves the legend page and the scene, stops clean."""

from __future__ import annotations

import asyncio
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import tornado.websocket

from exodesign.exceptions import VisualisationError
from exodesign.viz import LiveServer, fit_scene, serve


@pytest.fixture(scope="module")
def scene(device):
    P = device.contact_points("right", np.linspace(0, 1, 40), np.linspace(0, 1.2, 40),
                              np.zeros(40))
    return fit_scene(device, "right", P, np.array([0.01, -0.02, 0.0]), 0.18)


def _scene_messages(port: int) -> int:
    """Connect like a browser and count the scene commands the server sends."""
    async def read() -> int:
        conn = await tornado.websocket.websocket_connect(f"ws://127.0.0.1:{port}/")
        n = 0
        while True:
            try:
                msg = await asyncio.wait_for(conn.read_message(), 1.0)
            except TimeoutError:
                break
            if msg is None:
                break
            n += 1
        conn.close()
        return n
    return asyncio.run(read())


def _commands(scene) -> int:
    from meshcat.servers.tree import walk

    return sum((n.object is not None) + len(n.properties) + (n.transform is not None)
               for n in walk(scene.vis.window.bridge.tree))


def test_server_listens_on_loopback_only_and_sends_the_scene(scene):
    with serve(scene, port=0) as server:
        assert server.addresses == [("127.0.0.1", server.port)]
        assert server.url == f"http://127.0.0.1:{server.port}/static/"
        page = urllib.request.urlopen(server.url, timeout=5).read().decode()
        assert "exodesign-legend" in page and "viewer.connect()" in page
        assert scene.title in page
        js = urllib.request.urlopen(server.url + "main.min.js", timeout=5).read()
        assert len(js) > 100_000
        assert _scene_messages(server.port) == _commands(scene)
        port = server.port
    with pytest.raises(OSError), socket.create_connection(("127.0.0.1", port), timeout=1):
        pass


def test_busy_port_is_a_one_line_error(scene):
    with serve(scene, port=0) as server, pytest.raises(VisualisationError, match="cannot listen"):
        LiveServer(scene, port=server.port)


def _listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp*) in LISTEN state on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.rsplit(":", 1)
            if int(p, 16) == port and state == "0A":
                found.add(addr)
    return found


def test_view_command_serves_on_127_0_0_1_until_ctrl_c(tmp_path, device):
    points = device.contact_points("right", np.linspace(0, 1, 30), np.linspace(0, 1.2, 30),
                                   np.zeros(30)) * 1e3
    csv = tmp_path / "points.csv"
    csv.write_text("x_mm,y_mm,z_mm\n" + "\n".join(",".join(f"{v:.4f}" for v in p)
                                                   for p in points))
    # Ctrl-C as at a terminal: a suite started in the background (a non-interactive shell's
    # `&`) hands its children SIGINT ignored, and Python then installs no KeyboardInterrupt.
    proc = subprocess.Popen([sys.executable, "-m", "exodesign", "view", str(csv), "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and url.endswith("/static/"), url
        port = int(url.split(":")[2].split("/")[0])
        if os.path.exists("/proc/net/tcp"):
            assert _listening_addresses(port) == {"0100007F"}     # 127.0.0.1, nothing else
        page = urllib.request.urlopen(url, timeout=10).read().decode()
        assert "points.csv: COR fit" in page
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "Ctrl-C" in err and "stopped" in err
    time.sleep(0.1)
    assert not _listening_addresses(port)
