"""Hostile but realistic input through the command line, and property tests of the readers.

Every refusal must be: exit status 2, exactly one line on stderr (captured at the file
descriptor, so the URDF parser's own C-level output counts too), no "internal error" or
traceback, and nothing at any output path changed (bytes, permissions, kind of file).
"""

from __future__ import annotations

import os
import stat
import warnings
from pathlib import Path

import numpy as np
import pytest
from hostile import refused
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exodesign.cli import main
from exodesign.device import Device
from exodesign.exceptions import DeviceError, OutputError, PopulationError
from exodesign.files import Outputs
from exodesign.population import Population, ansur_population, read_population_csv
from exodesign.population.model import MAX_COR_MM
from exodesign.redesign.accommodation import Accommodator
from exodesign.redesign.optimise import optimise_ranges

ROOT = Path(__file__).resolve().parents[1]
SPEC = (ROOT / "urdf" / "lucy_like.toml").read_text(encoding="utf-8")
URDF = (ROOT / "urdf" / "lucy_like.urdf").read_text(encoding="utf-8")
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[
    HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


SIM = ["simulate", "--cor-mm=10,0,0", "--side", "right", "--n-samples", "40"]


# --- outputs: what is there is never destroyed ------------------------------------------------

def test_existing_file_needs_force_and_keeps_its_mode(tmp_path, capfd, trial_csv):
    refused(capfd, [*SIM, "--out", str(trial_csv)], trial_csv, words="--force")
    os.chmod(trial_csv, 0o600)
    assert main([*SIM, "--out", str(trial_csv), "--force", "--seed", "4"]) == 0
    capfd.readouterr()
    assert stat.S_IMODE(trial_csv.stat().st_mode) == 0o600
    assert '# truth.seed: 4' in trial_csv.read_text()


def test_non_regular_and_read_only_targets_are_refused_even_with_force(tmp_path, capfd,
                                                                      trial_csv):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    refused(capfd, [*SIM, "--out", str(fifo), "--force"], fifo, words="FIFO")
    refused(capfd, [*SIM, "--out", str(tmp_path), "--force"], tmp_path, words="folder")
    os.chmod(trial_csv, 0o444)
    refused(capfd, [*SIM, "--out", str(trial_csv), "--force"], trial_csv, words="read-only")
    if Path("/dev/null").exists():
        refused(capfd, [*SIM, "--out", "/dev/null", "--force"], Path("/dev/null"),
                words="device")
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    refused(capfd, [*SIM, "--out", str(ro / "x.csv")], ro, words="read-only")
    refused(capfd, [*SIM, "--out", str(tmp_path / "missing" / "x.csv")], tmp_path,
            words="does not exist")
    refused(capfd, [*SIM, "--out", str(tmp_path / "a\nb.csv")], tmp_path,
            words="control character")


def test_symlinks_are_written_through(tmp_path, capfd, trial_csv):
    link = tmp_path / "link.csv"
    link.symlink_to(trial_csv.name)
    refused(capfd, [*SIM, "--out", str(link)], link, words="exists")
    assert main([*SIM, "--out", str(link), "--force", "--seed", "9"]) == 0
    capfd.readouterr()
    assert link.is_symlink() and '# truth.seed: 9' in trial_csv.read_text()
    dangling = tmp_path / "dangling.csv"
    dangling.symlink_to("nowhere/x.csv")
    refused(capfd, [*SIM, "--out", str(dangling), "--force"], dangling, words="link")


def test_multi_file_outputs_are_all_checked_before_any_is_written(tmp_path, capfd):
    export, figures, existing = tmp_path / "e", tmp_path / "f", tmp_path / "file"
    existing.write_text("mine\n")
    study = ["study", "--ansur", "--n", "20"]
    refused(capfd, [*study, "--export", str(export), "--save-population",
                    str(tmp_path / "missing" / "p.csv")], export, tmp_path, words="missing")
    refused(capfd, [*study, "--figures", str(existing)], existing, words="expected a folder")
    refused(capfd, [*study, "--export", str(export), "--figures", str(figures),
                    "--save-population", str(existing)], export, figures, existing,
            words="exists")
    refused(capfd, ["demo", "--out", str(existing)], existing, words="expected a folder")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me\n")
    refused(capfd, ["demo", "--out", str(mine)], mine, words="--force")
    refused(capfd, ["demo", "--out", str(mine), "--force"], mine, words="did not write")


def test_view_html_is_not_overwritten(tmp_path, capfd, trial_csv):
    html = tmp_path / "v.html"
    html.write_text("<p>mine</p>")
    refused(capfd, ["view", str(trial_csv), "--html", str(html)], html, words="--force")


def test_a_folder_output_is_replaced_whole_or_not_at_all(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "report.md").write_text("old\n")
    with pytest.raises(OutputError, match="--force"):
        Outputs().folder(out)
    outputs = Outputs(force=True)
    stage = outputs.folder(out, replaceable=lambda p: True)
    with pytest.raises(KeyboardInterrupt), outputs:
        (stage / "report.md").write_text("half\n")
        raise KeyboardInterrupt        # interrupted: the old folder is untouched
    assert (out / "report.md").read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    outputs = Outputs(force=True)
    stage = outputs.folder(out, replaceable=lambda p: True)
    with outputs:
        (stage / "results.json").write_text("{}\n")
        outputs.commit()
    assert sorted(p.name for p in out.iterdir()) == ["results.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


# --- bad numbers, too much memory, stray warnings ---------------------------------------------

@pytest.mark.parametrize("argv, words", [
    (["fit", "{t}", "--l-init-mm", "1e308"], "at most"),
    (["view", "{t}", "--l-init-mm", "1e308", "--html", "{d}/v.html"], "at most"),
    (["simulate", "--cor-mm=1,0,0", "--side", "right", "--out", "{d}/a.csv",
      "--n-samples", "100000000000000"], "memory"),
    (["bounds", "--cor-mm=10,0,0", "--n-samples", "1000000000000"], "memory"),
    (["study", "--ansur", "--n", "1000000000"], "a study takes at most"),
    (["simulate", "--cor-mm=1e308,0,0", "--side", "right", "--out", "{d}/b.csv"], "1 km"),
    (["simulate", "--cor-mm=1,0,0", "--side", "right", "--out", "{d}/c.csv",
      "--rate-hz", "1e-308"], "rate_hz"),
    (["simulate", "--cor-mm=1,0,0", "--side", "right", "--out", "{d}/c.csv",
      "--rate-hz", "1e308"], "rate_hz"),
    (["bounds", "--cor-mm=1e308,0,0"], "1 km"),
    (["adjust", "--cor-mm=1e308,0,0", "--side", "right"], "1 km"),
    (["study", "--ansur", "--n", "20", "--scatter-mm", "1e308"], "scatter"),
    (["study", "--ansur", "--n", "20", "--max-extension-mm", "1e308"], "at most"),
])
def test_absurd_numbers_are_one_line_refusals(tmp_path, capfd, trial_csv, argv, words):
    argv = [a.format(t=trial_csv, d=tmp_path) for a in argv]
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a RuntimeWarning would also fail the test
        refused(capfd, argv, tmp_path, words=words)


def test_bad_numbers_in_files(tmp_path, capfd, trial_csv):
    text = trial_csv.read_text()
    lines = text.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("# l_init_mm:"))
    lines[at] = "# l_init_mm: 1e308"
    bad = tmp_path / "linit.csv"
    bad.write_text("\n".join(lines) + "\n")
    for argv in (["fit", str(bad)], ["adjust", "--trial", str(bad), "--side", "right"]):
        refused(capfd, argv, bad, words="l_init_mm")
    rng = np.random.default_rng(0)
    d = rng.normal(size=(40, 3))
    pts = 1e300 + 100 * d / np.linalg.norm(d, axis=1)[:, None]
    huge = tmp_path / "pts.csv"
    np.savetxt(huge, pts, delimiter=",", header="x_mm,y_mm,z_mm", comments="")
    refused(capfd, ["fit", str(huge)], huge, words="unit mistake")
    pop = tmp_path / "pop.csv"
    pop.write_text("subject,side,x_mm,y_mm,z_mm\na,right,1e300,0,0\na,left,0,0,0\n")
    refused(capfd, ["study", str(pop), "--json"], pop, words="torso")


def test_cr_only_line_ends_read_as_any_other(tmp_path, capfd, trial_csv):
    cr = tmp_path / "cr.csv"
    cr.write_bytes(trial_csv.read_bytes().replace(b"\n", b"\r"))
    assert main(["fit", str(trial_csv), "--json"]) == 0
    lf_out = capfd.readouterr().out.replace(str(trial_csv), "FILE")
    assert main(["fit", str(cr), "--json"]) == 0
    assert capfd.readouterr().out.replace(str(cr), "FILE") == lf_out


# --- device files -----------------------------------------------------------------------------

def _device(tmp_path: Path, spec: str | bytes = SPEC, urdf: str = URDF) -> Path:
    (tmp_path / "lucy_like.urdf").write_text(urdf, encoding="utf-8")
    path = tmp_path / "lucy_like.toml"
    if isinstance(spec, bytes):
        path.write_bytes(spec)
    else:
        path.write_text(spec, encoding="utf-8")
    return path


BAD_URDF = {
    "huge limit": (('lower="-0.030" upper="0.030"', 'lower="-1e308" upper="0.030"'), "finite"),
    "nan limit": (('lower="-1.0472" upper="2.3562"', 'lower="nan" upper="2.3562"'), "finite"),
    "inf limit": (('lower="-1.0472" upper="2.3562"', 'lower="-1.0472" upper="inf"'), "finite"),
    "inverted measurement joint": (('lower="-1.0472" upper="2.3562"',
                                    'lower="2.3562" upper="-1.0472"'), "above"),
    "no robot": (("<robot ", "<robotx "), "<robot>"),
}


@pytest.mark.parametrize("name", sorted(BAD_URDF))
def test_bad_urdfs_are_one_line_refusals(tmp_path, capfd, name):
    (old, new), words = BAD_URDF[name]
    urdf = URDF.replace(old, new, 1)
    if name == "no robot":
        urdf = urdf.replace("</robot>", "</robotx>")
    spec = _device(tmp_path, urdf=urdf)
    refused(capfd, ["device", "--device", str(spec)], spec, words=words)


def test_duplicate_joint_is_refused_before_the_urdf_parser_prints(tmp_path, capfd):
    i = URDF.index("<joint")
    j = URDF.index("</joint>", i) + len("</joint>")
    spec = _device(tmp_path, urdf=URDF[:j] + URDF[i:j] + URDF[j:])
    refused(capfd, ["device", "--device", str(spec)], spec, words="defined twice")


@pytest.mark.parametrize("spec, words", [
    (SPEC.replace("step_mm = 10.0", "step_mm = 1e308", 1), "larger than the range"),
    (SPEC.replace("step_mm = 10.0", "step_mm = 1e-6", 1), "notches"),
    (b"# caf\xe9\n" + SPEC.encode(), "not UTF-8"),
    (bytes(range(256)), "not UTF-8"),
])
def test_bad_specs_are_one_line_refusals(tmp_path, capfd, spec, words):
    path = _device(tmp_path, spec)
    refused(capfd, ["device", "--device", str(path)], path, words=words)


@pytest.mark.parametrize("spec", [b"\xef\xbb\xbf" + SPEC.encode(), SPEC.replace("\n", "\r"),
                                  SPEC.replace("\n", "\r\n")])
def test_bom_and_any_line_ends_are_read(tmp_path, spec):
    assert Device.load(_device(tmp_path, spec)).axis_names == Device.default().axis_names


# --- the redesign does not depend on the scale of the weights ---------------------------------

def test_redesign_is_invariant_under_scaling_all_weights(device):
    base = ansur_population(n=40, seed=1)
    designs = []
    for scale in (1e-12, 1e-9, 1e-3, 1.0, 1e3, 1e9, 1e12):
        w = np.full(base.subject.size, repr(scale))
        pop = Population(subject=base.subject, side=base.side, cor=base.cor,
                         columns={**base.columns, "weight": w}, source=f"scale {scale:g}")
        d = optimise_ranges(Accommodator(device, pop, 0.010), 0.95)
        designs.append((d.ranges.lower.round(9).tolist(), d.ranges.upper.round(9).tolist(),
                        round(d.fraction, 12)))
    assert designs[0][2] >= 0.95
    assert all(d == designs[0] for d in designs), designs


# --- property tests of the device-file and population readers ---------------------------------

NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.integers(-10**20, 10**20), st.sampled_from([0, -0.0, 1e-300, 1e308]))


