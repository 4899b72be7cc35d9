"""No output may replace an input, another output, a device, a pipe or a link.

* ``tmdopt.core.fileio.atomic_write``: a regular file or a new path is written atomically; a symbolic link is
  followed and its target written (the link stays); a FIFO (standing in for a device such as ``/dev/null``)
  is written through and stays a FIFO; a folder is an error.
* The commands (``main(argv)`` in process) refuse, before any work, an output that is an input (the vehicle
  file, the road profile; also through a symbolic or hard link) or the same file as another output.

Nothing here writes to the real ``/dev/null`` or ``/dev/stdout`` (a regression would replace them on the
machine the tests run on): FIFOs and links live under ``tmp_path``; ``/dev/null`` is only ``stat``-ed.
"""

import contextlib
import os
import select
import stat
import tempfile
import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tmdopt.cli.common as common
import tmdopt.core.fileio as fileio
from test_road_cli import _profile
from reference import golden_toml as _golden_toml
from tmdopt.cli.optimize import main as optimize_main
from tmdopt.cli.road import main as road_main

pytestmark = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs and links (POSIX)")


def _bytes(path) -> bytes:
    with open(path, "rb") as f:
        return f.read()


def _one_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "error:" in err, err
    return err


@contextlib.contextmanager
def _drain(fifo, timeout=60.0):
    """Read the FIFO ``fifo`` from a thread while the body runs; yields a list that holds the bytes read
    (filled when the body ends). The read end is opened non-blocking first, so a writer's open never waits
    and a body that never opens the FIFO leaves nothing hanging."""
    fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    got, stop = [], threading.Event()

    def reader():
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            r, _, _ = select.select([fd], [], [], 0.05)
            chunk = os.read(fd, 65536) if r else b""
            if chunk:
                got.append(chunk)
            elif stop.is_set():
                return
            else:
                time.sleep(0.005)  # no writer yet (or it closed): a FIFO reads as empty

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    out = []
    try:
        yield out
    finally:
        stop.set()
        t.join(timeout)
        os.close(fd)
        out.append(b"".join(got))


def _is_fifo(path) -> bool:
    return stat.S_ISFIFO(os.lstat(path).st_mode)


# ------------------------------------------------------------------------- fileio.atomic_write


def test_atomic_write_regular_and_new_file(tmp_path):
    new = tmp_path / "new.json"
    fileio.write_text(str(new), "one")
    assert new.read_text() == "one" and stat.S_IMODE(new.stat().st_mode) == 0o644
    ino = new.stat().st_ino
    fileio.write_text(str(new), "two")
    assert new.read_text() == "two" and new.stat().st_ino != ino  # replaced by a rename, not rewritten in place
    assert os.listdir(tmp_path) == ["new.json"]


def test_atomic_write_failure_keeps_the_old_file(tmp_path):
    p = tmp_path / "a.json"
    p.write_text("old")

    def boom(tmp):
        with open(tmp, "w") as f:
            f.write("half")
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        fileio.atomic_write(str(p), boom)
    assert p.read_text() == "old" and os.listdir(tmp_path) == ["a.json"]


def test_atomic_write_follows_a_link_and_keeps_it(tmp_path):
    (tmp_path / "there").mkdir()
    target = tmp_path / "there" / "t.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(os.path.join("there", "t.json"))  # relative link
    fileio.write_text(str(link), "new")
    assert link.is_symlink() and os.readlink(link) == os.path.join("there", "t.json")
    assert target.read_text() == "new" and stat.S_ISREG(os.lstat(target).st_mode)
    assert sorted(os.listdir(tmp_path)) == ["link.json", "there"] and os.listdir(tmp_path / "there") == ["t.json"]


def test_atomic_write_through_a_chain_of_links(tmp_path):
    target = tmp_path / "t.json"
    target.write_text("old")
    (tmp_path / "l1").symlink_to(target)
    (tmp_path / "l2").symlink_to(tmp_path / "l1")
    fileio.write_text(str(tmp_path / "l2"), "new")
    assert (tmp_path / "l1").is_symlink() and (tmp_path / "l2").is_symlink() and target.read_text() == "new"


def test_atomic_write_to_a_dangling_link_creates_its_target(tmp_path):
    (tmp_path / "sub").mkdir()
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "sub" / "made.json")
    fileio.write_text(str(link), "content")
    assert link.is_symlink() and (tmp_path / "sub" / "made.json").read_text() == "content"
    assert os.listdir(tmp_path / "sub") == ["made.json"]


