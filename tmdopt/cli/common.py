"""The one CLI layer of every ``python -m tmdopt.*`` command.

Each command builds an :class:`argparse.ArgumentParser` (with the shared
options of :func:`add_road_options` and :func:`add_json_option`), and hands it
with its body to :func:`run`. The body checks its options and output paths
*before* any computation (:func:`option`, :func:`road_from_args`,
:func:`check_writable`, :func:`check_output_folder`) and raises
:class:`CliError` (or lets a ``ValueError`` through) on a user error; :func:`run`
turns either into one line ``PROG: error: MESSAGE`` on stderr and exit code 2,
the way argparse reports its own errors. Results are written with
:func:`emit_json` (atomically, through :mod:`tmdopt.fileio`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from tmdopt import checks
from tmdopt.compile_cache import enable_for_cli
from tmdopt.fileio import write_text
from tmdopt.roads import ISO8608, Sine


class CliError(Exception):
    """A user error: printed as one line 'PROG: error: MESSAGE' on stderr, exit code 2."""


def _one_line(message) -> str:
    return " ".join(str(message).split("\n")).strip() or "invalid input"


def run(prog: str, parser: argparse.ArgumentParser, body, argv=None, compile_cache: bool = True) -> int:
    """Parse ``argv`` with ``parser`` and return ``body(args)``.

    argparse's own errors (unknown option, bad type, ``--help``) still exit
    through ``SystemExit`` (code 2, or 0 for ``--help``), as argparse does.

    Args:
        prog: the command as shown in error messages, e.g. ``"python -m tmdopt.validate"``.
        parser: the command's parser.
        body: ``body(args) -> int`` (the exit code; ``None`` counts as 0).
        argv: the arguments (default ``sys.argv[1:]``).
        compile_cache: switch on the persistent compilation cache before ``body``
            (:func:`tmdopt.compile_cache.enable_for_cli`; ``TMDOPT_CACHE=0`` keeps it off).

    Returns:
        The exit code: ``body``'s, or 2 when ``body`` raised :class:`CliError` or
        ``ValueError``; the message is then printed as one line
        ``prog: error: message`` on stderr, never as a traceback.
    """
    args = parser.parse_args(argv)
    try:
        if compile_cache:
            enable_for_cli()
        rc = body(args)
    except (CliError, ValueError) as e:
        print(f"{prog}: error: {_one_line(e)}", file=sys.stderr)
        return 2
    return 0 if rc is None else int(rc)


def option(name: str, fn, *args, **kwargs):
    """Call ``fn(*args, **kwargs)``, blaming option ``name`` for a ``ValueError``.

    Args:
        name: the option, e.g. ``"--tune"``.
        fn: the parser or check to call.
        *args: positional arguments for ``fn``.
        **kwargs: keyword arguments for ``fn``.

    Returns:
        What ``fn`` returns.

    Raises:
        CliError: ``f"{name}: {e}"`` when ``fn`` raised ``ValueError`` ``e``.
    """
    try:
        return fn(*args, **kwargs)
    except ValueError as e:
        raise CliError(f"{name}: {e}") from None


def add_road_options(ap, *, sine: bool = False, road_class: str = "C", speed: float = 20.0) -> None:
    """Add the road options read by :func:`road_from_args`.

    ``--road-class`` (ISO 8608 A-H) and ``--speed`` (m/s); with ``sine=True``
    also ``--input {random,sine}`` (default random), ``--sine-amp`` (m, default
    0.06) and ``--sine-freq`` (Hz, default 2).

    Args:
        ap: the :class:`argparse.ArgumentParser` (or argument group).
        sine: also offer the paper's sine road.
        road_class: default ISO 8608 class.
        speed: default vehicle speed, m/s.
    """
    ap.add_argument("--road-class", default=road_class,
                    help=f"ISO 8608 class A-H (default {road_class}, geometric-mean Gd(n0))")
    ap.add_argument("--speed", type=float, default=speed, help=f"vehicle speed, m/s (default {speed:g})")
    if sine:
        ap.add_argument("--input", choices=("random", "sine"), default="random",
                        help="random road (H2) or sine (steady state)")
        ap.add_argument("--sine-amp", type=float, default=0.06, help="sine road amplitude, m (default 0.06)")
        ap.add_argument("--sine-freq", type=float, default=2.0, help="sine road frequency, Hz (default 2)")


def road_from_args(args):
    """The road the options of :func:`add_road_options` ask for, validated.

    Args:
        args: the parsed namespace (``input`` absent means random).

    Returns:
        ``(road, description)``: :func:`tmdopt.ISO8608` ``(class, speed)`` or
        :class:`tmdopt.Sine` ``(amp, freq)`` (``--input sine``), and a one-line
        description such as ``"ISO 8608 class C (Gd(n0) = 256e-6 m^3, w = 2) at
        20 m/s; exact H2 RMS"`` or ``"sine road 0.06 m at 2 Hz; steady-state RMS"``.

    Raises:
        CliError: naming the option: unknown class, speed / amplitude / frequency
            not finite and > 0.
    """
    if getattr(args, "input", "random") == "sine":
        option("--sine-amp", checks.positive, "sine amplitude", args.sine_amp)
        option("--sine-freq", checks.positive, "sine frequency", args.sine_freq)
        return Sine(args.sine_amp, args.sine_freq), f"sine road {args.sine_amp:g} m at {args.sine_freq:g} Hz; steady-state RMS"
    option("--speed", checks.positive, "speed", args.speed)
    road = option("--road-class", ISO8608, args.road_class, args.speed)
    key = str(args.road_class).strip().upper()
    return road, (f"ISO 8608 class {key} (Gd(n0) = {road.gd0 * 1e6:g}e-6 m^3, w = 2) at "
                  f"{args.speed:g} m/s; exact H2 RMS")


def add_json_option(ap, help: str = "write the result as JSON ('-' for stdout)") -> None:  # noqa: A002
    """Add ``--json PATH|-`` (default None: no JSON).

    Args:
        ap: the :class:`argparse.ArgumentParser`.
        help: its help text.
    """
    ap.add_argument("--json", default=None, metavar="PATH", help=help)


def check_writable(opt: str, path: str) -> None:
    """Check, before any work, that the file ``path`` can be written.

    ``'-'`` (stdout) and ``None`` (no output) are always fine.

    Args:
        opt: the option, for the message (``"--json"``).
        path: the output file.

    Raises:
        CliError: the folder of ``path`` does not exist (or is not a folder),
            ``path`` is a folder, or the folder / existing file is not writable.
    """
    if path is None or path == "-":
        return
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        what = "is not a folder" if os.path.exists(folder) else "folder does not exist"
        raise CliError(f"{opt}: {what}: {folder!r}")
    if os.path.isdir(path):
        raise CliError(f"{opt}: is a folder: {path!r}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CliError(f"{opt}: folder is not writable: {folder!r}")
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise CliError(f"{opt}: file is not writable: {path!r}")


def check_output_folder(opt: str, path: str) -> None:
    """Check, before any work, that the output folder ``path`` exists or can be made.

    Args:
        opt: the option, for the message (``"--out"``).
        path: the output folder (created later, one level, by the command).

    Raises:
        CliError: ``path`` exists and is not a writable folder, or it does not
            exist and its parent is missing or not writable.
    """
    if os.path.exists(path):
        if not os.path.isdir(path):
            raise CliError(f"{opt}: {path!r} is not a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise CliError(f"{opt}: folder is not writable: {path!r}")
        return
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        what = "is not a folder" if os.path.exists(parent) else "parent folder does not exist"
        raise CliError(f"{opt}: {what}: {parent!r}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CliError(f"{opt}: parent folder is not writable: {parent!r}")


def emit_json(path, obj, text: str | None = None) -> None:
    """Print the human-readable ``text`` and write ``obj`` as JSON.

    Args:
        path: ``'-'``: ``text`` goes to stderr and the JSON (indent 2) to
            stdout; a file name: ``text`` to stdout and the JSON written
            atomically (:func:`tmdopt.fileio.write_text`); ``None``: ``text``
            only.
        obj: the JSON-able result (``inf`` / ``nan`` allowed, as JSON
            extensions).
        text: the report to print, if any.
    """
    if path == "-":
        if text is not None:
            print(text, file=sys.stderr)
        print(json.dumps(obj, indent=2, allow_nan=True))
        return
    if text is not None:
        print(text)
    if path:
        write_text(path, json.dumps(obj, indent=2, allow_nan=True) + "\n")
