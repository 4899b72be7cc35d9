"""File output that never replaces what it should not: atomic for files, written through for streams.

Every file tmdopt writes (CLI JSON, figures, benchmark and reproduction
results) goes through :func:`atomic_write`. What happens depends on what the
path names when the write starts:

* a regular file, or nothing yet: the content is written to a temporary name in
  the same folder and renamed onto the path, so a reader never sees a
  half-written file and an interrupted run leaves the previous file intact;
* a symbolic link (also a chain of them, or one whose target does not exist
  yet): the link is followed (:func:`os.path.realpath`) and its target is
  written that way, in the target's folder; the link itself stays as it was;
* a character or block device, a FIFO or a socket (``/dev/null``,
  ``/dev/stdout`` on a terminal or pipe, a named pipe): written through: the
  content is made in a temporary file of the system's temp folder, then copied
  into the path opened for writing, with no rename or ``chmod``, so the device
  or pipe (and any link to it) is left in place;
* a folder: :class:`IsADirectoryError`.
"""

from __future__ import annotations

import csv
import errno
import io
import json
import math
import os
import shutil
import stat
import sys
import tempfile


def output_kind(path: str) -> str:
    """What a write to ``path`` would do: ``"file"``, ``"stream"`` or ``"folder"``.

    Args:
        path: the output path (links are followed).

    Returns:
        ``"file"`` for a regular file or a path that does not exist yet (also
        through a link, dangling or not): written atomically;
        ``"stream"`` for a character / block device, FIFO or socket: written
        through; ``"folder"`` for a folder.

    Raises:
        OSError: the path cannot be looked up (e.g. a loop of links,
            :data:`errno.ELOOP`, or a folder on the way that cannot be searched).
    """
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "file"
    if stat.S_ISDIR(mode):
        return "folder"
    return "file" if stat.S_ISREG(mode) else "stream"


def atomic_write(path: str, write) -> None:
    """Call ``write(p)`` to produce the file ``path``, never replacing a link, device or pipe.

    A regular file or a new path: ``p`` is a temporary name in the target
    folder (same filesystem, so the rename is atomic), renamed onto the path
    when ``write`` returns and removed if it raises; the result is made
    world-readable (0644). A symbolic link is followed to its final target
    (:func:`os.path.realpath`), which is written in the same way in its own
    folder; the link is left unchanged. A character or block device, FIFO or
    socket is written through: ``p`` is a temporary file of the system's temp
    folder (a writer may need to seek, as matplotlib's PNG does), whose bytes
    are then copied into ``path`` opened for writing (no rename, no ``chmod``);
    Python's ``sys.stdout`` and ``sys.stderr`` are flushed first, so text
    printed before keeps its place when ``path`` is ``/dev/stdout``. The
    folder must exist (a missing folder is the caller's error, reported as such
    by the CLIs).

    Args:
        path: the output file.
        write: ``write(p)`` writes the whole content to the path ``p``.

    Raises:
        IsADirectoryError: ``path`` is a folder (nothing is written).
        OSError: from the lookup (e.g. a loop of links) or from ``write``.
    """
    kind = output_kind(path)
    if kind == "folder":
        raise IsADirectoryError(errno.EISDIR, "is a folder, not a file", path)
    if kind == "stream":
        _write_through(path, write)
        return
    target = os.path.realpath(path) if os.path.islink(path) else path
    folder = os.path.dirname(os.path.abspath(target))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.splitext(target)[1] or ".tmp")
    os.close(fd)
    _UNFINISHED.add(tmp)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        _UNFINISHED.discard(tmp)


def _write_through(path: str, write) -> None:
    """:func:`atomic_write` for a device, FIFO or socket: the content is made in a temporary file of the
    system's temp folder (some writers, e.g. matplotlib's PNG, need a file they can seek in), then copied
    into ``path`` opened for writing."""
    fd, tmp = tempfile.mkstemp(prefix="tmdopt-", suffix=os.path.splitext(path)[1] or ".tmp")
    os.close(fd)
    _UNFINISHED.add(tmp)
    try:
        write(tmp)
        for s in (sys.stdout, sys.stderr):  # text printed before keeps its place on /dev/stdout
            try:
                s.flush()
            except (AttributeError, OSError, ValueError):
                pass
        with open(tmp, "rb") as src, open(path, "wb") as dst:
            shutil.copyfileobj(src, dst)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
        _UNFINISHED.discard(tmp)


_UNFINISHED: set = set()
"""Temporary files of writes in progress (in any thread)."""


def unfinished(tmp: str) -> None:
    """Register ``tmp``, a temporary file being written, for :func:`remove_unfinished`; :func:`finished`
    takes it off (for writers outside this module, e.g. the compile cache's entries)."""
    _UNFINISHED.add(tmp)


def finished(tmp: str) -> None:
    """Take ``tmp`` off the list of :func:`unfinished` files."""
    _UNFINISHED.discard(tmp)


def remove_unfinished() -> None:
    """Remove the temporary files of writes still in progress: for a process that stops at once (Ctrl-C
    while another thread writes), so that no ``.tmp-*`` file is left beside an output."""
    for tmp in list(_UNFINISHED):
        try:
            os.unlink(tmp)
        except OSError:
            pass
        _UNFINISHED.discard(tmp)


def write_text(path: str, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through :func:`atomic_write`."""

    def write(p):
        with open(p, "w", encoding="utf-8") as f:
            f.write(text)

    atomic_write(path, write)


def strict_json(obj):
    """``obj`` with every non-finite float (inf, NaN: a value that does not exist or diverged) as
    ``None``, so that it serialises to strict JSON (``null``), which every parser reads."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    return obj


def json_text(obj) -> str:
    """Strict JSON text (indent 2) of ``obj``: non-finite numbers are ``null`` (:func:`strict_json`)."""
    return json.dumps(strict_json(obj), indent=2, sort_keys=False, allow_nan=False)


def write_json(path: str, obj) -> None:
    """Write ``obj`` as strict JSON (indent 2; non-finite numbers ``null``) to ``path`` through :func:`atomic_write`."""
    write_text(path, json_text(obj) + "\n")


def write_csv(path: str, header, rows) -> None:
    """Write a CSV (one ``header`` row, then ``rows``) to ``path`` through :func:`atomic_write`."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    write_text(path, buf.getvalue())


def save_figure(fig, path: str, dpi: int = 90) -> None:
    """Save a matplotlib figure as PNG through :func:`atomic_write` (no timestamp metadata: reproducible bytes)."""
    atomic_write(path, lambda p: fig.savefig(p, dpi=dpi, format="png", metadata={"Software": None}))
