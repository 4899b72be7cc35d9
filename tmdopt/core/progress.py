"""Progress lines on stderr for work that takes more than a few seconds, through tqdm.

A long computation (the rows of a baseline table, the chunks of a sweep, the phases of a command)
reports its steps with :func:`steps`; whether anything is shown is decided once, here:

* the commands (``python -m tmdopt.*``) call :func:`enable_for_cli`: a progress bar on stderr when
  stderr is a terminal (a person is waiting), nothing when it is a file or a pipe (a log, a test);
* ``TMDOPT_PROGRESS=1`` shows the steps anyway (on a non-terminal as one plain line per step, which
  reads well in a log), ``TMDOPT_PROGRESS=0`` never;
* the library shows nothing unless asked (:func:`enable_progress`, or the environment variable).

Only stderr is written: stdout (tables, JSON on ``/dev/stdout``) is never touched.
"""

from __future__ import annotations

import contextlib
import sys
import time

from tmdopt.core.checks import env_switch

__all__ = ["PROGRESS_ENV", "add_step_listener", "counter", "enable_for_cli", "enable_progress", "progress_enabled",
           "progress_setting", "progress_state", "remove_step_listener", "restore_progress", "stderr_is_terminal",
           "steps"]

PROGRESS_ENV = "TMDOPT_PROGRESS"
"""Environment variable: ``1``/``on``/``true``/``yes`` shows progress (also for the library and on a
non-terminal), ``0``/``off``/``false``/``no`` never."""

_state = {"on": False, "label": None, "t0": time.perf_counter()}


def progress_setting() -> bool | None:
    """``True``/``False`` when ``TMDOPT_PROGRESS`` says on/off, ``None`` when it is unset or empty.

    Raises:
        ValueError: any other value (naming the variable and the value).
    """
    return env_switch(PROGRESS_ENV)


def enable_progress(on: bool = True, label: str | None = None) -> None:
    """Show (``on``) or hide the progress of long work on stderr; ``label`` heads each line (a command's name)."""
    _state["on"] = bool(on)
    _state["label"] = label
    _state["t0"] = time.perf_counter()  # the lines show the time since then


def progress_state() -> dict:
    """A copy of the module's settings (:func:`restore_progress` puts them back: a command run in-process
    leaves the library as it found it)."""
    return dict(_state)


def restore_progress(state: dict) -> None:
    """Put back settings saved by :func:`progress_state`."""
    _state.update(state)


def enable_for_cli(label: str) -> bool:
    """The commands' rule: on when ``TMDOPT_PROGRESS`` says so, else when stderr is a terminal.

    Returns:
        Whether progress is shown.
    """
    setting = progress_setting()
    on = stderr_is_terminal() if setting is None else setting
    enable_progress(on, label)
    return on


def progress_enabled() -> bool:
    """Whether :func:`steps` shows anything."""
    return _state["on"]


def stderr_is_terminal() -> bool:
    """Whether stderr is a terminal (a person watching; False where it cannot tell)."""
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


class _Lines:
    """One plain line per step (stderr not a terminal)."""

    def __init__(self, total: int, desc: str):
        self.total, self.desc, self.n = total, desc, 0

    def start(self, what: str) -> None:
        head = f"{_state['label']}: " if _state["label"] else ""
        print(f"{head}[{time.perf_counter() - _state['t0']:.1f} s] {self.desc} {self.n + 1}/{self.total}: {what}",
              file=sys.stderr, flush=True)

    def done(self) -> None:
        self.n += 1

    def close(self) -> None:
        pass


class _Bar:
    """A tqdm bar on a terminal: the step being computed shown after it."""

    def __init__(self, total: int, desc: str):
        from tqdm import tqdm

        head = f"{_state['label']}: " if _state["label"] else ""
        self.bar = tqdm(total=total, desc=f"{head}{desc}", file=sys.stderr, leave=False, dynamic_ncols=True,
                        mininterval=0.2, bar_format="{desc} {n_fmt}/{total_fmt} [{elapsed}]{postfix}")

    def start(self, what: str) -> None:
        self.bar.set_postfix_str(what, refresh=True)

    def done(self) -> None:
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


@contextlib.contextmanager
def steps(total: int, desc: str):
    """Report ``total`` steps of ``desc``: ``with steps(n, "baselines") as step: step("ISD series"); ...``.

    Each call ``step(what)`` says that step ``what`` starts (the previous one is done). Shows nothing
    when progress is off (:func:`progress_enabled`).

    Args:
        total: the number of steps (>= 0). desc: what they are, e.g. ``"baselines"``.

    Yields:
        ``step(what: str) -> None``.
    """
    if total <= 0 or not (_state["on"] or _LISTENERS):
        yield lambda what: None
        return
    shown = (_Bar if stderr_is_terminal() else _Lines)(int(total), desc) if _state["on"] else None
    started = [False]

    def step(what: str) -> None:
        for fn in list(_LISTENERS):
            fn(desc, str(what))
        if shown is None:
            return
        if started[0]:
            shown.done()
        started[0] = True
        shown.start(str(what))

    try:
        yield step
        if started[0] and shown is not None:
            shown.done()
    finally:
        if shown is not None:
            shown.close()
        for fn in list(_LISTENERS):
            fn(desc, None)


_LISTENERS: list = []


def add_step_listener(fn) -> None:
    """Call ``fn(desc, what)`` at the start of every step of :func:`steps`, shown or not, and ``fn(desc, None)``
    when a :func:`steps` block ends (a profiler's hook: :mod:`tmdopt.bench.commands` attributes compile and run
    time to the steps). An exception of ``fn`` propagates into the computation: keep it simple."""
    if not callable(fn):
        raise ValueError(f"fn must be callable, got {fn!r}")
    _LISTENERS.append(fn)


def remove_step_listener(fn) -> None:
    """Stop calling ``fn`` (added by :func:`add_step_listener`; nothing if it was not)."""
    while fn in _LISTENERS:
        _LISTENERS.remove(fn)


@contextlib.contextmanager
def counter(total: int, desc: str, unit: str, show: bool | None = None, stream=None):
    """A tqdm bar of ``total`` units of ``desc`` (e.g. the chunks of a sweep): ``with counter(n, "sweep",
    "chunks") as done: done(k)`` sets the count to ``k``.

    Args:
        total: the number of units. desc: the bar's label. unit: their name.
        show: True / False; ``None``: when progress is on (:func:`progress_enabled`) or stderr is a terminal.
        stream: where the bar goes (default stderr).

    Yields:
        ``done(k: int) -> None``.
    """
    on = (_state["on"] or stderr_is_terminal()) if show is None else bool(show)
    if not on:
        yield lambda k: None
        return
    from tqdm import tqdm

    head = f"{_state['label']}: " if _state["label"] else ""
    bar = tqdm(total=int(total), desc=f"{head}{desc}", unit=f" {unit}", file=sys.stderr if stream is None else stream,
               mininterval=0.2, dynamic_ncols=True)

    def done(k: int) -> None:
        bar.update(int(k) - bar.n)

    try:
        yield done
    finally:
        bar.close()
