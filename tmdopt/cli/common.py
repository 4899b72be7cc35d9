"""The one CLI layer of every ``python -m tmdopt.*`` command.

Each command builds an :class:`argparse.ArgumentParser` (with the shared
options of :func:`add_road_options` and :func:`add_json_option`), and hands it
with its body to :func:`run`. The body checks its options and output paths
*before* any computation (:func:`option`, :func:`road_from_args`,
:func:`check_writable`, :func:`check_output_folder`, :func:`check_distinct_outputs`)
and raises :class:`CliError` (or lets a ``ValueError`` through) on a user error;
:func:`run` turns either into one line ``PROG: error: MESSAGE`` on stderr and exit
code 2, the way argparse reports its own errors. Results are written with
:func:`emit_json` (through :mod:`tmdopt.core.fileio`: atomically for a file, through
for a device or pipe, never replacing a link).
"""

from __future__ import annotations

import argparse
import os
import signal
import stat
import sys
import tempfile
import threading

from tmdopt.core import checks
from tmdopt.core.compile_cache import enable_for_cli
from tmdopt.core.fileio import json_text, output_kind, remove_unfinished, write_text
from tmdopt.core.progress import enable_for_cli as enable_progress_for_cli
from tmdopt.core.progress import progress_state, restore_progress, stderr_is_terminal
from tmdopt.roads.profiles import DEFAULT_BAND
from tmdopt.models.plant import SPECTRAL_POINTS
from tmdopt.roads.psd import ISO8608, RoadPSD, Sine, iso_class
from tmdopt.files.vehicles import load_vehicle, vehicle_names


class CliError(Exception):
    """A user error: printed as one line 'PROG: error: MESSAGE' on stderr, exit code 2."""


def _one_line(message) -> str:
    return " ".join(str(message).split("\n")).strip() or "invalid input"


def run(prog: str, parser: argparse.ArgumentParser, body, argv=None, compile_cache: bool = True) -> int:
    """Parse ``argv`` with ``parser`` and return ``body(args)``.

    argparse's own errors (unknown option, bad type) exit through ``SystemExit`` with code 2 and one
    line ``prog: error: message (see --help)``; ``--help`` exits 0.

    Args:
        prog: the command as shown in error messages, e.g. ``"python -m tmdopt.validate"``.
        parser: the command's parser.
        body: ``body(args) -> int`` (the exit code; ``None`` counts as 0).
        argv: the arguments (default ``sys.argv[1:]``).
        compile_cache: switch on the persistent compilation cache before ``body``
            (:func:`tmdopt.core.compile_cache.enable_for_cli`; ``TMDOPT_CACHE=0`` keeps it off).

    Returns:
        The exit code: ``body``'s, or 2 when ``body`` raised :class:`CliError` or
        ``ValueError``; the message is then printed as one line
        ``prog: error: message`` on stderr, never as a traceback (a warning, e.g. a probable unit
        mistake, as one line ``prog: warning: message``). Ctrl-C: one line, 130; a
        closed output pipe (``| head``): one line, 141.
    """
    one_line_errors(prog, parser)
    args = parser.parse_args(argv)
    import warnings

    saved = progress_state()

    def one_line(message, category, filename, lineno, file=None, line=None):
        print(f"{prog}: warning: {message}", file=sys.stderr)

    try:
        with warnings.catch_warnings():
            warnings.showwarning = one_line  # a warning is one line on stderr, as an error is
            if compile_cache:
                enable_for_cli()
            enable_progress_for_cli(prog)
            if argv is None or _PROCESS["command"]:  # the process's own command line: Ctrl-C ends the process
                rc = interruptible(body, args)
            else:  # called in-process (a notebook, a test): Ctrl-C is the caller's KeyboardInterrupt
                rc = body(args)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's last flush
    except (CliError, ValueError) as e:
        return _fail(prog, e)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except _Interrupted:  # the body's thread is still inside a compiled program: stop the process now
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()  # what was printed stays printed
            except (OSError, ValueError):
                pass
        clear = "\r\x1b[K" if stderr_is_terminal() else ""  # over a progress bar's line
        print(f"{clear}{prog}: interrupted", file=sys.stderr, flush=True)
        remove_unfinished()
        os._exit(130)
    except BrokenPipeError:
        _quiet_stdout()
        print(f"{prog}: stopped: the output pipe was closed", file=sys.stderr)
        return 141
    finally:
        restore_progress(saved)  # a command run in-process leaves the library's progress setting as it was
    return 0 if rc is None else int(rc)


class _Interrupted(Exception):
    """Ctrl-C while the command's body still runs in its thread."""


_PROCESS = {"command": False}


def process_command() -> None:
    """Say that this process runs a command from its own command line (the ``tmdopt`` dispatcher passes the
    subcommand its arguments as a list): :func:`run` then lets Ctrl-C end the process at once."""
    _PROCESS["command"] = True