def _toml_number(v: float | int) -> str:
    if isinstance(v, float) and v != v:
        return "nan"
    if isinstance(v, float) and v in (float("inf"), float("-inf")):
        return "inf" if v > 0 else "-inf"
    return repr(v)


def _device_ok_or_device_error(tmp_path: Path, spec: str | bytes, urdf: str = URDF) -> None:
    try:
        dev = Device.load(_device(tmp_path, spec, urdf))
    except DeviceError as exc:
        assert "\n" not in str(exc)
        return
    for a in dev.axes:
        assert np.isfinite([a.lower, a.upper, a.step]).all() and a.lower <= a.upper
        assert a.step == 0 or a.step <= a.upper - a.lower or a.upper == a.lower
    for side in ("right", "left"):
        for lo, hi in dev.reading_limits(side).values():
            assert np.isfinite([lo, hi]).all() and lo <= hi


@FAST
@given(st.sampled_from(["step_mm = 10.0", "step_mm = 5.0", "l_init_mm = 180.0"]), NUMBER)
def test_device_spec_numbers_never_crash(tmp_path_factory, line, value):
    key = line.split(" = ")[0]
    _device_ok_or_device_error(tmp_path_factory.mktemp("d"),
                               SPEC.replace(line, f"{key} = {_toml_number(value)}", 1))


