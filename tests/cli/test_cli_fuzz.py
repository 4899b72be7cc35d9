"""A fuzz test of every command that tunes or reads a road (hypothesis over argument lists, bounded in
examples): each run ends with exit 0, 1 (nothing finite came out) or 2 (one line naming the problem) —
never a traceback — and never changes an input file nor replaces a non-regular file (a FIFO standing in
for a device, a symbolic link)."""

import hashlib
import os
import stat

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from test_road_cli import _profile
from tmdopt.cli.main import main

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs and links (POSIX)")]

OPTIMIZE = {
    "--mu": ["0.2", "0.05", "-1", "nan", "1e9", "x"],
    "--starts": ["1", "2", "0", "-3", "1e9"],
    "--tune": ["k_tmd,c_tmd", "ks", "k_tmd,s_tmd", "bogus", ""],
    "--objective": ["acc", "seat_acc", "acc=1,sws=0.5", "acc=1,acc=2", "stroke", "zz", "acc=-1"],
    "--constraint": ["sws<=passive", "none", "dtl<=1.1*passive", "x<=1", "sws<=", "sws_front<=passive"],
    "--speed": ["20", "8", "0", "-5", "300", "inf"],
    "--road-class": ["C", "A", "Z", ""],
    "--waviness": ["2", "2.5", "0", "nan"],
    "--model": ["quarter_car", "half_car", "nope"],
    "--input": ["random", "sine"],
    "--baselines": ["none", "rigid", "ks", "retune", "bogus"],
    "--set": ["car.ks=30000", "car.ks=-1", "car.mb=1e-300", "nokey=1", "car.ks"],
    "--seed": ["0", "-1", "x"],
    "--bound": ["k_tmd=100:1e6", "k_tmd=5:1", "bogus=1:2", "k_tmd=x"],
    "--speeds": ["10,20", "0", "x"],
}
ROAD = {
    "--speed": ["20", "0", "-1", "1e6"],
    "--units": ["m", "mm", "ft"],
    "--segment": ["0.001", "50", "1e6", "x"],
    "--class-band": [],
}


def _digest(path) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    prof = _profile(d / "road.csv", length=120.0)
    fifo = d / "fifo"
    os.mkfifo(fifo)
    target = d / "target.json"
    target.write_text("{}")
    link = d / "link.json"
    link.symlink_to(target)
    return {"profile": prof, "fifo": str(fifo), "link": str(link), "target": str(target), "out": str(d / "out.json"),
            "png": str(d / "out.png"), "dir": str(d)}


def _outputs(files):
    # the FIFO is never offered as an output (nobody reads it: a write would block); the link and an input are
    return st.sampled_from([files["out"], files["link"], files["profile"], files["dir"], "-"])


def _check_after(files, before):
    assert _digest(files["profile"]) == before["profile"], "an input changed"
    assert stat.S_ISFIFO(os.lstat(files["fifo"]).st_mode), "the FIFO was replaced"
    assert os.path.islink(files["link"]), "the link was replaced"


