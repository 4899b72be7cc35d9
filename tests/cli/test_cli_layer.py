"""The shared CLI layer (tmdopt.cli): one-line errors with exit 2, option blame, path checks, JSON output."""

import argparse
import json
import os

import pytest

import tmdopt
from tmdopt.cli import (
    CliError,
    add_json_option,
    add_road_options,
    check_output_folder,
    check_writable,
    emit_json,
    option,
    road_from_args,
    run,
)

PROG = "python -m tmdopt.test"


def _parser(**kw):
    ap = argparse.ArgumentParser(prog=PROG)
    add_road_options(ap, **kw)
    add_json_option(ap)
    return ap


def _one_error_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"{PROG}: error: ")
    assert "Traceback" not in err
    return lines[0]


# ------------------------------------------------------------------ run / option


def test_run_returns_body_exit_code_and_passes_args():
    seen = {}

    def body(args):
        seen["speed"] = args.speed
        return 0

    assert run(PROG, _parser(), body, ["--speed", "12.5"]) == 0
    assert seen["speed"] == 12.5
    assert run(PROG, _parser(), lambda a: 3, []) == 3
    assert run(PROG, _parser(), lambda a: None, []) == 0


def test_cli_error_exit_2_one_line_no_traceback(capsys):
    def body(args):
        raise CliError("--thing: broken")

    assert run(PROG, _parser(), body, []) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert _one_error_line(err) == f"{PROG}: error: --thing: broken"


def test_value_error_exit_2_and_multiline_message_joined(capsys):
    def body(args):
        raise ValueError("first\nsecond")

    assert run(PROG, _parser(), body, []) == 2
    assert _one_error_line(capsys.readouterr().err) == f"{PROG}: error: first second"


def test_other_exceptions_are_not_swallowed():
    def body(args):
        raise RuntimeError("a bug, not a user error")

    with pytest.raises(RuntimeError):
        run(PROG, _parser(), body, [])


def test_argparse_errors_still_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        run(PROG, _parser(), lambda a: 0, ["--speed", "fast"])
    assert e.value.code == 2
    assert "--speed" in capsys.readouterr().err


def test_option_blames_the_option():
    assert option("--x", int, "12") == 12
    with pytest.raises(CliError, match=r"^--x: invalid literal"):
        option("--x", int, "twelve")
    with pytest.raises(CliError, match=r"^--bound: bad$"):
        option("--bound", lambda *, text: (_ for _ in ()).throw(ValueError(text)), text="bad")


# ------------------------------------------------------------------ roads


def test_road_defaults_and_descriptions():
    road, txt = road_from_args(_parser().parse_args([]))
    assert road == tmdopt.ISO8608("C", 20.0)
    assert txt == "ISO 8608 class C (Gd(n0) = 256e-6 m^3, w = 2) at 20 m/s; exact H2 RMS"
    road, txt = road_from_args(_parser(sine=True).parse_args(["--input", "sine"]))
    assert road == tmdopt.Sine(0.06, 2.0)
    assert txt == "sine road 0.06 m at 2 Hz; steady-state RMS"
    road, txt = road_from_args(_parser(sine=True).parse_args(["--road-class", "d", "--speed", "15"]))
    assert road == tmdopt.ISO8608("D", 15.0)
    assert txt.startswith("ISO 8608 class D (Gd(n0) = 1024e-6 m^3, w = 2) at 15 m/s")


def test_road_option_defaults_are_configurable():
    args = _parser(road_class="B", speed=10.0).parse_args([])
    assert (args.road_class, args.speed) == ("B", 10.0)
    assert not hasattr(args, "input")
    args = _parser(sine=True).parse_args([])
    assert (args.input, args.sine_amp, args.sine_freq) == ("random", 0.06, 2.0)


