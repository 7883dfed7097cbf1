"""Faults, second wave: full and closed outputs, signals, links to nothing, scale, size.

Every failure is one line naming the user's path (never a hidden staging folder), warnings
before a failure are folded into its line, SIGTERM and SIGHUP clean up as Ctrl-C does, folder
outputs follow the output policy through links, uniform axis-weight scaling changes nothing,
and what is too big is refused up front with how to ask for less (docs/input-limits.md,
docs/output-policy.md).
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from hostile import refused

from exodesign import limits
from exodesign.cli import main
from exodesign.cli._guards import Terminated, signals_raise
from exodesign.exceptions import ExodesignError, PopulationError, ResourceError
from exodesign.files import STAGING_PREFIX, Outputs
from exodesign.population import ansur_population
from exodesign.redesign.accommodation import Accommodator
from exodesign.redesign.optimise import optimise_ranges

ROOT = Path(__file__).resolve().parents[1]
AXES = ("height", "width_right", "depth_right", "width_left", "depth_left")


def _cli(*argv: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "exodesign", *argv], env=env,
                            stderr=subprocess.PIPE, text=True, **kw)


def _staging(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob(f"{STAGING_PREFIX}*"))


# --- a full or closed standard output ----------------------------------------------------------

@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
def test_a_full_stdout_is_one_line():
    with open("/dev/full", "w") as full:
        proc = _cli("device", "--json", stdout=full)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err
    assert err.splitlines() == ["exodesign: error: standard output: cannot write (No space "
                                "left on device); the answer is incomplete"]


def test_a_closed_stdout_is_one_line():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(["sh", "-c", f"exec {sys.executable} -m exodesign device --json >&-"],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.splitlines()) == 1 and "standard output" in proc.stderr


def test_stdout_failing_in_process(monkeypatch, capfd):
    class Full:
        def write(self, text):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def flush(self):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(sys, "stdout", Full())
    assert main(["device", "--json"]) == 2
    err = capfd.readouterr().err
    assert err.splitlines() == ["exodesign: error: standard output: cannot write (No space "
                                "left on device); the answer is incomplete"]


# --- a full disk names the user's path; warnings before a failure fold into its line ------------

def _metres_trial(trial_csv: Path) -> Path:
    """The trial with its slide in metres: the fit warns ("slide readings in metres")."""
    head, sep, body = trial_csv.read_text().partition("time_s,phi_deg,theta_deg,dl_mm\n")
    rows = [[float(v) for v in ln.split(",")] for ln in body.splitlines()]
    out = trial_csv.with_name("metres.csv")
    out.write_text(head + sep + "".join(f"{t},{p},{q},{d * 1e-3}\n" for t, p, q, d in rows))
    return out


def test_a_full_disk_names_the_users_path_and_folds_the_warnings(tmp_path, capfd, trial_csv,
                                                                  monkeypatch):
    import exodesign.files as files
    import exodesign.viz.plumbing.static as static

    trial = _metres_trial(trial_csv)
    assert main(["view", str(trial), "--html", str(tmp_path / "ok.html")]) == 0
    assert "slide readings in metres" in capfd.readouterr().err     # the warning, on success

    def full_disk(path, text, force=True):
        def writer(tmp):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
        return files.write_atomic(path, writer, force=force)

    monkeypatch.setattr(static, "write_text_atomic", full_disk)
    out = tmp_path / "scene.html"
    line = refused(capfd, ["view", str(trial), "--html", str(out)], out, tmp_path / "ok.html",
                   words="no space left on device")
    assert f"{out}: cannot write" in line and STAGING_PREFIX not in line
    assert "earlier warning" in line and not _staging(tmp_path)


def test_a_writer_raising_oserror_inside_outputs_names_the_target(tmp_path):
    target = tmp_path / "fig.png"
    outputs = Outputs()
    staged = outputs.file(target, flag="--plot")
    with pytest.raises(ExodesignError) as info, outputs:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(staged))
    assert str(info.value).startswith(f"{target}: cannot write (No space left on device)")
    assert not target.exists() and not _staging(tmp_path)


def test_held_warnings_print_on_success_and_numpy_noise_never(monkeypatch, capfd):
    import exodesign.cli.cmd_device as cmd_device

    real = cmd_device.run

    def noisy(args):
        np.float64(1e300) * np.float64(1e300)       # overflow: numpy's RuntimeWarning
        warnings.warn("something the library says", UserWarning, stacklevel=1)
        return real(args)

    monkeypatch.setattr(cmd_device, "run", noisy)
    assert main(["device"]) == 0
    err = capfd.readouterr().err
    assert err.splitlines() == ["warning: something the library says"]


# --- signals: SIGTERM and SIGHUP clean up like Ctrl-C -----------------------------------------

def test_sigterm_inside_outputs_removes_the_staging(tmp_path):
    outputs = Outputs()
    staged = outputs.file(tmp_path / "x.csv")
    with pytest.raises(Terminated) as info, signals_raise(), outputs:
        staged.write_text("half")
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
    assert info.value.signum == signal.SIGTERM
    assert not (tmp_path / "x.csv").exists() and not _staging(tmp_path)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL      # the handler is put back


def test_a_signal_while_the_staging_is_made_removes_it(tmp_path, monkeypatch):
    # A with-block whose __enter__ raises never reaches __exit__: a signal landing between
    # two of the staging folders (a process preempted right after the first mkdir) must not
    # leave the first behind (the demo's signal test caught it once on a loaded machine).
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
    outputs = Outputs()
    outputs.file(tmp_path / "a" / "x.csv")
    outputs.folder(tmp_path / "b" / "out")
    made: list[Path] = []
    real_mkdir = Path.mkdir

    def mkdir_then_signal(self: Path, *args: object, **kwargs: object) -> None:
        real_mkdir(self, *args, **kwargs)  # type: ignore[arg-type]
        made.append(self)
        if len(made) == 1:
            raise Terminated(signal.SIGTERM)

    monkeypatch.setattr(Path, "mkdir", mkdir_then_signal)
    with pytest.raises(Terminated), outputs:
        pytest.fail("the block must not run")
    monkeypatch.undo()
    assert made and made[0].name.startswith(STAGING_PREFIX)
    assert not _staging(tmp_path)


def test_a_signal_between_the_renames_puts_the_replaced_folder_back(tmp_path, monkeypatch):
    # --force replacing a folder renames the old one aside, then the new one in: a signal
    # between the two must leave the old folder where it was, and no staging behind.
    target = tmp_path / "out"
    target.mkdir()
    (target / "report.md").write_text("before", encoding="utf-8")
    outputs = Outputs(force=True)
    staged = outputs.folder(target, replaceable=lambda folder: True)
    real_replace = os.replace
    calls: list[str] = []

    def replace_then_signal(src: object, dst: object) -> None:
        calls.append(str(dst))
        if len(calls) == 2:  # the new folder's rename into place
            raise Terminated(signal.SIGTERM)
        real_replace(src, dst)  # type: ignore[arg-type]

    with pytest.raises(Terminated), outputs:
        staged.mkdir(exist_ok=True)
        (staged / "report.md").write_text("after", encoding="utf-8")
        monkeypatch.setattr(os, "replace", replace_then_signal)
        outputs.commit()
    monkeypatch.undo()
    assert len(calls) == 3  # aside, (signalled), back
    assert (target / "report.md").read_text(encoding="utf-8") == "before"
    assert not _staging(tmp_path)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_a_signalled_demo_leaves_no_staging(tmp_path, sig):
    proc = _cli("demo", "--out", str(tmp_path / "demo"), cwd=tmp_path,
                stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not _staging(tmp_path) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert _staging(tmp_path), "the demo never started writing"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, err
    assert err.splitlines()[-1].startswith("exodesign: terminated (SIG")
    assert not _staging(tmp_path) and not (tmp_path / "demo").exists()


# --- folder outputs through links -----------------------------------------------------------------

@pytest.mark.parametrize("argv", [["demo", "--out", "{link}"],
                                  ["study", "--ansur", "--n", "30", "--figures", "{link}"],
                                  ["study", "--ansur", "--n", "30", "--export", "{link}"]])
def test_folder_outputs_through_a_link_to_nothing_are_refused(tmp_path, capfd, argv):
    link = tmp_path / "dang"
    link.symlink_to(tmp_path / "nowhere")
    refused(capfd, [a.format(link=link) for a in argv], link, tmp_path,
            words="symbolic link to nothing")
    assert not (tmp_path / "nowhere").exists()
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    refused(capfd, [a.format(link=loop) for a in argv], loop, words="symbolic links")


def test_a_folder_output_through_a_link_to_a_folder_writes_into_it(tmp_path, capfd):
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    assert main(["study", "--ansur", "--n", "30", "--export", str(tmp_path / "link")]) == 0
    capfd.readouterr()
    assert (tmp_path / "link").is_symlink() and any((tmp_path / "real").glob("*.urdf"))


# --- uniform scaling of the axis weights changes nothing --------------------------------------

def test_uniformly_scaled_axis_weights_give_the_same_redesign(device):
    acc = Accommodator(device, ansur_population(n=150, seed=3), 0.010)
    plain = optimise_ranges(acc, 0.95)
    for scale in (1e-300, 1e-150, 1e-9, 1.0, 1e9, 1e150, 1e300):
        d = optimise_ranges(acc, 0.95, axis_weights=np.full(5, scale))
        assert d.ranges.lower.tolist() == plain.ranges.lower.tolist(), scale
        assert d.ranges.upper.tolist() == plain.ranges.upper.tolist(), scale
        assert (d.optimal, d.method) == (plain.optimal, plain.method)
        assert d.cost == pytest.approx(plain.cost * scale, rel=1e-9)
    ratio = optimise_ranges(acc, 0.95, axis_weights=[3e-200, 1e-200, 1e-200, 1e-200, 1e-200])
    again = optimise_ranges(acc, 0.95, axis_weights=[3, 1, 1, 1, 1])
    assert ratio.ranges.upper.tolist() == again.ranges.upper.tolist()
    with pytest.raises(PopulationError, match="differ by more than a factor"):
        optimise_ranges(acc, 0.95, axis_weights=[1e-300, 1, 1, 1, 1e300])


def test_the_cli_weights_scale_free(capfd):
    base = ["study", "--ansur", "--n", "120", "--seed", "2", "--json"]
    answers = []
    for scale in ("1e-300", "1", "1e300"):
        weights = ",".join(f"{a}={scale}" for a in AXES)
        assert main([*base, "--axis-weight", weights]) == 0
        out = json.loads(capfd.readouterr().out)
        answers.append((out["ranges_mm"], out["added_travel_mm"], out["redesign"]["optimal"]))
    assert answers[0] == answers[1] == answers[2]


# --- too big: refused up front, one line, with how to ask for less -----------------------------

def test_a_trial_too_long_to_fit_is_refused_before_parsing(tmp_path, capfd, trial_csv,
                                                           monkeypatch):
    monkeypatch.setattr(limits, "MAX_TRIAL_SAMPLES", 40)
    line = refused(capfd, ["fit", str(trial_csv)], tmp_path, words="60 samples")
    assert "at most 40" in line and "keep every 2th sample" in line
    monkeypatch.setattr(limits, "MAX_TRIAL_SAMPLES", 60)
    assert main(["fit", str(trial_csv)]) == 0
    capfd.readouterr()


def test_the_row_estimate_counts_data_rows_only():
    head = "# side: \"right\"\n# rate_hz: 100\ntime_s,phi_deg,theta_deg,dl_mm\n"
    n = limits.MAX_TRIAL_SAMPLES
    body = "0,1,2,3\n" * n
    limits.check_trial_rows(head + body + "\n# the end\n\n", "t.csv")      # exactly the limit
    with pytest.raises(ResourceError, match=f"t.csv: {n + 1} samples; a fit takes at most"):
        limits.check_trial_rows(head + body + "0,1,2,3\n", "t.csv")


def test_a_population_too_large_is_refused_up_front(tmp_path, capfd, monkeypatch):
    line = refused(capfd, ["study", "--ansur", "--n", str(limits.MAX_STUDY_SUBJECTS + 1)],
                   tmp_path, words="a study takes at most")
    assert "--n" in line
    monkeypatch.setattr(limits, "MAX_STUDY_SUBJECTS", 3)
    pop = tmp_path / "pop.csv"
    pop.write_text("subject,side,x_mm,y_mm,z_mm\n" + "".join(
        f"s{i},right,{i},0,0\n" for i in range(4)))
    refused(capfd, ["study", str(pop)], tmp_path, words="4 subjects; a study takes at most 3")


def test_a_notch_grid_too_fine_is_refused_before_it_is_built(tmp_path, capfd):
    start = time.perf_counter()
    line = refused(capfd, ["study", "--ansur", "--step-mm",
                           "width_right=0.008,depth_right=0.008,width_left=0.008,"
                           "depth_left=0.008", "--time-limit", "15"], tmp_path,
                   words="notch grid is too fine")
    assert "coarser" in line and time.perf_counter() - start < 30