LIMITS = ['lower="-0.030"', 'upper="0.030"', 'lower="-1.0472"', 'upper="2.3562"',
          'lower="-0.040"', 'upper="0.040"']


@FAST
@given(st.sampled_from(LIMITS), NUMBER)
def test_urdf_limits_never_crash(tmp_path_factory, attr, value):
    key = attr.split("=")[0]
    _device_ok_or_device_error(tmp_path_factory.mktemp("d"), SPEC,
                               URDF.replace(attr, f'{key}="{_toml_number(value)}"', 1))


@FAST
@given(st.integers(0, len(SPEC) - 1), st.integers(0, 12), st.binary(max_size=4))
def test_mutated_specs_never_crash(tmp_path_factory, pos, cut, insert):
    raw = SPEC.encode()
    _device_ok_or_device_error(tmp_path_factory.mktemp("d"), raw[:pos] + insert + raw[pos + cut:])


POP = ("subject,side,x_mm,y_mm,z_mm,sex,weight\n"
       "a,right,120,300,200,female,1\na,left,120,300,-200,female,1\n"
       "b,right,130,310,210,male,2.5\nb,left,130,310,-210,male,2.5\n")


def _population_ok_or_population_error(path: Path, data: bytes) -> None:
    path.write_bytes(data)
    try:
        pop = read_population_csv(path)
    except PopulationError as exc:
        assert "\n" not in str(exc)
        return
    subj = pop.subjects
    assert subj.n >= 1 and np.all(np.isfinite(subj.weight)) and np.all(subj.weight > 0)
    cor = subj.cor[subj.present]
    assert np.all(np.isfinite(cor)) and np.all(np.abs(cor) <= MAX_COR_MM * 1e-3)