def test_atomic_write_to_a_fifo_writes_through_and_keeps_the_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with _drain(fifo) as out:
        fileio.write_text(str(fifo), "x" * 200_000)  # more than a pipe buffer: the reader must run meanwhile
    assert out[0] == b"x" * 200_000
    assert _is_fifo(fifo) and os.listdir(tmp_path) == ["pipe"]


def test_atomic_write_to_a_fifo_serves_a_writer_that_seeks(tmp_path):
    """A PNG writer seeks back (matplotlib does): the content is made in a temporary file, then copied."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)

    def seeking(p):
        with open(p, "wb") as f:
            f.write(b"....body")
            f.seek(0)
            f.write(b"HEAD")

    with _drain(fifo) as out:
        fileio.atomic_write(str(fifo), seeking)
    assert out[0] == b"HEADbody" and _is_fifo(fifo) and os.listdir(tmp_path) == ["pipe"]


def test_atomic_write_through_a_link_to_a_fifo_keeps_both(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    link = tmp_path / "stdout"  # like /dev/stdout -> /proc/self/fd/1 -> a pipe
    link.symlink_to(fifo)
    with _drain(fifo) as out:
        fileio.write_text(str(link), "{}\n")
    assert out[0] == b"{}\n" and link.is_symlink() and _is_fifo(fifo)
    assert sorted(os.listdir(tmp_path)) == ["pipe", "stdout"]


def test_atomic_write_to_a_folder_is_an_error(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    with pytest.raises(IsADirectoryError):
        fileio.write_text(str(d), "x")
    link = tmp_path / "ld"
    link.symlink_to(d)
    with pytest.raises(IsADirectoryError):
        fileio.write_text(str(link), "x")
    assert os.listdir(d) == [] and link.is_symlink() and sorted(os.listdir(tmp_path)) == ["d", "ld"]


def test_atomic_write_to_a_loop_of_links_is_an_error(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(OSError):
        fileio.write_text(str(a), "x")
    assert a.is_symlink() and b.is_symlink() and sorted(os.listdir(tmp_path)) == ["a", "b"]


def test_output_kind_reads_only(tmp_path):
    os.mkfifo(tmp_path / "f")
    (tmp_path / "r").write_text("")
    assert fileio.output_kind(str(tmp_path / "f")) == "stream"
    assert fileio.output_kind(str(tmp_path / "r")) == "file"
    assert fileio.output_kind(str(tmp_path / "none")) == "file"
    assert fileio.output_kind(str(tmp_path)) == "folder"
    if os.path.exists("/dev/null"):
        assert fileio.output_kind("/dev/null") == "stream"  # a stat, nothing written


# ------------------------------------------------------------------------- the check itself


def test_check_distinct_outputs_identity(tmp_path):
    inp = tmp_path / "car.toml"
    inp.write_text("x")
    (tmp_path / "hard.toml").hardlink_to(inp)
    (tmp_path / "link.toml").symlink_to(inp)
    (tmp_path / "dangling.json").symlink_to(tmp_path / "new.json")
    (tmp_path / "sub").mkdir()
    check = common.check_distinct_outputs
    for alias in ("car.toml", "hard.toml", "link.toml", "./car.toml", "sub/../car.toml"):
        with pytest.raises(common.CliError, match=r"^--json: .* is also the input of --car; refusing to overwrite it$"):
            check([("--json", str(tmp_path / alias))], [("--car", str(inp))])
    with pytest.raises(common.CliError, match="^--plot: .* is also the output of --json"):
        check([("--json", str(tmp_path / "new.json")), ("--plot", str(tmp_path / "dangling.json"))])
    with pytest.raises(common.CliError, match="^--ride-plot: .* is also the output of --plot"):
        check([("--json", "-"), ("--plot", str(tmp_path / "a.png")), ("--ride-plot", str(tmp_path / "a.png"))])
    check([("--json", str(tmp_path / "a.json")), ("--plot", str(tmp_path / "a.png")), ("--ride-plot", None)],
          [("--car", str(inp)), ("--road-file", None)])
    check([("--json", "-"), ("--plot", "-")])  # stdout is not a file


def test_devices_and_fifos_may_be_several_outputs(tmp_path):
    os.mkfifo(tmp_path / "f")
    fifo = str(tmp_path / "f")
    common.check_distinct_outputs([("--json", fifo), ("--plot", fifo)], [("FILE", fifo)])
    if os.path.exists("/dev/null"):  # only stat-ed
        common.check_distinct_outputs([("--json", "/dev/null"), ("--plot", "/dev/null"), ("--ride-plot", "/dev/null")])


def test_vehicle_input_is_a_file_not_a_name(tmp_path):
    import argparse

    assert common.vehicle_input(argparse.Namespace(car=None)) == []
    assert common.vehicle_input(argparse.Namespace(car="golden_car")) == []
    assert common.vehicle_input(argparse.Namespace(car="my.toml")) == [("--car", "my.toml")]


def test_check_writable_accepts_a_fifo_and_a_link_into_a_writable_folder(tmp_path):
    os.mkfifo(tmp_path / "f")
    common.check_writable("--json", str(tmp_path / "f"))
    (tmp_path / "sub").mkdir()
    (tmp_path / "l").symlink_to(tmp_path / "sub" / "x.json")
    common.check_writable("--json", str(tmp_path / "l"))
    (tmp_path / "bad").symlink_to(tmp_path / "missing" / "x.json")
    with pytest.raises(common.CliError, match="folder does not exist"):
        common.check_writable("--json", str(tmp_path / "bad"))
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    with pytest.raises(common.CliError, match="^--json: cannot follow"):
        common.check_writable("--json", str(tmp_path / "a"))
    assert sorted(os.listdir(tmp_path)) == ["a", "b", "bad", "f", "l", "sub"] and os.listdir(tmp_path / "sub") == []


# ------------------------------------------------------------------------- the commands refuse before any work


@pytest.fixture
def car(tmp_path):
    """A vehicle file (the Golden Car) with a symbolic and a hard link to it."""
    path = _golden_toml(tmp_path)
    os.symlink(path, tmp_path / "car-link.toml")
    os.link(path, tmp_path / "car-hard.toml")
    return path


@pytest.fixture
def profile(tmp_path):
    """A measured road profile (CSV, 200 m) with a symbolic and a hard link to it."""
    path = _profile(tmp_path / "p.csv", length=200.0)
    os.symlink(path, tmp_path / "p-link.csv")
    os.link(path, tmp_path / "p-hard.csv")
    return path


def _refused(main, argv, capsys, words):
    t0 = time.perf_counter()
    assert main(argv) == 2
    err = _one_error(capsys)
    assert words in err, err
    assert time.perf_counter() - t0 < 5.0  # before any work
    return err


@pytest.mark.parametrize("opt", ["--json", "--plot", "--ride-plot"])
@pytest.mark.parametrize("alias", ["golden.toml", "car-link.toml", "car-hard.toml", "./golden.toml"])
def test_optimize_refuses_to_overwrite_the_vehicle_file(tmp_path, car, capsys, opt, alias):
    before = _bytes(car)
    out = os.path.join(os.path.dirname(car), alias)
    err = _refused(optimize_main, ["--car", car, "--set", "car.ks=16000", opt, out], capsys,
                   f"{opt}: {out!r} is also the input of --car; refusing to overwrite it")
    assert err.startswith("python -m tmdopt.optimize: error:")
    assert _bytes(car) == before and os.path.islink(tmp_path / "car-link.toml")
    assert os.stat(car).st_nlink == 2 and os.path.samefile(car, tmp_path / "car-hard.toml")
    assert sorted(os.listdir(tmp_path)) == ["car-hard.toml", "car-link.toml", "golden.toml"]


@pytest.mark.parametrize("alias", ["p.csv", "p-link.csv", "p-hard.csv"])
def test_optimize_refuses_to_overwrite_the_road_file(tmp_path, profile, capsys, alias):
    before = _bytes(profile)
    for opt in ("--json", "--plot", "--ride-plot"):
        out = str(tmp_path / alias)
        _refused(optimize_main, ["--road-file", profile, opt, out], capsys,
                 f"{opt}: {out!r} is also the input of --road-file")
    assert _bytes(profile) == before and os.path.islink(tmp_path / "p-link.csv")


@pytest.mark.parametrize("first,second", [("--json", "--plot"), ("--json", "--ride-plot"), ("--plot", "--ride-plot")])
def test_optimize_refuses_two_outputs_in_one_file(tmp_path, capsys, first, second):
    a = str(tmp_path / "a.out")
    (tmp_path / "b.out").symlink_to("a.out")
    for other in (a, str(tmp_path / "b.out")):
        _refused(optimize_main, [first, a, second, other], capsys, f"{second}: {other!r} is also the output of {first}")
    assert sorted(os.listdir(tmp_path)) == ["b.out"] and os.path.islink(tmp_path / "b.out")


def test_half_car_refuses_to_overwrite_its_vehicle_file_or_an_output(tmp_path, capsys):
    from tmdopt.models.half_car import HalfCar

    body = "\n".join(f"{k} = {float(v)!r}" for k, v in HalfCar.example()._asdict().items())
    bus = tmp_path / "bus.toml"
    bus.write_text(f'name = "bus"\n[half_car]\n{body}\n')
    before = _bytes(bus)
    os.link(bus, tmp_path / "bus-hard.toml")
    for opt in ("--json", "--plot"):
        for alias in ("bus.toml", "bus-hard.toml"):
            out = str(tmp_path / alias)
            _refused(optimize_main, ["--model", "half_car", "--car", str(bus), opt, out], capsys,
                     f"{opt}: {out!r} is also the input of --car")
    a = str(tmp_path / "o.json")
    _refused(optimize_main, ["--model", "half_car", "--json", a, "--plot", a], capsys,
             f"--plot: {a!r} is also the output of --json")
    assert _bytes(bus) == before and sorted(os.listdir(tmp_path)) == ["bus-hard.toml", "bus.toml"]


@pytest.mark.parametrize("alias", ["p.csv", "p-link.csv", "p-hard.csv"])
def test_road_refuses_to_overwrite_its_profile(tmp_path, profile, capsys, alias):
    before = _bytes(profile)
    for opt in ("--json", "--plot"):
        out = str(tmp_path / alias)
        err = _refused(road_main, [profile, opt, out], capsys,
                       f"{opt}: {out!r} is also the input of FILE; refusing to overwrite it")
        assert err.startswith("python -m tmdopt.road: error:")
    assert _bytes(profile) == before and os.path.islink(tmp_path / "p-link.csv")
    assert sorted(os.listdir(tmp_path)) == ["p-hard.csv", "p-link.csv", "p.csv"]


def test_road_refuses_two_outputs_in_one_file(tmp_path, profile, capsys):
    a = str(tmp_path / "r.json")
    _refused(road_main, [profile, "--json", a, "--plot", a], capsys, f"--plot: {a!r} is also the output of --json")
    assert not os.path.exists(a)


# ------------------------------------------------------------------------- the commands write through links and pipes


def test_road_json_through_a_link_to_a_new_file(tmp_path, profile, capsys):
    import json

    link = tmp_path / "out-link.json"
    link.symlink_to(tmp_path / "made.json")
    assert road_main([profile, "--json", str(link)]) == 0
    assert link.is_symlink() and os.readlink(link) == str(tmp_path / "made.json")
    assert json.loads((tmp_path / "made.json").read_text())["fit"]["class"] in "ABCDEFGH"
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".tmp")]


def test_road_json_to_a_fifo_keeps_the_fifo(tmp_path, profile, capsys):
    import json

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    before = _bytes(profile)
    with _drain(fifo) as out:
        assert road_main([profile, "--json", str(fifo)]) == 0
    assert json.loads(out[0])["samples"] == 2001
    assert _is_fifo(fifo) and _bytes(profile) == before
    assert sorted(os.listdir(tmp_path)) == ["p-hard.csv", "p-link.csv", "p.csv", "pipe"]


@pytest.mark.slow
def test_road_json_and_plot_into_one_fifo(tmp_path, profile, capsys):
    """A pipe (like /dev/stdout or /dev/null) may take several outputs: it is written through, not replaced."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    link = tmp_path / "stdout"
    link.symlink_to(fifo)
    with _drain(fifo) as out:
        assert road_main([profile, "--json", str(link), "--plot", str(fifo)]) == 0
    assert out[0].lstrip().startswith(b"{") and b"\x89PNG" in out[0]
    assert _is_fifo(fifo) and link.is_symlink()


