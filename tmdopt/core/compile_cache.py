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

Whole programs
    The cache above saves XLA's compile, not JAX's tracing and lowering, which a new process
    repeats. :func:`cached_executable` also stores a whole compiled program (JAX's
    ``serialize_executable``) under a key of its static description, argument shapes, tmdopt's
    source files, the JAX/jaxlib/Python versions, JAX's configuration and ``XLA_FLAGS``
    (:func:`executable_key`), in the same verified entry format (``exe-<name>-<hash>-tmdopt``);
    a later process loads it without tracing. The tuning problem's solver
    (:func:`tmdopt.tuning.problem.solve`, behind every front end) uses it. On for the commands
    (short processes, where a re-run's trace is most of the wait); off for the library unless
    ``enable_compile_cache(whole_programs=True)`` (a long-lived process keeps its traces in
    memory anyway; they were also kept out of the test suite's workers while a worker crash was
    unexplained, which was later traced to a test's watchdog, unrelated to the cache; the default
    was not revisited). Loading an executable runs
    code from the folder, as JAX's own cache does: the folder is private (0700), and a folder
    anyone else can write to must not be used.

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
import stat
import re
import sys
import tempfile

import jax

from tmdopt.core.checks import env_switch
from tmdopt.core.fileio import finished, unfinished

CACHE_ENV = "TMDOPT_CACHE"
"""Environment variable: ``0``/``off``/``false``/``no`` disables the cache (also for the
commands), ``1``/``on``/``true``/``yes`` enables it for the library too."""
CACHE_DIR_ENV = "TMDOPT_CACHE_DIR"
"""Environment variable: the cache's base folder (default ``$XDG_CACHE_HOME/tmdopt`` or ``~/.cache/tmdopt``)."""
CACHE_MAGIC = b"TMDOPTC1"
"""First bytes of every entry tmdopt writes (format version 1)."""
CACHE_SUFFIX = "-tmdopt"
"""File name suffix of an entry (``<JAX key>-tmdopt``; JAX's own files end in ``-cache``)."""

_state = {"path": None, "verified": False, "rejected": 0, "bypass": False, "programs": False}


def cache_setting() -> bool | None:
    """``True``/``False`` when ``TMDOPT_CACHE`` says on/off, ``None`` when it is unset or empty.

    Raises:
        ValueError: any other value (naming the variable and the value).
    """
    return env_switch(CACHE_ENV)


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
        unfinished(tmp)  # a process stopped by Ctrl-C removes it (tmdopt.core.fileio.remove_unfinished)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(CACHE_MAGIC + _digest(key, value) + value)
            os.replace(tmp, self.file(key))
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        finally:
            finished(tmp)

    def clear(self) -> None:
        """Remove every entry."""
        for p in self._path.glob(f"*{CACHE_SUFFIX}"):
            p.unlink(missing_ok=True)


class _JaxFacingCache(VerifiedFileCache):
    """The cache JAX's compiler sees: a :class:`VerifiedFileCache` that is bypassed (every get a
    miss, every put dropped) while :func:`cached_executable` compiles a program to store whole,
    which must be compiled afresh (an executable JAX loaded from its cache serializes without
    its kernels on CPU: the copy fails when run)."""

    def get(self, key: str) -> bytes | None:
        return None if _state["bypass"] else super().get(key)

    def put(self, key: str, value: bytes) -> None:
        if not _state["bypass"]:
            super().put(key, value)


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
    cls = type("TmdoptVerifiedCache", (_JaxFacingCache, CacheInterface), {})
    cache = cls(path)
    with cc._cache_initialized_mutex:
        cc._cache = cache
        cc._cache_initialized = True
    return True


def enable_compile_cache(path: str | None = None, whole_programs: bool = False) -> str | None:
    """Switch JAX's persistent compilation cache on, in tmdopt's folder.

    Call it before the first computation (programs compiled earlier in the process are not
    stored). Every compiled program is stored, however short its compile
    (``jax_persistent_cache_min_compile_time_secs = 0``). Does nothing, returning ``None``,
    when ``TMDOPT_CACHE`` is off, when JAX's own cache folder was configured by the user,
    when the folder cannot be created (a cache must never stop a computation), or, with a
    ``RuntimeWarning``, when it or the folder holding it is another user's or writable by others
    (:func:`unsafe_folder`).

    Args:
        path: the folder to use as is (default :func:`cache_dir`; with no path, a cache
            already on stays where it is).
        whole_programs: also store and load whole programs (:func:`cached_executable`, the
            tuning problem's solver), which saves a new process its tracing too. The commands
            switch it on (:func:`enable_for_cli`); the library's default is off (see the module
            docstring).

    Returns:
        The folder in use, or ``None`` if the cache stays off.

    Raises:
        ValueError: ``TMDOPT_CACHE`` has a value other than on/off words.
    """
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"path must be a folder path (str) or None, got {type(path).__name__}")
    if not isinstance(whole_programs, bool):
        raise ValueError(f"whole_programs must be True or False, got {whole_programs!r}")
    if cache_setting() is False:
        return None
    if path is None and _state["path"]:
        _state["programs"] = _state["programs"] or whole_programs
        return _state["path"]  # already on
    configured = jax.config.jax_compilation_cache_dir
    if configured and configured != _state["path"]:
        return None  # the user's own JAX cache: leave it
    path = os.path.abspath(path or cache_dir())
    try:
        _make_private(path)
    except OSError:
        return None
    unsafe = unsafe_folder(path)
    if unsafe:
        import warnings

        warnings.warn(f"tmdopt: compile cache off: {unsafe} (anyone who can write there could plant a program this "
                      "process would run); use a folder of your own, mode 700, or TMDOPT_CACHE=0", RuntimeWarning,
                      stacklevel=2)
        return None
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    # no extra XLA caches (GPU autotuning results) beside the verified executables; this also
    # keeps the folder's path out of the compile options, i.e. out of the keys
    jax.config.update("jax_persistent_cache_enable_xla_caches", "none")
    jax.config.update("jax_compilation_cache_dir", path)
    _state["verified"] = _install(path)
    _state["path"] = path
    _state["programs"] = _state["programs"] or whole_programs
    return path