@FAST
@given(st.integers(0, len(POP) - 1), st.integers(0, 8), st.binary(max_size=4))
def test_mutated_populations_never_crash(tmp_path_factory, pos, cut, insert):
    raw = POP.encode()
    _population_ok_or_population_error(tmp_path_factory.mktemp("p") / "p.csv",
                                       raw[:pos] + insert + raw[pos + cut:])


@FAST
@given(st.lists(st.tuples(st.sampled_from(["a", "b", "c", ""]),
                          st.sampled_from(["right", "left", "up"]), NUMBER, NUMBER, NUMBER,
                          NUMBER), max_size=8))
def test_random_population_rows_never_crash(tmp_path_factory, rows):
    text = "subject,side,x_mm,y_mm,z_mm,weight\n" + "".join(
        f"{s},{side},{_toml_number(x)},{_toml_number(y)},{_toml_number(z)},{_toml_number(w)}\n"
        for s, side, x, y, z, w in rows)
    _population_ok_or_population_error(tmp_path_factory.mktemp("p") / "p.csv", text.encode())



# --- likely unit mistakes warn (one line each), the answer is still given ---------------------

def test_slide_in_metres_and_angles_in_radians_warn(trial_csv):
    from exodesign.trial import TrialWarning, parse_trial_csv

    text = trial_csv.read_text()
    head, _, body = text.partition("time_s,phi_deg,theta_deg,dl_mm\n")
    rows = [[float(v) for v in ln.split(",")] for ln in body.splitlines()]
    metres = "".join(f"{t},{p},{q},{d * 1e-3}\n" for t, p, q, d in rows)
    radians = "".join(f"{t},{np.radians(p)},{np.radians(q)},{d}\n" for t, p, q, d in rows)
    header = "time_s,phi_deg,theta_deg,dl_mm\n"
    for body_text, words in ((metres, "slide readings in metres"),
                             (radians, "angles in radians")):
        with pytest.warns(TrialWarning, match=words):
            parse_trial_csv(head + header + body_text, side="right")
    with warnings.catch_warnings():
        warnings.simplefilter("error", TrialWarning)
        parse_trial_csv(text, side="right")        # the file as written: no such warning


