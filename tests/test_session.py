"""``exodesign session --follow``: a log replayed as it is written (fake clock, no waiting)."""

from __future__ import annotations

import itertools
import json
import types

import numpy as np
import pytest

from exodesign.cli import main
from exodesign.demo.daq_example import DAQ_TRUTH_MM, daq_example_paths
from exodesign.trial import follow as follow_module
from exodesign.trial.follow import LogFollower, follow

LOG, MAP = daq_example_paths()


class Recorder:
    """Writes the example log in chunks (the last line cut in half) as fake time passes."""

    def __init__(self, path, chunk_lines=100, stop_after=None):
        self.path = path
        self.text = LOG.read_text(encoding="utf-8")
        self.pos = 0
        self.chunk = chunk_lines
        self.now = 0.0
        self.stop_after = stop_after
        path.write_text("")

    def clock(self):
        return self.now

    def sleep(self, dt):
        self.now += dt
        if self.stop_after is not None and self.now > self.stop_after:
            raise KeyboardInterrupt
        if self.pos < len(self.text) and round(self.now / dt) % 5 == 0:  # once a second
            end = self.pos
            for _ in range(self.chunk):  # the next chunk_lines lines ...
                nxt = self.text.find("\n", end) + 1
                end = nxt if nxt > 0 else len(self.text)
            nxt = self.text.find("\n", end)
            cut = end + (nxt - end) // 2 if nxt > 0 else end  # ... and half of the one after
            with self.path.open("a", encoding="utf-8") as f:
                f.write(self.text[self.pos:cut])
            self.pos = cut


def test_follow_refits_as_data_arrive_and_ends_when_idle(tmp_path, device):
    from exodesign.cor import fit_trial

    rec = Recorder(tmp_path / "live.csv")
    updates = []
    trial, interrupted = follow(LogFollower(rec.path, MAP, side="right", device=device,
                                            drop_invalid=True),
                                lambda t: fit_trial(t, device), interval=1.0, idle=3.0,
                                on_update=updates.append, clock=rec.clock, sleep=rec.sleep)
    assert not interrupted and trial is not None and trial.n_samples == 599
    counts = [u.n_samples for u in updates]
    assert counts == sorted(counts) and len(set(counts)) >= 5  # refits as the file grows
    assert all(b.elapsed - a.elapsed >= 1.0 - 1e-9 for a, b in itertools.pairwise(updates))
    final = updates[-1].fit
    assert np.linalg.norm(final.centre * 1e3 - DAQ_TRUTH_MM["right"]) < 0.5


def test_cli_session_final_recommendation(tmp_path, monkeypatch, capsys):
    rec = Recorder(tmp_path / "live.csv")
    monkeypatch.setattr(follow_module, "_time",
                        types.SimpleNamespace(monotonic=rec.clock, sleep=rec.sleep))
    assert main(["session", "--follow", str(rec.path), "--map", str(MAP), "--side", "left",
                 "--drop-invalid", "--idle", "2", "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["interrupted"] is False and out["fit"]["n_points"] == 599
    assert np.linalg.norm(np.array(out["fit"]["cor_mm"]) - DAQ_TRUTH_MM["left"]) < 0.5
    direct = main(["adjust", "--cor-mm=" + ",".join(map(str, out["fit"]["cor_mm"])),
                   "--side", "left", "--json"])
    assert direct == 0
    assert json.loads(capsys.readouterr().out)["setting_mm"] == out["setting_mm"]
    assert "\r" in captured.err and "samples  COR [" in captured.err


def test_cli_session_ctrl_c_and_bad_rows(tmp_path, monkeypatch, capsys):
    rec = Recorder(tmp_path / "live.csv", stop_after=4.5)
    monkeypatch.setattr(follow_module, "_time",
                        types.SimpleNamespace(monotonic=rec.clock, sleep=rec.sleep))
    assert main(["session", "--follow", str(rec.path), "--map", str(MAP), "--side", "right",
                 "--json", "--drop-invalid"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["interrupted"] is True and 300 <= out["fit"]["n_points"] < 599
    rec = Recorder(tmp_path / "live2.csv")
    monkeypatch.setattr(follow_module, "_time",
                        types.SimpleNamespace(monotonic=rec.clock, sleep=rec.sleep))
    assert main(["session", "--follow", str(rec.path), "--map", str(MAP), "--side", "right",
                 "--idle", "2", "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "row 236" in captured.err.splitlines()[-1]
    assert "waiting:" in captured.err


@pytest.mark.parametrize("bad,message", [(["--idle", "0"], "--idle"),
                                         (["--side", "up"], "--side")])
def test_cli_session_bad_flags(tmp_path, capsys, bad, message):
    argv = ["session", "--follow", str(tmp_path / "x.csv"), "--map", str(MAP), "--side",
            "right", *bad]
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_cli_session_live_view(tmp_path, monkeypatch, capsys):
    from exodesign.viz.scenes import live as live_module

    rec = Recorder(tmp_path / "live.csv")
    monkeypatch.setattr(follow_module, "_time",
                        types.SimpleNamespace(monotonic=rec.clock, sleep=rec.sleep))
    seen = []

    class Spy(live_module.LiveView):
        def update(self, scene):
            seen.append((scene.title, list(scene.notes)))
            super().update(scene)

    monkeypatch.setattr(live_module, "LiveView", Spy)
    assert main(["session", "--follow", str(rec.path), "--map", str(MAP), "--side", "right",
                 "--drop-invalid", "--idle", "2", "--view", "--port", "0", "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert "live view on http://127.0.0.1:" in captured.err
    assert len(seen) >= 4 and "(599 samples)" in seen[-1][0]
    assert any(out["instructions"][0] in note for note in seen[-1][1])


def test_the_follower_keeps_the_readers_warnings_and_passes_others_on(tmp_path, device,
                                                                     monkeypatch):
    import warnings

    from exodesign.trial import TrialWarning

    path = tmp_path / "live.csv"
    path.write_text(LOG.read_text(encoding="utf-8"), encoding="utf-8")
    real = follow_module.parse_log

    def noisy(*args, **kwargs):
        warnings.warn("2 rows dropped", TrialWarning, stacklevel=2)
        warnings.warn("overflow in a reader's helper", RuntimeWarning, stacklevel=2)
        return real(*args, **kwargs)

    monkeypatch.setattr(follow_module, "parse_log", noisy)
    follower = LogFollower(path, MAP, side="right", device=device, drop_invalid=True)
    with pytest.warns(RuntimeWarning, match="overflow in a reader's helper"):
        follower.read()
    assert "2 rows dropped" in follower.warnings
    assert not any("overflow" in w for w in follower.warnings)