def _make_private(path: str) -> None:
    """Create ``path`` and every missing folder above it with mode 0700 (``os.makedirs`` gives its mode to
    the last one only; the others would follow the umask, e.g. 0775, which :func:`unsafe_folder` refuses)."""
    missing = []
    p = path
    while p and not os.path.isdir(p):
        missing.append(p)
        parent = os.path.dirname(p)
        if parent == p:
            break
        p = parent
    for folder in reversed(missing):
        try:
            os.mkdir(folder, 0o700)
        except FileExistsError:
            pass


def unsafe_folder(path: str) -> str | None:
    """Why the cache folder ``path`` (and the folder holding it) is not safe to load programs from, or None.

    As ssh treats its keys: each must belong to this user (or root) and be writable by no one else (no
    group or other write bit), since anyone who can write there could plant an executable.
    """
    uid = os.getuid() if hasattr(os, "getuid") else None
    for folder in (path, os.path.dirname(path)):
        try:
            st = os.stat(folder)
        except OSError as e:
            return f"{folder}: {e.strerror}"
        if uid is not None and st.st_uid not in (uid, 0):
            return f"{folder} belongs to another user (uid {st.st_uid})"
        if st.st_mode & 0o022 and not (folder != path and st.st_mode & 0o1000 and st.st_uid == 0):
            return f"{folder} is writable by its group or others (mode {stat.filemode(st.st_mode)})"
    return None


def enable_for_cli() -> str | None:
    """The commands' default: :func:`enable_compile_cache` with whole programs, unless ``TMDOPT_CACHE`` is off."""
    return enable_compile_cache(whole_programs=True)


def enable_from_env() -> str | None:
    """The library's opt-in: :func:`enable_compile_cache` only if ``TMDOPT_CACHE`` is on.

    A bad ``TMDOPT_CACHE`` value leaves the cache off here (the commands report it)."""
    try:
        on = cache_setting()
    except ValueError:
        return None
    return enable_compile_cache() if on else None


def cache_info() -> dict:
    """``{"path", "verified", "entries", "bytes", "rejected", "whole_programs"}`` of the cache in use (path ``None``: off).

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
            "rejected": _state["rejected"], "whole_programs": bool(path and _state["programs"])}


# ------------------------------------------------------------------ whole programs, trace included

EXECUTABLE_PREFIX = "exe-"
"""Key prefix of a stored whole program (:func:`cached_executable`): its file is
``exe-<name>-<SHA-256>-tmdopt`` beside JAX's entries."""
MAX_EXECUTABLES = 64
"""Loaded programs :func:`cached_executable` keeps in memory per process (the oldest go first)."""
_UNSTABLE = (" at 0x", "...")  # a repr with an address or numpy's elision is not a complete, stable key
_CONFIG_SKIP = ("compilation_cache", "persistent_cache", "log", "dump", "explain", "pprint", "traceback", "timeout")
_executables: dict = {}


def _source_digest() -> str:
    """SHA-256 of every ``.py`` file of the installed tmdopt package (computed once per process)."""
    if "source" not in _state:
        h = hashlib.sha256()
        root = pathlib.Path(__file__).resolve().parent.parent  # the tmdopt package (this file is in tmdopt/core)
        for p in sorted(root.rglob("*.py")):
            h.update(str(p.relative_to(root)).encode() + b"\0" + p.read_bytes() + b"\0")
        _state["source"] = h.hexdigest()
    return _state["source"]


