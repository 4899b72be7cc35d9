"""Persistent compilation cache: compiled XLA programs kept on disk between runs.

Most of the wait of a short command (``python -m tmdopt.optimize --mu 0.2``) is XLA
compiling the same programs as last time. With the cache on, JAX stores every compiled
executable in a folder and the next run loads it instead of compiling.

When it is on
    * Every ``python -m tmdopt.*`` command: on by default (:func:`tmdopt.cli.run` calls
      :func:`enable_for_cli`). ``TMDOPT_CACHE=0`` switches it off.
    * The library: off unless asked for, with ``TMDOPT_CACHE=1`` in the environment
      (read when :mod:`tmdopt` is imported) or by calling :func:`enable_compile_cache`.
    * If you configured JAX's own cache yourself (``JAX_COMPILATION_CACHE_DIR`` or
      ``jax.config.update("jax_compilation_cache_dir", ...)``), tmdopt leaves it alone.

Where
    ``$TMDOPT_CACHE_DIR``, else ``$XDG_CACHE_HOME/tmdopt``, else ``~/.cache/tmdopt``; inside
    it one folder per version set and machine, e.g.
    ``jax-0.10.2-jaxlib-0.10.2-tmdopt-0.1.0-x86_64-3f2a9c1e`` (the last part hashes the CPU
    model and its instruction-set flags, since XLA compiles for the host CPU). Upgrading
    tmdopt, JAX or jaxlib, or sharing a home folder between different machines, therefore
    starts an empty folder; old folders can be deleted at any time (nothing else is
    stored there), and so can the whole cache. Folders are created private (0700). Nothing
    is evicted: a folder grows by ~0.5 MB per distinct command line's programs.

Why it cannot give a wrong result
    Within a folder, JAX's key of an entry is a SHA-256 of the program (its StableHLO),
    the jaxlib version, the backend, the XLA flags and the compile options, so a changed
    program never finds an old entry. tmdopt stores each entry as
    ``CACHE_MAGIC + SHA-256(key + executable) + executable`` (:class:`VerifiedFileCache`) and
    writes it atomically (temporary file + rename): a truncated, garbled or foreign entry
    (another key's file copied over, a half-written file) fails the check and is treated
    as a miss: the program is compiled and the entry rewritten. Two processes can share a
    folder: readers see either no file or a complete one, and concurrent writers of the same
    key write the same program.

JAX internals
    The verified entry format plugs into JAX's cache object (``jax._src.compilation_cache``,
    which has no public hook). If a future JAX changes those internals, tmdopt falls back
    to JAX's own file cache in the same folder (:func:`cache_info` reports ``verified:
    False``); JAX then still checks its zlib/zstd stream, but would not catch an entry
    copied from another key.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import platform
import sys
import tempfile

import jax

CACHE_ENV = "TMDOPT_CACHE"
"""Environment variable: ``0``/``off``/``false``/``no`` disables the cache (also for the
commands), ``1``/``on``/``true``/``yes`` enables it for the library too."""
CACHE_DIR_ENV = "TMDOPT_CACHE_DIR"
"""Environment variable: the cache's base folder (default ``$XDG_CACHE_HOME/tmdopt`` or ``~/.cache/tmdopt``)."""
CACHE_MAGIC = b"TMDOPTC1"
"""First bytes of every entry tmdopt writes (format version 1)."""
CACHE_SUFFIX = "-tmdopt"
"""File name suffix of an entry (``<JAX key>-tmdopt``; JAX's own files end in ``-cache``)."""

_ON = ("1", "on", "true", "yes")
_OFF = ("0", "off", "false", "no")
_state = {"path": None, "verified": False, "rejected": 0}


def cache_setting() -> bool | None:
    """``True``/``False`` when ``TMDOPT_CACHE`` says on/off, ``None`` when it is unset or empty.

    Raises:
        ValueError: any other value (naming the variable and the value).
    """
    raw = os.environ.get(CACHE_ENV, "").strip().lower()
    if not raw:
        return None
    if raw in _ON:
        return True
    if raw in _OFF:
        return False
    raise ValueError(f"{CACHE_ENV} must be one of {'/'.join(_ON + _OFF)}, got {os.environ[CACHE_ENV]!r}")


def cache_root() -> str:
    """The base folder: ``$TMDOPT_CACHE_DIR``, ``$XDG_CACHE_HOME/tmdopt`` or ``~/.cache/tmdopt``."""
    if os.environ.get(CACHE_DIR_ENV):
        return os.path.abspath(os.path.expanduser(os.environ[CACHE_DIR_ENV]))
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(os.path.abspath(base), "tmdopt")


def _cpu_signature() -> str:
    """Machine architecture and 8 hex digits of the CPU model and instruction-set flags."""
    text = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as f:
            lines = [ln for ln in f if ln.split(":")[0].strip() in ("model name", "flags", "Features", "CPU part")]
        text += "".join(sorted(set(lines)))
    except OSError:
        pass
    return f"{platform.machine() or 'unknown'}-{hashlib.sha256(text.encode()).hexdigest()[:8]}"


def cache_dir(root: str | None = None) -> str:
    """The folder of this tmdopt / JAX / jaxlib version set on this machine, under ``root``
    (default :func:`cache_root`)."""
    if root is not None and not isinstance(root, (str, os.PathLike)):
        raise ValueError(f"root must be a folder path (str) or None, got {type(root).__name__}")
    import jaxlib

    tmdopt_version = getattr(sys.modules.get("tmdopt"), "__version__", "unknown")
    name = f"jax-{jax.__version__}-jaxlib-{jaxlib.__version__}-tmdopt-{tmdopt_version}-{_cpu_signature()}"
    return os.path.join(cache_root() if root is None else root, name)


