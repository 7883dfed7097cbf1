"""Render an HTML file to a PNG with headless Chromium (software WebGL, no display).

Used for the scene pictures in ``docs/`` and by the browser test. Chromium runs with a fresh
profile in a temporary folder, no network services, and SwiftShader for WebGL, so it works on
a headless CI machine; ``--virtual-time-budget`` lets the page's scripts and data URLs finish
before the screenshot is taken.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from exodesign.exceptions import VisualisationError

if TYPE_CHECKING:
    from exodesign.viz.scenes.scene import Scene

#: Executables tried in order (Debian's package installs ``chromium``).
CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
    "--mute-audio",
)


def find_chromium() -> str | None:
    """Path of a Chromium executable (``$EXODESIGN_CHROMIUM`` first), or ``None``."""
    env = os.environ.get("EXODESIGN_CHROMIUM")
    if env and shutil.which(env):
        return shutil.which(env)
    for name in CANDIDATES:
        found = shutil.which(name)
        if found:
            return found
    return None


def render_png(html: str | Path, png: str | Path, *, width: int = 1200, height: int = 900,
               budget_ms: int = 6000, timeout_s: float = 120.0) -> Path:
    """Screenshot ``html`` (a local file) as ``png`` at ``width`` × ``height`` pixels.

    Raises:
        VisualisationError: no Chromium, the file is missing, or Chromium fails or times out.
    """
    exe = find_chromium()
    if exe is None:
        raise VisualisationError("no Chromium found (install Debian's 'chromium' package or set "
                                 "EXODESIGN_CHROMIUM)")
    source = Path(html).resolve()
    if not source.is_file():
        raise VisualisationError(f"{source}: no such HTML file")
    target = Path(png).resolve()
    with tempfile.TemporaryDirectory(prefix="exodesign-chromium-") as profile:
        shot = Path(profile) / "shot.png"
        cmd = [exe, *FLAGS, f"--user-data-dir={profile}/profile", f"--screenshot={shot}",
               f"--window-size={width},{height}", f"--virtual-time-budget={budget_ms}",
               source.as_uri()]
        try:
            run = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                                 check=False, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired as exc:
            raise VisualisationError(f"chromium took more than {timeout_s:g} s to render "
                                     f"{source}") from exc
        if run.returncode != 0 or not shot.is_file():
            last = (run.stderr.strip().splitlines() or ["no message"])[-1]
            raise VisualisationError(f"chromium could not render {source} (exit "
                                     f"{run.returncode}): {last}")
        try:
            shutil.move(str(shot), str(target))
        except OSError as exc:
            raise VisualisationError(f"{target}: cannot write ({exc.strerror})") from exc
    return target


def scene_png(scene: Scene, png: str | Path, *, width: int = 1200, height: int = 900,
              legend: bool = True) -> Path:
    """Screenshot a scene (its static HTML, legend included) as ``png``.

    Raises:
        VisualisationError: as :func:`render_png`.
    """
    with tempfile.TemporaryDirectory(prefix="exodesign-scene-") as folder:
        html = scene.write_html(Path(folder) / "scene.html", legend=legend)
        return render_png(html, png, width=width, height=height)