@pytest.mark.slow
def test_optimize_writes_through_a_fifo_and_a_link(tmp_path, car, capsys):
    import json

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    link = tmp_path / "plot-link.png"
    link.symlink_to(tmp_path / "plot.png")
    before = _bytes(car)
    with _drain(fifo) as out:
        assert optimize_main(["--car", car, "--starts", "2", "--json", str(fifo), "--plot", str(link)]) == 0
    assert json.loads(out[0])["config"]["vehicle"]["source"] == car
    assert _is_fifo(fifo) and link.is_symlink() and (tmp_path / "plot.png").read_bytes()[:4] == b"\x89PNG"
    assert _bytes(car) == before


# ------------------------------------------------------------------------- property: any pair of outputs

KINDS = ("input", "link", "hard", "new", "fifo")


def _layout(base: str, make) -> dict:
    """A fresh folder with an input file (``make(folder)`` writes it and returns its path), a symbolic and a
    hard link to it and a FIFO: every kind of output path the properties draw from."""
    d = tempfile.mkdtemp(dir=base)
    inp = make(d)
    lay = {"dir": d, "input": inp, "link": os.path.join(d, "link" + os.path.splitext(inp)[1]),
           "hard": os.path.join(d, "hard" + os.path.splitext(inp)[1]), "fifo": os.path.join(d, "fifo")}
    os.symlink(inp, lay["link"])
    os.link(inp, lay["hard"])
    os.mkfifo(lay["fifo"])
    return lay