def test_population_in_metres_warns(device):
    from exodesign.redesign.study import run_study

    base = ansur_population(n=30, seed=2)
    metres = Population(subject=base.subject, side=base.side, cor=base.cor * 1e-3,
                        columns=base.columns, source="metres")
    assert any("in metres" in w for w in run_study(device, metres, 0.010, 0.5).warnings)
    assert not any("in metres" in w for w in run_study(device, base, 0.010, 0.5).warnings)


def test_figures_and_export_may_share_one_new_folder(tmp_path, capfd):
    out = tmp_path / "new"
    assert main(["study", "--ansur", "--n", "20", "--figures", str(out), "--export", str(out),
                 "--json"]) == 0
    capfd.readouterr()
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["accommodation_curves.png", "pareto_front.png", "cor_cloud.png",
         "lucy-like-redesign.urdf", "lucy-like-redesign.toml"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new"]
    assert Device.load(out / "lucy-like-redesign.toml").axis_names == \
        Device.default().axis_names


def test_the_current_folder_is_never_replaced(tmp_path, capfd, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "report.md").write_text("mine\n")
    refused(capfd, ["demo", "--out", ".", "--force"], tmp_path, words="current folder")


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
@pytest.mark.parametrize("argv", [["fit", "/dev/zero"], ["study", "/dev/zero"]])
def test_an_endless_input_is_refused_not_read_forever(tmp_path, capfd, argv):
    refused(capfd, argv, tmp_path, words="not a regular file")


def test_holding_every_direction_is_refused_not_reported_as_zero(device):
    from exodesign.adjust import recommend
    from exodesign.adjust.cors import Cor
    from exodesign.exceptions import AdjustmentError

    blind = Cor(np.full(3, np.nan), observable=np.zeros((3, 0)))
    with pytest.raises(AdjustmentError, match="nothing to adjust"):
        recommend(device, {"right": blind}, None, unobservable="hold")
    partly = Cor(np.array([0.012, np.nan, np.nan]), observable=np.eye(3)[:, :1])
    adj = recommend(device, {"right": partly}, None, unobservable="hold")
    assert adj.residual["right"] < 0.012      # the observable part is still adjusted


def test_view_has_json_like_every_command(tmp_path, capfd, trial_csv):
    import json

    html = tmp_path / "scene.html"
    assert main(["view", str(trial_csv), "--html", str(html), "--json"]) == 0
    out = capfd.readouterr().out
    got = json.loads(out)
    assert got["html"] == str(html) and got["file"] == str(trial_csv)
    assert got["kind"] == "trial" and got["fit"]["n_points"] > 0
    assert "<html" in html.read_text()[:2000].lower()


def test_fine_scales_are_counted_before_anything_is_enumerated(tmp_path, capfd):
    import resource

    spec = SPEC.replace("step_mm = 10.0", "step_mm = 0.006", 1).replace(
        "step_mm = 5.0", "step_mm = 0.004", 2)      # 10 000 and 15 000 notches: accepted
    path = _device(tmp_path, spec)
    with open("/proc/self/status", encoding="ascii") as f:
        size = next(int(ln.split()[1]) * 1024 for ln in f if ln.startswith("VmSize:"))
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = size + (2 << 30)      # a regression fails here with MemoryError, not by exhausting RAM
    resource.setrlimit(resource.RLIMIT_AS, (cap if hard == resource.RLIM_INFINITY
                                            else min(cap, hard), hard))
    try:
        refused(capfd, ["adjust", "--cor-mm=10,5,3", "--side", "right", "--device", str(path)],
                path, words="notch combinations")
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