def _run(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse's own errors and --help
        rc = e.code
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out, err[-3000:]
    assert rc in (0, 1, 2), (argv, rc, err[-2000:])
    if rc == 2:
        lines = [ln for ln in err.strip().splitlines() if ": warning: " not in ln]
        assert len(lines) == 1, (argv, err)  # one line, argparse's own errors too
    return rc


@settings(max_examples=14, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_optimize_never_tracebacks_nor_replaces_a_file(files, capsys, data):
    picks = data.draw(st.lists(st.sampled_from(sorted(OPTIMIZE)), max_size=4, unique=True))
    argv = ["optimize", "--starts", "1"]
    for opt in picks:
        argv += [opt, data.draw(st.sampled_from(OPTIMIZE[opt]))]
    if data.draw(st.booleans()):
        argv += ["--json", data.draw(_outputs(files))]
    if data.draw(st.booleans()):
        argv += ["--road-file", files["profile"]]
    before = {"profile": _digest(files["profile"])}
    _run(argv, capsys)
    _check_after(files, before)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_road_never_tracebacks_nor_replaces_a_file(files, capsys, data):
    path = data.draw(st.sampled_from([files["profile"], files["dir"], files["dir"] + "/missing.csv", files["fifo"]]))
    if path == files["fifo"]:
        path = files["profile"]  # reading a FIFO nobody writes would block
    argv = ["road", path]
    for opt in data.draw(st.lists(st.sampled_from(["--speed", "--units", "--segment"]), max_size=3, unique=True)):
        argv += [opt, data.draw(st.sampled_from(ROAD[opt]))]
    for opt in ("--json", "--plot"):
        if data.draw(st.booleans()):
            argv += [opt, data.draw(_outputs(files))]
    before = {"profile": _digest(files["profile"])}
    _run(argv, capsys)
    _check_after(files, before)


CAR_VALUES = st.sampled_from(["300.0", "40.0", "25000.0", "-1.0", "0.0", "1e300", "1e-300", "nan", '"x"', "true", "[1.0]"])


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_a_generated_vehicle_file_is_read_or_refused_in_one_line(files, capsys, data):
    """Vehicle files with random values (some wrong in type, sign or range), missing keys and unknown keys: the
    command tunes (exit 0) or refuses (exit 2, one line naming the file), and the file is never changed."""
    keys = {"mb": "332.0", "mw": "40.0", "ks": "25000.0", "cb": "1500.0", "kt": "200000.0", "ct": "0.0"}
    for k in data.draw(st.lists(st.sampled_from(sorted(keys)), max_size=2, unique=True)):
        keys[k] = data.draw(CAR_VALUES)
    for k in data.draw(st.lists(st.sampled_from(sorted(keys)), max_size=1, unique=True)):
        del keys[k]
    if data.draw(st.booleans()):
        keys[data.draw(st.sampled_from(["bogus", "ks_front", "mass"]))] = "1.0"
    extra = data.draw(st.sampled_from(["", "[tmd]\nmu = 0.1\n", "[tmd]\nmu = -1.0\n", "[road]\nspeed = 0.0\n",
                                       "[study]\nstarts = 0\n", "[half_car]\nmb = 1.0\n", "[nope]\n"]))
    f = os.path.join(files["dir"], "car.toml")
    with open(f, "w") as fh:
        fh.write("[car]\n" + "".join(f"{k} = {v}\n" for k, v in keys.items()) + extra)
    digest = _digest(f)
    rc = _run(["optimize", "--car", f, "--starts", "1"], capsys)
    assert _digest(f) == digest
    assert rc in (0, 2)


PROFILE_ROWS = st.sampled_from(["{s:.3f},{z:.6f}", "{s:.3f};{z:.6f}", "{s:.3f} {z:.6f}", "{s:.3f},nan", "{z:.6f},{s:.3f}",
                                "{s:.3f}", "x,{z:.6f}", "{s:.3f},{z:.6f},1.0"])


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_a_generated_profile_is_fitted_or_refused_in_one_line(files, capsys, data):
    """Road profiles with random headers, separators, NaN, swapped or extra columns, too few or reversed samples:
    `road` fits (exit 0) or refuses (exit 2, one line naming the file), and never changes the file."""
    import numpy as np

    n = data.draw(st.sampled_from([3, 50, 4000]))
    dx = data.draw(st.sampled_from([0.05, 0.1, 1.0]))
    s = np.arange(n) * dx * data.draw(st.sampled_from([1.0, -1.0]))
    z = 1e-3 * np.sin(s) * data.draw(st.sampled_from([1.0, 1e3, 0.0]))
    head = data.draw(st.sampled_from(["", "distance_m,elevation_mm\n", "distance_m,elevation_m\n", "a,b,c\n",
                                      "# comment\n"]))
    good, bad = "{s:.3f},{z:.6f}", data.draw(PROFILE_ROWS)
    k = data.draw(st.integers(0, n - 1))
    rows = [(bad if i == k else good).format(s=a, z=b) for i, (a, b) in enumerate(zip(s, z))]
    f = os.path.join(files["dir"], "gen.csv")
    with open(f, "w") as fh:
        fh.write(head + "\n".join(rows) + "\n")
    digest = _digest(f)
    rc = _run(["road", f, "--speed", "20"], capsys)
    assert rc in (0, 2) and _digest(f) == digest


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_table_and_validate_never_traceback_nor_replace_a_file(files, capsys, data):
    command = data.draw(st.sampled_from(["table", "validate"]))
    argv = [command]
    if command == "table":
        for opt, vals in (("--speed", ["20", "0", "x"]), ("--road-class", ["C", "Z"]), ("--set", ["car.ks=-1", "car.ks=3e4", "car.ks=1e300"]),
                          ("--car", ["golden_car", "nope", files["profile"]])):
            if data.draw(st.booleans()):
                argv += [opt, data.draw(st.sampled_from(vals))]
    elif data.draw(st.booleans()):
        argv += ["--json", data.draw(_outputs(files))]
    if data.draw(st.booleans()):
        argv.append(data.draw(st.sampled_from(["--bogus", "--json"])))
    before = {"profile": _digest(files["profile"])}
    _run(argv, capsys)
    _check_after(files, before)


class _Ran(Exception):
    """Raised by the benchmark's stand-in: the options passed every check and the work would start."""


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_bench_checks_its_options_before_any_work(files, capsys, data, monkeypatch):
    """The benchmark's options are checked before any work: exit 2 in one line, or the run starts (its stand-in
    stops there: a real run takes minutes) with the sections asked for; its output folder never replaces a file."""
    import tmdopt.cli.bench as bench_cli

    def stand_in(quick=False, sections=None, log=print):
        raise _Ran(sections)

    monkeypatch.setattr(bench_cli, "run", stand_in)
    argv = ["bench"]
    if data.draw(st.booleans()):
        argv.append("--quick")
    sections = data.draw(st.sampled_from([None, "h2", "h2,sweep", "bogus", "", "half_car,cache"]))
    if sections is not None:
        argv += ["--sections", sections]
    if data.draw(st.booleans()):
        argv += ["--out", data.draw(st.sampled_from([files["dir"], files["profile"], files["link"]]))]
    before = {"profile": _digest(files["profile"])}
    try:
        rc = _run(argv, capsys)
    except _Ran as e:  # every option was valid: the run got the sections asked for
        valid = sections is None or (sections and all(x in bench_cli.SECTIONS for x in sections.split(",")))
        assert valid and (sections is None or e.args[0] == tuple(sections.split(",")))
    else:
        assert rc == 2
    _check_after(files, before)