def _paths(lay: dict, picks) -> list:
    """The output path of each pick: a kind of KINDS, ``"other"`` (the previous output's path) or None."""
    out = []
    for i, k in enumerate(picks):
        if k == "other":
            out.append(out[-1] if out else None)
        elif k == "new":
            out.append(os.path.join(lay["dir"], f"new{i}.out"))
        else:
            out.append(None if k is None else lay[k])
    return out


def _expect_refused(lay: dict, paths) -> bool:
    """Whether an output is the input (or a link to it), or a file that another output names too (a FIFO
    is written through, never replaced: it may be several outputs)."""
    files = [p for p in paths if p is not None and p != lay["fifo"]]
    return any(p in (lay["input"], lay["link"], lay["hard"]) for p in files) or len(set(files)) < len(files)


def _assert_nothing_replaced(lay: dict, before: bytes):
    assert _bytes(lay["input"]) == before
    assert os.path.islink(lay["link"]) and os.path.samefile(lay["link"], lay["input"])
    assert os.path.samefile(lay["hard"], lay["input"]) and os.stat(lay["input"]).st_nlink == 2
    assert _is_fifo(lay["fifo"])
    assert not [p for p in os.listdir(lay["dir"]) if p.startswith(".tmp")]


def _quiet(main, argv):
    """``main(argv)`` with its stdout and stderr caught (hypothesis cannot share capsys): (rc, stderr)."""
    import io

    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, err.getvalue()


