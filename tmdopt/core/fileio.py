"""Atomic file output: write to a temporary name in the target folder, then rename.

Every file tmdopt writes (CLI JSON, figures, benchmark and reproduction
results) goes through :func:`atomic_write`, so a reader never sees a
half-written file and an interrupted run leaves the previous file intact.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile


def atomic_write(path: str, write) -> None:
    """Call ``write(tmp_path)`` to produce the file, then rename it onto ``path``.

    The temporary file lives in the target folder (same filesystem, so the
    rename is atomic) and is removed if ``write`` fails. The result is made
    world-readable (0644). The folder must exist (a missing folder is the
    caller's error, reported as such by the CLIs).
    """
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.splitext(path)[1] or ".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text(path: str, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""

    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)

    atomic_write(path, write)


def write_json(path: str, obj) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def write_csv(path: str, header, rows) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    write_text(path, buf.getvalue())


def save_figure(fig, path: str, dpi: int = 90) -> None:
    """Save a matplotlib figure atomically as PNG (no timestamp metadata: reproducible bytes)."""
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png", metadata={"Software": None}))
