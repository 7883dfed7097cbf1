"""studies/mocap_validation.py --quick: runs, stable bytes, plausible numbers."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

STUDY = Path(__file__).resolve().parents[1] / "studies" / "mocap_validation.py"


def _run(out: Path) -> str:
    spec = importlib.util.spec_from_file_location("study_mocap_validation", STUDY)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    assert module.main(["--quick", "--out", str(out)]) == 0
    return (out / "mocap_validation.md").read_text()


def test_quick_run_is_deterministic_and_plausible(tmp_path):
    a = _run(tmp_path / "a")
    assert a == _run(tmp_path / "b")
    synth = dict(re.findall(r"^\| ([^|]+?) \| ([0-9.]+) \| [0-9.]+ \|$", a, flags=re.M))
    assert float(synth["no noise"]) < 1e-3
    assert float(synth["0.5 mm marker noise"]) < 1.0
    skin = float(synth["0.5 mm noise + 8 mm skin motion"])
    assert 0.5 < skin < 10.0
    row = next(ln for ln in a.splitlines() if ln.startswith("| 5 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    fit_err, score_err = (float(c.split(" ± ")[0]) for c in cells[1:3])
    assert fit_err < 0.5 and 0.3 < score_err < 10.0