@pytest.mark.parametrize("argv, opt", [
    (["--road-class", "Q"], "--road-class"),
    (["--speed", "0"], "--speed"),
    (["--speed", "-2"], "--speed"),
    (["--speed", "nan"], "--speed"),
    (["--speed", "inf"], "--speed"),
    (["--input", "sine", "--sine-amp", "0"], "--sine-amp"),
    (["--input", "sine", "--sine-amp", "nan"], "--sine-amp"),
    (["--input", "sine", "--sine-freq", "-1"], "--sine-freq"),
    (["--input", "sine", "--sine-freq", "inf"], "--sine-freq"),
])
def test_road_option_errors_name_the_option(argv, opt):
    with pytest.raises(CliError) as e:
        road_from_args(_parser(sine=True).parse_args(argv))
    assert str(e.value).startswith(f"{opt}: ")


def test_sine_options_are_not_checked_for_a_random_road():
    road, _ = road_from_args(_parser(sine=True).parse_args(["--sine-amp", "-1"]))
    assert road == tmdopt.ISO8608("C", 20.0)


# ------------------------------------------------------------------ paths


def test_check_writable_accepts_stdout_none_and_a_new_or_existing_file(tmp_path):
    check_writable("--json", "-")
    check_writable("--json", None)
    check_writable("--json", str(tmp_path / "new.json"))
    (tmp_path / "old.json").write_text("{}")
    check_writable("--json", str(tmp_path / "old.json"))


def test_check_writable_missing_folder():
    with pytest.raises(CliError, match=r"^--json: folder does not exist"):
        check_writable("--json", "/nonexistent-dir/x.json")


def test_check_writable_folder_path(tmp_path):
    with pytest.raises(CliError, match=r"^--plot: is a folder"):
        check_writable("--plot", str(tmp_path))


def test_check_writable_unwritable_folder(tmp_path):
    # as root os.access() is always true for real folders, so a path under a file stands in
    with pytest.raises(CliError, match=r"^--json: "):
        check_writable("--json", "/etc/passwd/x.json")
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        try:
            with pytest.raises(CliError, match="not writable"):
                check_writable("--json", str(ro / "x.json"))
        finally:
            ro.chmod(0o755)


def test_check_output_folder(tmp_path):
    check_output_folder("--out", str(tmp_path))  # exists
    check_output_folder("--out", str(tmp_path / "new"))  # parent exists
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(CliError, match=r"^--out: .* is not a folder"):
        check_output_folder("--out", str(f))
    with pytest.raises(CliError, match=r"^--out: parent folder does not exist"):
        check_output_folder("--out", str(tmp_path / "a" / "b"))
    with pytest.raises(CliError, match=r"^--out: "):
        check_output_folder("--out", str(f / "sub"))


# ------------------------------------------------------------------ emit_json


def test_emit_json_to_stdout_puts_text_on_stderr(capsys):
    emit_json("-", {"a": 1.5, "b": float("inf")}, "report text")
    out, err = capsys.readouterr()
    assert err == "report text\n"
    assert json.loads(out) == {"a": 1.5, "b": None}  # strict JSON: a non-finite value is null
    assert out == json.dumps({"a": 1.5, "b": None}, indent=2) + "\n"


def test_emit_json_to_file_prints_text(tmp_path, capsys):
    p = tmp_path / "r.json"
    emit_json(str(p), {"x": [1, 2]}, "hello")
    out, err = capsys.readouterr()
    assert out == "hello\n" and err == ""
    assert p.read_text() == json.dumps({"x": [1, 2]}, indent=2) + "\n"
    assert sorted(q.name for q in tmp_path.iterdir()) == ["r.json"]  # atomic: no temporary left


def test_emit_json_without_path_prints_text_only(capsys):
    emit_json(None, {"x": 1}, "only text")
    assert capsys.readouterr() == ("only text\n", "")


def test_json_is_strict_null_for_non_finite(capsys):
    """Strict JSON for every parser: inf and NaN (a value that diverged or does not exist) are null."""
    import json as _json
    import math as _math

    from tmdopt.cli.common import emit_json
    from tmdopt.core.fileio import strict_json

    obj = {"a": _math.inf, "b": [1.0, _math.nan, -_math.inf], "c": {"d": 2.5, "e": "x"}, "f": 3}
    assert strict_json(obj) == {"a": None, "b": [1.0, None, None], "c": {"d": 2.5, "e": "x"}, "f": 3}
    emit_json("-", obj)
    text = capsys.readouterr().out
    assert "Infinity" not in text and "NaN" not in text
    assert _json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c))) == strict_json(obj)


