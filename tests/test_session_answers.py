"""``exodesign session`` answers in full (issue 21): warnings, SD and verdict, one legend."""

from __future__ import annotations

import asyncio
import json
import types

import numpy as np
import tornado.websocket
from test_session import MAP, Recorder

from exodesign.cli import main
from exodesign.cli.cmd_session import _progress
from exodesign.trial import follow as follow_module


def _replay(tmp_path, monkeypatch, name="live.csv"):
    rec = Recorder(tmp_path / name)
    monkeypatch.setattr(follow_module, "_time",
                        types.SimpleNamespace(monotonic=rec.clock, sleep=rec.sleep))
    return rec


def test_session_keeps_reader_warnings_and_ends_with_sd_and_verdict(tmp_path, monkeypatch,
                                                                    capsys):
    rec = _replay(tmp_path, monkeypatch)
    assert main(["session", "--follow", str(rec.path), "--map", str(MAP), "--side", "right",
                 "--drop-invalid", "--idle", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # the example log has one bad row (line 236): the reader's warning must survive
    assert any("dropped 1 of 600 rows" in w for w in out["warnings"]), out["warnings"]
    rec = _replay(tmp_path, monkeypatch, "text.csv")
    assert main(["session", "--follow", str(rec.path), "--map", str(MAP), "--side", "right",
                 "--drop-invalid", "--idle", "2"]) == 0
    captured = capsys.readouterr()
    last = captured.out.strip().splitlines()[-1]
    # The log states no rigid shoulder: a human's, whose migration form widens the SD and the
    # verdict names (docs/cor.md); what matters here is that the line carries both.
    assert last.startswith("final fit: COR [") and "SD [" in last
    assert any(f"verdict {word}" in last for word in ("good", "doubtful", "unusable"))
    assert "nan" not in (captured.out + captured.err).lower()
    assert "dropped 1 of 600 rows" in captured.err


def test_progress_line_never_prints_nan():
    fit = types.SimpleNamespace(to_json=lambda: {
        "cor_mm": [1.0, None, 2.0], "cor_sd_mm": [None, None, None], "misalignment_mm": None,
        "quality": {"verdict": "unusable"}})
    line = _progress(types.SimpleNamespace(elapsed=1.0, n_samples=40, fit=fit, error=None))
    assert "nan" not in line.lower() and "SD not determined" in line and "unusable" in line


def test_session_html_has_the_live_instructions_and_ellipsoid(tmp_path, monkeypatch, capsys):
    rec = _replay(tmp_path, monkeypatch)
    html = tmp_path / "session.html"
    assert main(["session", "--follow", str(rec.path), "--map", str(MAP), "--side", "right",
                 "--drop-invalid", "--idle", "2", "--html", str(html), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    page = html.read_text(encoding="utf-8")
    import html as html_module

    for step in out["instructions"]:
        assert html_module.escape(step) in page
    assert "COR 95 % ellipsoid" in page
    assert page.count('id="exodesign-legend"') == 1


def test_live_view_has_one_legend_and_keeps_server_lines_off_stderr(device, capfd):
    from exodesign.cor import fit_trial
    from exodesign.simulate import simulate_trial
    from exodesign.viz.scenes.live import LiveView, session_scene

    fit = fit_trial(simulate_trial(device, "right", np.array([0.01, 0.0, 0.0]), seed=1,
                                   n_samples=300), device)
    scene = session_scene(device, "right", fit, device.centred_setting(), None, "live test")
    view = LiveView(scene, port=0)
    try:
        assert view.page.count('id="exodesign-legend"') == 1
        capfd.readouterr()

        async def visit() -> None:
            ws = await tornado.websocket.websocket_connect(view.url.replace(
                "http", "ws").replace("/static/", "/"))
            await ws.read_message()  # the scene arrives
            ws.close()
            await asyncio.sleep(0.2)

        asyncio.run(visit())
    finally:
        view.stop()
    err = capfd.readouterr().err
    assert "opened:" not in err and "closed:" not in err


def test_session_refuses_to_instruct_from_an_unusable_final_fit(tmp_path, device, capsys):
    from exodesign.simulate import simulate_trial

    trial = simulate_trial(device, "right", np.array([10e-3, -5e-3, 12e-3]), protocol="spiral",
                           errors="correlated", seed=3, n_samples=1000, half_angle_deg=8.0)
    log = tmp_path / "short.csv"
    rows = ["t_s,phi_deg,theta_deg,dl_mm"] + [
        f"{t:.4f},{np.degrees(p):.6f},{np.degrees(q):.6f},{d * 1e3:.6f}"
        for t, p, q, d in zip(trial.time, trial.phi, trial.theta, trial.d_l, strict=True)]
    log.write_text("\n".join(rows) + "\n", encoding="utf-8")
    log_map = tmp_path / "map.toml"
    log_map.write_text('[log]\ndelimiter = ","\ntime = { column = "t_s", unit = "s" }\n'
                       '[log.right]\nphi = { column = "phi_deg", unit = "deg" }\n'
                       'theta = { column = "theta_deg", unit = "deg" }\n'
                       'dl = { column = "dl_mm", unit = "mm" }\n', encoding="utf-8")
    argv = ["session", "--follow", str(log), "--map", str(log_map), "--side", "right",
            "--idle", "0.2", "--interval", "0.1"]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.strip().splitlines()
    assert err[-2].startswith("final fit: COR [") and "verdict unusable" in err[-2]
    assert "fit verdict 'unusable'" in err[-1] and "--accept-unusable" in err[-1]
    assert main([*argv, "--accept-unusable", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert any("accepted on request" in w for w in out["warnings"])
