"""The packaged DAQ log example: a lab's own log layout, generated from the simulator's truth.

``exodesign/data/examples/daq_log.csv`` is what a Lucy-like exoskeleton's data logger might
write: ``;`` delimiters, decimal commas, time in ms, encoder counts and a potentiometer reading
with their gains and offsets, both arms in one file, extra columns and two dropouts (an empty
left-encoder cell and an ``ERR`` in the right potentiometer). ``daq_log_map.toml`` maps it.
Both files are made by :func:`daq_example_texts` from two simulated trials (known CORs,
:data:`DAQ_TRUTH_MM`); ``python -m exodesign.demo.daq_example DIR`` writes them again.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from exodesign._resources import data_dir
from exodesign.device import Device, Side

DAQ_TRUTH_MM: dict[Side, tuple[float, float, float]] = {"right": (12.0, -8.0, 15.0),
                                                        "left": (-6.0, 10.0, -9.0)}
"""The simulated human COR of each arm in its KCF at the centred setting, mm."""
DAQ_SEEDS: dict[Side, int] = {"right": 11, "left": 12}
DAQ_SAMPLES = 600
DAQ_RATE_HZ = 100.0
DEG_PER_COUNT = 360.0 / 4096.0
"""Encoder gain: a 12-bit encoder, 0.087890625 deg per count."""
OFFSETS_DEG = {"right": (-10.5, 3.25), "left": (-7.75, -2.5)}
"""Encoder zero offsets (phi, theta), deg: ``angle = counts * gain + offset``."""
POT_MM_PER_UNIT = 2.0
POT_OFFSET_MM = -1600.0
DROPOUTS = ((57, "enc_l2", ""), (233, "pot_r", "ERR"))
"""(sample index, column, cell text) of the dropouts written into the log."""

MAP_TEXT = f"""# Log map of the example DAQ log (docs/formats.md, "Log maps").
[log]
shoulder = "rigid"        # the example was simulated with a fixed centre (a mock-up)
delimiter = ";"
decimal = ","
time = {{ column = "t [ms]", unit = "ms" }}

[log.right]
phi   = {{ column = "enc_r1", unit = "deg", scale = {DEG_PER_COUNT}, offset = \
{OFFSETS_DEG['right'][0]} }}
theta = {{ column = "enc_r2", unit = "deg", scale = {DEG_PER_COUNT}, offset = \
{OFFSETS_DEG['right'][1]} }}
dl    = {{ column = "pot_r",  unit = "mm",  scale = {POT_MM_PER_UNIT}, offset = {POT_OFFSET_MM} }}

[log.left]
phi   = {{ column = "enc_l1", unit = "deg", scale = {DEG_PER_COUNT}, offset = \
{OFFSETS_DEG['left'][0]} }}
theta = {{ column = "enc_l2", unit = "deg", scale = {DEG_PER_COUNT}, offset = \
{OFFSETS_DEG['left'][1]} }}
dl    = {{ column = "pot_l",  unit = "mm",  scale = {POT_MM_PER_UNIT}, offset = {POT_OFFSET_MM} }}
"""


def _comma(value: float, digits: int) -> str:
    return f"{value:.{digits}f}".replace(".", ",")


def daq_example_texts(device: Device | None = None) -> tuple[str, str]:
    """The example log's text and its map's text (deterministic: fixed seeds).

    Returns:
        ``(log_text, map_text)``.
    """
    from exodesign.simulate import simulate_trial

    dev = device if device is not None else Device.default()
    trials = {s: simulate_trial(dev, s, np.array(DAQ_TRUTH_MM[s]) * 1e-3, seed=DAQ_SEEDS[s],
                                n_samples=DAQ_SAMPLES, rate_hz=DAQ_RATE_HZ) for s in DAQ_TRUTH_MM}
    columns = ["t [ms]", "status", "enc_r1", "enc_r2", "pot_r", "enc_l1", "enc_l2", "pot_l",
               "temp_C"]
    cells: dict[str, list[str]] = {"t [ms]": [_comma(1000.0 * k / DAQ_RATE_HZ + 250.0, 1)
                                              for k in range(DAQ_SAMPLES)],
                                   "status": ["OK"] * DAQ_SAMPLES,
                                   "temp_C": [_comma(31.5 + 0.001 * k, 2)
                                              for k in range(DAQ_SAMPLES)]}
    for side, tag in (("right", "r"), ("left", "l")):
        tr = trials[side]  # type: ignore[index]
        off_phi, off_theta = OFFSETS_DEG[side]
        cells[f"enc_{tag}1"] = [str(int(c)) for c in
                                np.rint((np.degrees(tr.phi) - off_phi) / DEG_PER_COUNT)]
        cells[f"enc_{tag}2"] = [str(int(c)) for c in
                                np.rint((np.degrees(tr.theta) - off_theta) / DEG_PER_COUNT)]
        cells[f"pot_{tag}"] = [_comma(v, 3) for v in
                               (tr.d_l * 1e3 - POT_OFFSET_MM) / POT_MM_PER_UNIT]
    for k, column, text in DROPOUTS:
        cells[column][k] = text
        cells["status"][k] = "DROP"
    lines = ["# Example DAQ log (simulated): exodesign/demo/daq_example.py",
             ";".join(columns)]
    lines += [";".join(cells[c][k] for c in columns) for k in range(DAQ_SAMPLES)]
    return "\n".join(lines) + "\n", MAP_TEXT


def daq_example_paths() -> tuple[Path, Path]:
    """The packaged example log and its map."""
    folder = data_dir() / "examples"
    return folder / "daq_log.csv", folder / "daq_log_map.toml"


def main(argv: list[str] | None = None) -> int:
    """Write the example log and map into a folder (default: the packaged one)."""
    args = sys.argv[1:] if argv is None else argv
    log_path, map_path = daq_example_paths()
    if args:
        log_path, map_path = Path(args[0]) / log_path.name, Path(args[0]) / map_path.name
    log_text, map_text = daq_example_texts()
    log_path.write_text(log_text, encoding="utf-8")
    map_path.write_text(map_text, encoding="utf-8")
    print(f"wrote {log_path} and {map_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
