"""Progress lines (:mod:`tmdopt.core.progress`): off for the library, plain lines on a non-terminal when asked,
a listener sees every step; the commands' stdout never changes with progress on."""

import io
import os
import signal
import subprocess
import sys
import time

import pytest

from tmdopt.core import progress


@pytest.fixture
def restore():
    state, listeners = dict(progress._state), list(progress._LISTENERS)
    yield
    progress._state.update(state)
    progress._LISTENERS[:] = listeners


def test_steps_are_silent_unless_enabled_and_then_one_line_each(restore, capsys):
    with progress.steps(2, "baselines") as step:
        step("ISD")
        step("skyhook")
    assert capsys.readouterr().err == ""
    progress.enable_progress(True, "prog")
    with progress.steps(2, "baselines") as step:
        step("ISD")
        step("skyhook")
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2 and lines[0].startswith("prog: [") and lines[0].endswith("] baselines 1/2: ISD")
    assert lines[1].endswith("baselines 2/2: skyhook")
    seen = []
    progress.enable_progress(False)
    listener = lambda desc, what: seen.append((desc, what))  # noqa: E731
    progress.add_step_listener(listener)
    with progress.steps(1, "tuning") as step:
        step("learned")
    assert seen == [("tuning", "learned"), ("tuning", None)] and capsys.readouterr().err == ""  # start, end
    progress.remove_step_listener(seen.append)  # not added: nothing
    assert len(progress._LISTENERS) == 1
    progress.remove_step_listener(listener)
    assert progress._LISTENERS == []
    with pytest.raises(ValueError, match="fn must be callable"):
        progress.add_step_listener(3)


def test_setting_from_the_environment(monkeypatch, restore):
    for raw, want in (("1", True), ("on", True), ("0", False), ("no", False), ("", None)):
        monkeypatch.setenv(progress.PROGRESS_ENV, raw)
        assert progress.progress_setting() is want
    monkeypatch.setenv(progress.PROGRESS_ENV, "maybe")
    with pytest.raises(ValueError, match="TMDOPT_PROGRESS must be one of .*'maybe'"):
        progress.progress_setting()
    monkeypatch.setenv(progress.PROGRESS_ENV, "1")
    assert progress.enable_for_cli("p") and progress.progress_enabled()
    monkeypatch.delenv(progress.PROGRESS_ENV)
    assert not progress.enable_for_cli("p")  # stderr is not a terminal under pytest


def test_counter_bar(restore):
    buf = io.StringIO()
    with progress.counter(3, "sweep", "chunks", True, stream=buf) as done:
        done(3)
    assert "sweep" in buf.getvalue() and "3/3" in buf.getvalue()


def _env(tmp_path, **kw):
    return {**os.environ, "TMDOPT_CACHE_DIR": str(tmp_path / "cache"), "TMDOPT_CACHE": "1", **kw}


@pytest.mark.slow
def test_the_main_job_shows_its_steps_and_prints_the_same(tmp_path):
    cmd = [sys.executable, "-m", "tmdopt.optimize", "--mu", "0.2"]
    on = subprocess.run(cmd, capture_output=True, text=True, env=_env(tmp_path, TMDOPT_PROGRESS="1"), timeout=600)
    off = subprocess.run(cmd, capture_output=True, text=True, env=_env(tmp_path, TMDOPT_PROGRESS="0"), timeout=600)
    assert on.returncode == off.returncode == 0
    assert on.stdout == off.stdout and off.stderr == ""
    lines = on.stderr.splitlines()
    assert len(lines) == 2 and lines[0].endswith("tuning 1/1: learned (64 starts)")
    assert lines[1].endswith("baselines 1/1: rigid mass")  # the free row of every quarter-car table


@pytest.mark.slow
def test_ctrl_c_stops_a_long_command_at_once_with_one_line(tmp_path):
    """SIGINT while XLA compiles (a call that holds the interpreter for many seconds): the command ends
    within a second or two, exit 130, one line, and leaves no file behind in its output folder."""
    out = tmp_path / "out"
    out.mkdir()
    # the command as a shell starts it: SIGINT at its default (a test worker may have inherited it ignored, and a
    # child inherits an ignored SIGINT: Python then keeps it ignored, as it should)
    p = subprocess.Popen([sys.executable, "-m", "tmdopt.optimize", "--model", "half_car", "--baselines", "all",
                          "--json", str(out / "r.json")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=_env(tmp_path, TMDOPT_CACHE="0", TMDOPT_PROGRESS="1"),
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.monotonic()
    first = p.stderr.readline()  # the first step has started: the learned design's compile
    assert "tuning 1/1" in first, first
    time.sleep(3.0)
    sent = time.monotonic()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    waited = time.monotonic() - sent
    assert p.returncode == 130, err
    assert waited < 3.0, waited
    assert err.strip().splitlines()[-1] == "python -m tmdopt.optimize: interrupted"
    assert "Traceback" not in err and list(out.iterdir()) == []
    assert time.monotonic() - t0 < 60