def _config_text() -> str:
    """JAX's configuration values that can change a trace or a program (not the cache's own settings)."""
    values = jax.config.values
    return repr(sorted((k, repr(v)) for k, v in values.items() if not any(s in k for s in _CONFIG_SKIP)))


def _named_global(obj) -> str | None:
    """``module.qualname`` of an object importable under that name (a module-level function, class or
    jitted function), else ``None`` (a lambda, a closure, a bound method, an instance)."""
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if not isinstance(module, str) or not isinstance(qualname, str) or "<" in qualname:
        return None
    found = sys.modules.get(module)
    for part in qualname.split("."):
        found = getattr(found, part, None)
    return f"{module}.{qualname}" if found is obj else None


def static_text(obj) -> str | None:
    """A complete text of a static value, stable across processes, or ``None`` where there is none.

    Numbers, strings, bytes, ``None`` and enums by ``repr``; tuples, lists and dicts element by
    element; NamedTuples and dataclasses by type and every field (whatever their ``repr`` shows);
    module-level functions and classes (also jitted ones) and ``functools.partial`` of them by
    their importable name (their code is in the key's source hash); anything else (a lambda, a
    closure, an array, an arbitrary object) gives ``None``: no whole-program entry, never a key
    that misses what the program depends on.
    """
    import dataclasses
    import enum
    import functools

    if obj is None or isinstance(obj, (bool, int, float, complex, str, bytes, enum.Enum)):
        return f"{type(obj).__name__}:{obj!r}"
    if isinstance(obj, (tuple, list)):
        parts = [static_text(x) for x in obj]
        if None in parts:
            return None
        fields = getattr(type(obj), "_fields", None)
        head = _named_global(type(obj)) if fields is not None else type(obj).__name__
        return None if head is None else f"{head}({','.join(parts)})"
    if isinstance(obj, dict):
        parts = [(static_text(k), static_text(v)) for k, v in obj.items()]
        return None if any(None in p for p in parts) else "{" + ",".join(f"{k}:{v}" for k, v in parts) + "}"
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        head = _named_global(type(obj))
        parts = [static_text(getattr(obj, f.name)) for f in dataclasses.fields(obj)]
        return None if head is None or None in parts else f"{head}({','.join(parts)})"
    if isinstance(obj, functools.partial):
        parts = [static_text(obj.func), static_text(obj.args), static_text(obj.keywords)]
        return None if None in parts else f"partial({','.join(parts)})"
    name = _named_global(obj)
    return None if name is None else f"global:{name}"


def _check_key_args(name, static_key) -> None:
    if not isinstance(name, str) or not name.replace("_", "").isalnum():
        raise ValueError(f"name must be letters, digits and '_', got {name!r}")
    if not isinstance(static_key, str):
        raise ValueError(f"static_key must be a str (text of the static values), got {type(static_key).__name__}")


def executable_key(name: str, static_key: str, args: tuple, compiler_options: dict | None = None) -> str | None:
    """The key of a whole program: ``exe-<name>-<SHA-256>`` of the tmdopt sources, the JAX and
    jaxlib versions, the Python version, the backend and its devices, JAX's configuration,
    ``XLA_FLAGS``, the compiler options, ``static_key`` and the tree structure, shapes, dtypes and
    weak types of ``args``; ``None`` when ``static_key`` is not a complete, stable text (it holds an
    object address or an elided array) or ``args`` holds a tracer.

    Args:
        name: a short name of the program (letters, digits, ``_``), part of the file name.
        static_key: text of every static value the program is traced with (:func:`static_text`).
        args: the program's array arguments (a tuple of pytrees).
        compiler_options: XLA compiler options it is compiled with.
    """
    _check_key_args(name, static_key)
    if any(s in static_key for s in _UNSTABLE):
        return None
    leaves, tree = jax.tree_util.tree_flatten(args)
    if any(isinstance(x, jax.core.Tracer) for x in leaves):
        return None
    import jaxlib

    avals = [repr(jax.typeof(x)) for x in leaves]
    parts = [CACHE_MAGIC.decode(), _source_digest(), jax.__version__, jaxlib.__version__, sys.version,
             jax.default_backend(), repr(jax.devices()), _config_text(), os.environ.get("XLA_FLAGS", ""),
             repr(sorted((compiler_options or {}).items())), name, static_key, str(tree), repr(avals)]
    return f"{EXECUTABLE_PREFIX}{name}-" + hashlib.sha256("\0".join(parts).encode()).hexdigest()