@settings(max_examples=12, deadline=None)
@given(picks=st.tuples(st.sampled_from(KINDS), st.sampled_from((None, "other") + KINDS)))
def test_road_any_two_outputs_never_replace_anything(tmp_path_factory, picks):
    lay = _layout(str(tmp_path_factory.mktemp("road")), lambda d: _profile(os.path.join(d, "in.csv"), length=200.0))
    before = _bytes(lay["input"])
    json_path, plot_path = _paths(lay, picks)
    argv = [lay["input"], "--json", json_path] + (["--plot", plot_path] if plot_path else [])
    with _drain(lay["fifo"]):
        rc, err = _quiet(road_main, argv)
    refused = _expect_refused(lay, [json_path, plot_path])
    assert rc == (2 if refused else 0), err
    assert ("refusing to" in err) == refused, err
    _assert_nothing_replaced(lay, before)


def _bad_profile(d: str) -> str:
    path = os.path.join(d, "bad.csv")
    with open(path, "w") as f:
        f.write("not,a\nprofile\n")
    return path


@settings(max_examples=25, deadline=None)
@given(picks=st.tuples(*[st.sampled_from((None, "other") + KINDS)] * 3), road_file=st.booleans())
def test_optimize_any_outputs_never_replace_anything(tmp_path_factory, picks, road_file):
    """--json / --plot / --ride-plot drawn against the vehicle file (or the road file): a clash is refused;
    anything else passes the check and meets the road file's error (not a profile), so no case does any work."""
    import pathlib

    base = str(tmp_path_factory.mktemp("opt"))
    if road_file:
        lay = _layout(base, _bad_profile)
        argv = ["--road-file", lay["input"]]
    else:
        lay = _layout(base, lambda d: _golden_toml(pathlib.Path(d)))
        argv = ["--car", lay["input"], "--road-file", _bad_profile(lay["dir"])]
    before = _bytes(lay["input"])
    paths = _paths(lay, picks)
    for opt, p in zip(("--json", "--plot", "--ride-plot"), paths):
        argv += [opt, p] if p else []
    rc, err = _quiet(optimize_main, argv)
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert ("refusing to" in err) == _expect_refused(lay, paths), err
    _assert_nothing_replaced(lay, before)
    assert not [p for p in os.listdir(lay["dir"]) if p.startswith("new")]
