"""The Savitzky–Golay smoothing of the slide path equals SciPy's, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_filter

from exodesign.cor.savgol import savgol_smooth


@pytest.mark.parametrize("n", [5, 9, 64, 301, 1000, 4321])
@pytest.mark.parametrize("order", [2, 3])
def test_equals_scipy_bit_for_bit(n: int, order: int) -> None:
    rng = np.random.default_rng(n + order)
    k = max(2, n // 100)  # the half-window slide_velocity uses
    for scale in (1e-4, 0.3, 50.0):
        path = np.cumsum(rng.normal(size=n)) * scale + rng.normal()
        assert np.array_equal(savgol_smooth(path, 2 * k + 1, order),
                              savgol_filter(path, 2 * k + 1, order))


def test_keeps_a_cubic_exactly_and_smooths_noise() -> None:
    t = np.linspace(-1.0, 1.0, 200)
    cubic = 0.3 - t + 2.0 * t**3
    assert np.allclose(savgol_smooth(cubic, 11, 3), cubic, atol=1e-12)
    noisy = cubic + np.random.default_rng(1).normal(scale=0.01, size=t.size)
    assert np.std(savgol_smooth(noisy, 21, 3) - cubic) < 0.6 * np.std(noisy - cubic)


@pytest.mark.parametrize("window", [4, 3, 301])
def test_refuses_an_even_short_or_long_window(window: int) -> None:
    with pytest.raises(ValueError, match="odd window"):
        savgol_smooth(np.zeros(300), window, 3)


def test_the_fit_path_does_not_import_scipy_signal() -> None:
    import subprocess
    import sys

    code = ("import sys, numpy as np\nfrom exodesign.cor.selfcal import slide_velocity\n"
            "t = np.arange(500) * 0.01\nslide_velocity(np.sin(t), t)\n"
            "print('scipy.signal' in sys.modules, 'scipy.stats' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.split() == ["False", "False"]