def _digest(key: str, payload: bytes) -> bytes:
    return hashlib.sha256(key.encode("utf-8") + b"\0" + payload).digest()


class VerifiedFileCache:
    """Cache entries as files ``<key>-tmdopt`` holding ``CACHE_MAGIC + SHA-256(key, payload) + payload``.

    :meth:`get` returns ``None`` (a miss) for a missing, truncated, garbled or foreign entry;
    :meth:`put` writes atomically (temporary file in the folder, then rename). Used by JAX's
    compiler as its persistent cache (the ``CacheInterface`` methods ``get`` / ``put``).

    Args:
        path: the folder (created, 0700, if missing).
    """

    def __init__(self, path: str):
        self._path = pathlib.Path(path)
        self._path.mkdir(mode=0o700, parents=True, exist_ok=True)

    def file(self, key: str) -> pathlib.Path:
        """The entry's file."""
        return self._path / f"{key}{CACHE_SUFFIX}"

    def get(self, key: str) -> bytes | None:
        """The payload stored under ``key``, or ``None`` if there is no valid entry."""
        try:
            data = self.file(key).read_bytes()
        except OSError:
            return None
        head = len(CACHE_MAGIC) + 32
        magic, digest = data[: len(CACHE_MAGIC)], data[len(CACHE_MAGIC) : head]
        if len(data) <= head or magic != CACHE_MAGIC or digest != _digest(key, data[head:]):
            _state["rejected"] += 1
            return None
        return data[head:]

    def put(self, key: str, value: bytes) -> None:
        """Store ``value`` under ``key`` (atomically; replaces an invalid entry)."""
        fd, tmp = tempfile.mkstemp(dir=self._path, prefix=".tmp-")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(CACHE_MAGIC + _digest(key, value) + value)
            os.replace(tmp, self.file(key))
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    def clear(self) -> None:
        """Remove every entry."""
        for p in self._path.glob(f"*{CACHE_SUFFIX}"):
            p.unlink(missing_ok=True)


def _install(path: str) -> bool:
    """Make JAX's compiler use a :class:`VerifiedFileCache` at ``path``; False if JAX's
    internals are not as expected (then nothing was changed)."""
    try:
        from jax._src import compilation_cache as cc
        from jax._src.compilation_cache_interface import CacheInterface
    except ImportError:
        return False
    if not all(hasattr(cc, a) for a in ("_cache", "_cache_initialized", "_cache_initialized_mutex")):
        return False
    cls = type("TmdoptVerifiedCache", (VerifiedFileCache, CacheInterface), {})
    cache = cls(path)
    with cc._cache_initialized_mutex:
        cc._cache = cache
        cc._cache_initialized = True
    return True


def enable_compile_cache(path: str | None = None) -> str | None:
    """Switch JAX's persistent compilation cache on, in tmdopt's folder.

    Call it before the first computation (programs compiled earlier in the process are not
    stored). Every compiled program is stored, however short its compile
    (``jax_persistent_cache_min_compile_time_secs = 0``). Does nothing, returning ``None``,
    when ``TMDOPT_CACHE`` is off, when JAX's own cache folder was configured by the user,
    or when the folder cannot be created (a cache must never stop a computation).

    Args:
        path: the folder to use as is (default :func:`cache_dir`; with no path, a cache
            already on stays where it is).

    Returns:
        The folder in use, or ``None`` if the cache stays off.

    Raises:
        ValueError: ``TMDOPT_CACHE`` has a value other than on/off words.
    """
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"path must be a folder path (str) or None, got {type(path).__name__}")
    if cache_setting() is False:
        return None
    if path is None and _state["path"]:
        return _state["path"]  # already on
    configured = jax.config.jax_compilation_cache_dir
    if configured and configured != _state["path"]:
        return None  # the user's own JAX cache: leave it
    path = os.path.abspath(path or cache_dir())
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    # no extra XLA caches (GPU autotuning results) beside the verified executables; this also
    # keeps the folder's path out of the compile options, i.e. out of the keys
    jax.config.update("jax_persistent_cache_enable_xla_caches", "none")
    jax.config.update("jax_compilation_cache_dir", path)
    _state["verified"] = _install(path)
    _state["path"] = path
    return path


def enable_for_cli() -> str | None:
    """The commands' default: :func:`enable_compile_cache` unless ``TMDOPT_CACHE`` is off."""
    return enable_compile_cache()


def enable_from_env() -> str | None:
    """The library's opt-in: :func:`enable_compile_cache` only if ``TMDOPT_CACHE`` is on.

    A bad ``TMDOPT_CACHE`` value leaves the cache off here (the commands report it)."""
    try:
        on = cache_setting()
    except ValueError:
        return None
    return enable_compile_cache() if on else None


def cache_info() -> dict:
    """``{"path", "verified", "entries", "bytes", "rejected"}`` of the cache in use (path ``None``: off).

    ``entries`` / ``bytes``: the folder's entries (JAX's own ``-cache`` files too, in the
    fallback); ``rejected`` counts the invalid entries met by this process (treated as misses).
    """
    path = _state["path"]
    files = [f for f in pathlib.Path(path).iterdir() if f.name.endswith((CACHE_SUFFIX, "-cache"))] if path else []
    size = 0
    for p in files:
        try:
            size += p.stat().st_size
        except OSError:
            pass
    return {"path": path, "verified": bool(path and _state["verified"]), "entries": len(files), "bytes": size,
            "rejected": _state["rejected"]}
