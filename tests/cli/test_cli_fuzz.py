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