def interruptible(body, *args):
    """``body(*args)``, run so that Ctrl-C stops the command within a fraction of a second.

    Python handles a signal only between bytecodes of the main thread, and a compiled XLA program
    (a compile of tens of seconds, a long solve) holds the main thread until it returns. So the body runs
    in a worker thread while the main thread waits in short joins: Ctrl-C interrupts the wait at once and
    :func:`run` ends the process (exit 130, one line, output flushed, unfinished temporary files removed).
    :func:`run` does this only for the process's own command line (``argv`` None, or
    :func:`process_command`); elsewhere (not the main thread, or a SIGINT handler other than Python's
    default) the body runs directly.

    Raises:
        What ``body`` raises; ``_Interrupted`` on Ctrl-C while it runs.
    """
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return body(*args)
    box = {}

    def target():
        try:
            box["rc"] = body(*args)
        except BaseException as e:  # re-raised in the main thread, as if the body ran there
            box["error"] = e

    worker = threading.Thread(target=target, name="tmdopt-command", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(0.05)
    except KeyboardInterrupt:
        raise _Interrupted() from None
    if "error" in box:
        raise box.pop("error")
    return box.get("rc")


def one_line_errors(prog: str, parser: argparse.ArgumentParser) -> None:
    """Make argparse's own errors (unknown option, bad choice, missing argument) one line on stderr with exit 2,
    ``prog: error: message (see --help)``, not the usage block (that is ``--help``'s)."""
    def error(message):
        parser.exit(2, f"{prog}: error: {message} (see --help)\n")

    parser.error = error


def _quiet_stdout() -> None:
    """Point stdout at the null device: the reader of a pipe has gone, and the interpreter's last
    flush of stdout would otherwise raise again (a traceback at exit)."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError):
        pass


def _fail(prog: str, e) -> int:
    print(f"{prog}: error: {_one_line(e)}", file=sys.stderr)
    return 2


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
    ap.add_argument("--gd0", type=float, default=None, help="Gd(n0), m^3, instead of the class's (overrides --road-class)")
    ap.add_argument("--waviness", type=float, default=2.0, help="ISO 8608 waviness w (default 2: exact H2; any other: "
                    "band-limited RMS over 0.011-2.83 cycles/m by quadrature)")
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
    w, gd0 = getattr(args, "waviness", 2.0), getattr(args, "gd0", None)
    option("--waviness", checks.positive, "waviness", w)
    how = ("exact H2 RMS" if w == 2.0 else
           f"band-limited RMS over {DEFAULT_BAND[0]:g}-{DEFAULT_BAND[1]:g} cycles/m by {SPECTRAL_POINTS}-point quadrature")
    if gd0 is not None:
        option("--gd0", checks.positive, "gd0", gd0)
        road = RoadPSD(float(gd0), float(args.speed), float(w))
        return road, f"Gd(n0) = {gd0 * 1e6:g}e-6 m^3 (ISO 8608 class {iso_class(gd0)}), w = {w:g} at {args.speed:g} m/s; {how}"
    road = option("--road-class", ISO8608, args.road_class, args.speed, float(w))
    key = str(args.road_class).strip().upper()
    return road, (f"ISO 8608 class {key} (Gd(n0) = {road.gd0 * 1e6:g}e-6 m^3, w = {w:g}) at "
                  f"{args.speed:g} m/s; {how}")


def add_json_option(ap, help: str = "write the result as JSON ('-' for stdout)") -> None:  # noqa: A002
    """Add ``--json PATH|-`` (default None: no JSON).

    Args:
        ap: the :class:`argparse.ArgumentParser`.
        help: its help text.
    """
    ap.add_argument("--json", default=None, metavar="PATH", help=help)


def check_writable(opt: str, path: str) -> None:
    """Check, before any work, that the file ``path`` can be written.

    ``'-'`` (stdout) and ``None`` (no output) are always fine. A character or
    block device or a FIFO (``/dev/null``, ``/dev/stdout`` on a terminal or
    pipe) is written through (:func:`tmdopt.fileio.atomic_write`): only its own
    write permission counts. A symbolic link is followed: its target's folder
    must be writable (the target is written there, the link is kept).

    Args:
        opt: the option, for the message (``"--json"``).
        path: the output file.

    Raises:
        CliError: the folder of ``path`` (of its link's target) does not exist
            (or is not a folder), ``path`` is a folder or a socket, its links
            cannot be followed, or the folder / existing file is not writable.
    """
    if path is None or path == "-":
        return
    try:
        kind = output_kind(path)
    except OSError as e:
        raise CliError(f"{opt}: cannot follow {path!r}: {e.strerror or e}") from None
    if kind == "folder":
        raise CliError(f"{opt}: is a folder: {path!r}")
    if kind == "stream":
        if stat.S_ISSOCK(os.stat(path).st_mode):
            raise CliError(f"{opt}: is a socket, not a file: {path!r}")
        if not os.access(path, os.W_OK):
            raise CliError(f"{opt}: file is not writable: {path!r}")
        return
    target = os.path.realpath(path) if os.path.islink(path) else path
    folder = os.path.dirname(os.path.abspath(target))
    if not os.path.isdir(folder):
        what = "is not a folder" if os.path.exists(folder) else "folder does not exist"
        raise CliError(f"{opt}: {what}: {folder!r}")
    if not os.access(folder, os.W_OK | os.X_OK) or not _can_create(folder):
        raise CliError(f"{opt}: folder is not writable: {folder!r}")
    if os.path.exists(target) and not os.access(target, os.W_OK):
        raise CliError(f"{opt}: file is not writable: {path!r}")


def _file_identity(path: str):
    """What ``path`` names, for :func:`check_distinct_outputs`: ``None`` for a device, FIFO or socket
    (written through, never replaced), ``("inode", st_dev, st_ino)`` for an existing file or folder
    (links and hard links give the same), else ``("path", realpath)`` (a new file, also through a
    dangling link)."""
    try:
        st = os.stat(path)
    except OSError:
        return ("path", os.path.realpath(path))
    if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
        return None
    return ("inode", st.st_dev, st.st_ino)


def check_distinct_outputs(outputs, inputs=()) -> None:
    """Check, before any work, that no output would overwrite an input or another output.

    Files are compared by identity: an existing file by ``(st_dev, st_ino)``
    (so a symbolic or hard link to it is the same file), a new one by
    :func:`os.path.realpath` (so is a dangling link to it). A character or
    block device, FIFO or socket is never replaced (it is written through,
    :func:`tmdopt.fileio.atomic_write`), so ``/dev/null`` or ``/dev/stdout``
    may serve as several outputs, or as an output and an input.

    Args:
        outputs: ``(option, path)`` pairs of the files the command writes, in
            the order of the messages; ``None`` and ``'-'`` (stdout) are skipped.
        inputs: ``(option, path)`` pairs of the files it reads (``None``
            skipped), e.g. ``("--car", "car.toml")``.

    Raises:
        CliError: naming both options and the path, e.g. ``--json: 'car.toml'
            is also the input of --car; refusing to overwrite it``.
    """
    seen_in = [(opt, p, _file_identity(p)) for opt, p in inputs if p is not None and p != "-"]
    seen_out = []
    for opt, path in outputs:
        if path is None or path == "-":
            continue
        ident = _file_identity(path)
        if ident is None:
            continue
        for other, _, o_ident in seen_in:
            if ident == o_ident:
                raise CliError(f"{opt}: {path!r} is also the input of {other}; refusing to overwrite it")
        for other, _, o_ident in seen_out:
            if ident == o_ident:
                raise CliError(f"{opt}: {path!r} is also the output of {other}; refusing to write both to one file")
        seen_out.append((opt, path, ident))


def vehicle_input(args) -> list:
    """The ``inputs`` entry of ``--car`` for :func:`check_distinct_outputs`: ``[("--car", path)]``
    when it names a vehicle file, ``[]`` without ``--car`` or for a named vehicle (``golden_car``)."""
    car = getattr(args, "car", None)
    return [("--car", car)] if car is not None and str(car) not in vehicle_names() else []


def _can_create(folder: str, folder_too: bool = False) -> bool:
    """Whether a file (and, with ``folder_too``, a folder) can really be made in ``folder``:
    ``os.access`` says yes to root everywhere, and knows nothing of e.g. /proc. The probe is
    removed at once."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmdopt-probe-")
        os.close(fd)
        os.unlink(tmp)
        if folder_too:
            os.rmdir(tempfile.mkdtemp(dir=folder, prefix=".tmdopt-probe-"))
    except OSError:
        return False
    return True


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
        if not os.access(path, os.W_OK | os.X_OK) or not _can_create(path, folder_too=True):
            raise CliError(f"{opt}: folder is not writable: {path!r}")
        return
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        what = "is not a folder" if os.path.exists(parent) else "parent folder does not exist"
        raise CliError(f"{opt}: {what}: {parent!r}")
    if not os.access(parent, os.W_OK | os.X_OK) or not _can_create(parent, folder_too=True):
        raise CliError(f"{opt}: parent folder is not writable: {parent!r}")


def emit_json(path, obj, text: str | None = None) -> None:
    """Print the human-readable ``text`` and write ``obj`` as JSON.

    Args:
        path: ``'-'``: ``text`` goes to stderr and the JSON (indent 2) to
            stdout; a file name: ``text`` to stdout and the JSON written by
            :func:`tmdopt.core.fileio.write_text` (atomically for a file, through
            for a device or pipe, a link's target for a link); ``None``:
            ``text`` only.
        obj: the JSON-able result; ``inf`` / ``nan`` are written as ``null`` (strict JSON,
            :func:`tmdopt.core.fileio.strict_json`).
        text: the report to print, if any.
    """
    if path == "-":
        if text is not None:
            print(text, file=sys.stderr)
        print(json_text(obj))
        return
    if text is not None:
        print(text)
    if path:
        write_text(path, json_text(obj) + "\n")


# ---------------------------------------------------------------------------------------------
# Vehicles: --car NAME|PATH and --set SECTION.KEY=VALUE for every command that simulates a car
# ---------------------------------------------------------------------------------------------

_UNSET = object()


def add_vehicle_options(ap, aliases=()) -> None:
    """Add ``--car NAME|PATH`` (default the paper's car; also under the option names ``aliases``, e.g.
    ``("--vehicle",)``) and ``--set SECTION.KEY=VALUE`` (repeatable).

    Commands that take them run through :func:`run_with_vehicle`.
    """
    ap.add_argument("--car", *aliases, dest="car", default=None, metavar="NAME|PATH",
                    help="vehicle: a named one (golden_car, heavy_truck, paper_car) or a .toml/.json vehicle file "
                    "(see tmdopt.files.vehicles; default paper_car); its [tmd], [road] and [study] become the defaults")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override one value of the vehicle, e.g. car.ks=30000 or tmd.mu=0.1 (repeatable)")


def vehicle_defaults(vehicle, dests, explicit=()) -> dict:
    """Parser defaults from a vehicle's ``[tmd]``, ``[road]`` and ``[study]`` (only for the options
    the command has: ``dests``); ``explicit`` names the options given on the command line (a file's
    ``road.gd0`` yields to an explicit ``--road-class``)."""
    st, rd = vehicle.study, vehicle.road
    d = {"mu": vehicle.tmd.get("mu"), "speed": rd.get("speed"), "waviness": rd.get("waviness"),
         "road_class": rd.get("class"), "starts": st.get("starts"), "seed": st.get("seed"),
         "baselines": st.get("baselines"), "tune": ",".join(st["tune"]) if "tune" in st else None}
    if "gd0" in rd and "road_class" not in explicit:
        d["gd0"] = rd["gd0"]
    obj = st.get("objective")
    d["objective"] = ",".join(f"{k}={v:g}" for k, v in obj.items()) if isinstance(obj, dict) else obj
    if "constraints" in st:
        d["constraint"] = list(st["constraints"]) or ["none"]
    if "bounds" in st:
        d["bound"] = [f"{k}={lo!r}:{hi!r}" for k, (lo, hi) in st["bounds"].items()]
    return {k: v for k, v in d.items() if v is not None and k in dests}


def run_with_vehicle(prog: str, parser: argparse.ArgumentParser, body, argv=None) -> int:
    """:func:`run` for a command with :func:`add_vehicle_options`.

    The vehicle (``--car``, ``--set``) is read first; its file's ``[tmd]``, ``[road]`` and
    ``[study]`` become the parser's defaults (:func:`vehicle_defaults`), so an option given on the
    command line still wins; ``body(args)`` finds the resolved :class:`tmdopt.files.vehicles.Vehicle` in
    ``args.vehicle``. A bad vehicle file or override: exit 2, one line naming the file, line and key.
    """
    one_line_errors(prog, parser)
    pre, _ = parser.parse_known_args(argv)
    try:
        vehicle = load_vehicle(pre.car, pre.overrides)
        ns = argparse.Namespace(road_class=_UNSET, gd0=_UNSET)
        parser.parse_known_args(argv, namespace=ns)
        explicit = {k for k, v in vars(ns).items() if v is not _UNSET}
        defaults = vehicle_defaults(vehicle, set(vars(pre)), explicit)
        parser.set_defaults(**defaults)
    except (CliError, ValueError) as e:
        return _fail(prog, e)

    def with_vehicle(args):
        args.vehicle = vehicle
        for dest, default in defaults.items():  # argparse appends to a list default: the command line replaces it
            got = getattr(args, dest)
            if isinstance(default, list) and got is not default and got[:len(default)] == default:
                setattr(args, dest, got[len(default):])
        return body(args)

    return run(prog, parser, with_vehicle, argv)


def parse_bound(text: str):
    """``"k_tmd=100:1e6"`` -> ``("k_tmd", (100.0, 1e6))``."""
    try:
        name, rng = text.split("=", 1)
        lo, hi = rng.split(":", 1)
        return name.strip(), (float(lo), float(hi))
    except ValueError:
        raise ValueError(f"expected NAME=LO:HI (e.g. k_tmd=100:1e6), got {text!r}") from None