def test_closed_pipe_and_ctrl_c_are_one_line(capsys):
    import argparse as _argparse

    from tmdopt.cli.common import run

    def pipe(args):
        raise BrokenPipeError

    def interrupt(args):
        raise KeyboardInterrupt

    ap = _argparse.ArgumentParser()
    assert run("prog", ap, interrupt, [], compile_cache=False) == 130
    err = capsys.readouterr().err
    assert err.strip() == "prog: interrupted"
    import subprocess as _sp
    import sys as _sys

    code = ("import argparse, sys; from tmdopt.cli.common import run\n"
            "def body(a):\n    [print('x' * 100) for _ in range(100000)]\n"
            "sys.exit(run('prog', argparse.ArgumentParser(), body, [], compile_cache=False))\n")
    p = _sp.Popen([_sys.executable, "-c", code], stdout=_sp.PIPE, stderr=_sp.PIPE)
    p.stdout.read(10)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 141
    assert err.strip() == "prog: stopped: the output pipe was closed" and "Traceback" not in err


def test_closed_pipe_with_a_short_buffered_output_is_one_line():
    """A short report sits in stdout's buffer until the end: the closed pipe shows at run()'s flush,
    still inside the handler (not in the interpreter's last flush: exit 120 and 'Exception ignored')."""
    import os as _os
    import subprocess as _sp
    import sys as _sys

    code = ("import argparse, sys, time; from tmdopt.cli.common import run\n"
            "def body(a):\n    time.sleep(1.0); print('short report')\n"
            "sys.exit(run('prog', argparse.ArgumentParser(), body, [], compile_cache=False))\n")
    env = {k: v for k, v in _os.environ.items() if k != "PYTHONUNBUFFERED"}
    p = _sp.Popen([_sys.executable, "-c", code], stdout=_sp.PIPE, stderr=_sp.PIPE, env=env)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 141, err
    assert err.strip() == "prog: stopped: the output pipe was closed"


@pytest.fixture
def default_sigint():
    """SIGINT at Python's default handler for the test, as in a process started from a shell (a test worker may
    have been started with it ignored), restored afterwards."""
    import signal

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_the_body_runs_in_a_worker_thread_only_for_the_processs_own_command_line(monkeypatch, capsys, default_sigint):
    """Ctrl-C may end the process only for `python -m ...` / `tmdopt ...` (argv from sys.argv); a call with
    an argument list (a notebook, a test) runs the body directly, and errors and exit codes are the same."""
    import threading

    from tmdopt.cli import common

    seen = []

    def body(args):
        seen.append(threading.current_thread() is threading.main_thread())
        if args.fail == "value":
            raise ValueError("bad --fail")
        if args.fail == "exit":
            raise SystemExit(3)
        return 0

    def parser():
        ap = argparse.ArgumentParser(prog="prog")
        ap.add_argument("--fail", default="")
        return ap

    assert common.run("prog", parser(), body, ["--fail", ""]) == 0 and seen == [True]
    monkeypatch.setattr("sys.argv", ["prog", "--fail", "value"])
    assert common.run("prog", parser(), body) == 2 and seen[-1] is False  # the worker thread; the error re-raised
    assert capsys.readouterr().err == "prog: error: bad --fail\n"
    monkeypatch.setattr("sys.argv", ["prog", "--fail", "exit"])
    with pytest.raises(SystemExit) as e:
        common.run("prog", parser(), body)
    assert e.value.code == 3 and seen[-1] is False


def test_remove_unfinished_removes_the_temporary_files_of_writes_in_progress(tmp_path):
    from tmdopt.core import fileio

    seen = []

    def write(p):
        seen.append(p)
        fileio.remove_unfinished()  # as a process stopped by Ctrl-C does, while this write runs
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fileio.atomic_write(str(tmp_path / "out.json"), write)
    assert seen and list(tmp_path.iterdir()) == []
    t = tmp_path / ".tmp-other"
    t.write_text("x")
    fileio.unfinished(str(t))
    fileio.remove_unfinished()
    assert not t.exists()