def cached_executable(fn, name: str, static_key: str, args: tuple, compiler_options: dict | None = None,
                      path: str | None = None):
    """``jax.jit(fn)`` compiled for ``args``, kept on disk whole, so a later process skips tracing too.

    The persistent compilation cache saves XLA's compile, but every process still traces and
    lowers its programs (for the tuning problem's solver: ~2–3 s on 2 cores, most of a
    re-run's wait). With the cache on, this stores the compiled executable of ``fn`` under
    :func:`executable_key` (JAX's ``serialize_executable``, in a :class:`VerifiedFileCache`
    entry: a corrupt or foreign entry is a miss, then recompiled and rewritten) and loads it in
    later processes without tracing. A program that cannot be serialized, or has custom calls other
    than LAPACK's, is compiled and used as usual, just not stored; an entry that calls LAPACK is
    loaded after LAPACK is prepared (:func:`_prepare_lapack`). Loaded programs are kept in memory (:data:`MAX_EXECUTABLES`).

    The key must determine the program: ``fn`` must be a pure function of ``args`` whose trace
    depends only on tmdopt's code (hashed into the key) and ``static_key``; the caller passes
    :func:`static_text` of every static value (and no entry is made where that is ``None``).

    Args:
        fn: pure function of ``*args`` (pytrees of arrays).
        name, static_key, compiler_options: as in :func:`executable_key`.
        args: the arguments to compile for (shapes and dtypes; values are not part of the key).
        path: the folder of the entries (default: the compile cache's, :func:`cache_info`).

    Returns:
        A ``jax.stages.Compiled`` to call with ``*args``, or ``None`` when the cache is off or on
        without whole programs (and no ``path`` is given), JIT is disabled, or :func:`executable_key` gives no key (the caller then
        calls its ``jax.jit``).
    """
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"path must be a folder path (str) or None, got {type(path).__name__}")
    _check_key_args(name, static_key)  # whether or not the cache is on
    path = (_state["path"] if _state["programs"] else None) if path is None else os.fspath(path)
    if path is None or jax.config.jax_disable_jit:
        return None
    jax_cache = jax.config.jax_compilation_cache_dir
    if jax_cache and not (_state["verified"] and jax_cache == _state["path"]):
        return None  # a JAX cache tmdopt cannot bypass (the user's, or the fallback): no fresh compile guaranteed
    key = executable_key(name, static_key, args, compiler_options)
    if key is None:
        return None
    exe = _executables.get((path, key))
    if exe is not None:
        return exe
    import pickle
    import zlib

    from jax.experimental import serialize_executable

    store = VerifiedFileCache(path)
    blob = store.get(key)
    if blob is not None:
        try:
            payload, in_tree, out_tree, lapack = pickle.loads(zlib.decompress(blob))
            if lapack:
                _prepare_lapack()
            exe = serialize_executable.deserialize_and_load(payload, in_tree, out_tree)
        except Exception:  # a valid entry this jaxlib cannot load: a miss, rewritten below
            exe = None
            _state["rejected"] += 1
    if exe is None:
        _state["bypass"] = True  # compiled afresh, never loaded from (nor stored in) JAX's cache
        try:
            exe = jax.jit(fn, compiler_options=compiler_options).lower(*args).compile()
        finally:
            _state["bypass"] = False
        try:
            # custom calls: LAPACK kernels get their function pointers while JAX lowers a program that
            # calls them, which a loaded program skips (running it then crashes), so an entry records
            # whether it calls LAPACK and loading it prepares LAPACK first; any other custom call is
            # not stored
            targets = set(re.findall(r'custom_call_target="([^"]+)"', exe.as_text()))
            blob = None if any(not t.startswith("lapack_") for t in targets) else zlib.compress(pickle.dumps(
                (*serialize_executable.serialize(exe), bool(targets)), protocol=pickle.HIGHEST_PROTOCOL), 1)
        except Exception:  # not serializable (e.g. constants captured by the program): not stored
            blob = None
        if blob is not None:
            try:
                store.put(key, blob)
            except OSError:  # a full or read-only disk never stops a computation
                pass
    if len(_executables) >= MAX_EXECUTABLES:
        _executables.pop(next(iter(_executables)))
    _executables[(path, key)] = exe
    return exe


def _prepare_lapack() -> None:
    """Give JAX's CPU LAPACK kernels their function pointers, as lowering any LAPACK call does (once per
    process): lowers, without compiling, a 2×2 solve, a Cholesky factor and an eigendecomposition."""
    if _state.get("lapack"):
        return
    import jax.numpy as jnp
    import numpy as np

    eye = np.eye(2)
    for fn, args in ((jnp.linalg.solve, (eye, np.ones(2))), (jnp.linalg.cholesky, (eye,)), (jnp.linalg.eigh, (eye,))):
        jax.jit(fn).lower(*args)
    _state["lapack"] = True


def forget_executables() -> None:
    """Drop the programs :func:`cached_executable` holds in memory (the next call reads its folder)."""
    _executables.clear()
