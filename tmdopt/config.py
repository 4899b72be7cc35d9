"""The one place where tmdopt configures JAX.

Float64
    tmdopt works in float64 throughout: H2 norms of lightly damped modes, matrix
    exponentials over 1 ms steps and finite-difference checks all lose too many
    digits in float32. Importing :mod:`tmdopt` (which imports this module first)
    sets ``jax_enable_x64`` (a ``JAX_ENABLE_X64=0`` in the environment is overridden with a
    ``RuntimeWarning`` saying so). If you need float32 elsewhere in the same process, create
    arrays with an explicit ``dtype=jnp.float32``; tmdopt's own functions cast their
    inputs to float64.

Faster XLA compiles on CPU
    XLA's CPU compiler has two code generators for fused operations: the newer MLIR
    "fusion emitters" (jaxlib's default) and the older elemental emitters. For tmdopt's
    programs (many small fusions: scans over 4x4 to 8x8 matrices, closed-form
    polynomials) the older ones compile in about two thirds of the time: in the committed
    benchmark (2-core VM, fresh processes) the first time-domain value+gradient call of one
    design took 1.9 s instead of 3.0 s, and a cold ``python -m tmdopt.optimize --mu 0.2``
    5.2 s instead of 6.7 s, with the same output. The price is throughput of some large
    batches: a 1000-design time-domain RMS call ran ~1.3x slower, the value+gradient of
    10^5 H2 designs ~1.4x slower (others are faster; ``python -m tmdopt.bench`` measures
    both settings side by side, section ``compile_mode``). Most waits a person feels are compiles, so importing tmdopt
    appends ``--xla_cpu_use_fusion_emitters=false`` (:data:`FAST_COMPILE_FLAG`) to the
    ``XLA_FLAGS`` environment variable, only when all of these hold:

    * ``TMDOPT_FAST_COMPILE`` (:data:`FAST_COMPILE_ENV`) is not ``0``/``off``/``false``/``no``;
    * ``XLA_FLAGS`` does not mention ``xla_cpu_use_fusion_emitters`` already (your own
      choice, either way, is kept);
    * the installed jaxlib is one whose XLA knows the flag (0.6 up to 0.10, checked in
      each release's binary: XLA aborts the process on an unknown flag, so a jaxlib
      outside that range is left alone);
    * JAX's backend is not initialized yet (XLA reads the flags once, when the first
      computation starts; after that the flag would change nothing).

    The flag is read by XLA for the whole process, so it applies to your own JAX code run
    in the same process too, and it reaches subprocesses through the environment. It
    changes only XLA's CPU code generation (GPUs are not affected); results agree with the
    default to rounding (the test suite runs with it; the cache key of compiled programs
    includes ``XLA_FLAGS``, so programs compiled under either setting never mix).
    :func:`fast_compile_applied` says whether this import set it.

Compilation cache
    The only other process-wide JAX setting tmdopt makes is the persistent compilation cache
    (:mod:`tmdopt.core.compile_cache`: on for the ``python -m tmdopt.*`` commands, opt-in for the
    library), which changes no result. Per program, the tuning solver is compiled with its own XLA
    options (:data:`tmdopt.tuning.solver.FAST_COMPILE`: LLVM's expensive passes off), which touch no other program.
"""

from __future__ import annotations

import os
import re

import jax

__all__ = ["DTYPE", "X64_ENV", "FAST_COMPILE_ENV", "FAST_COMPILE_FLAG", "FAST_COMPILE_JAXLIB", "fast_compile_applied",
           "fast_compile_in_effect", "fast_compile_wanted", "without_fast_compile"]

X64_ENV = "JAX_ENABLE_X64"
"""JAX's environment variable for float64; tmdopt needs float64 and says so when it overrides an ``off``."""

if os.environ.get(X64_ENV, "").strip().lower() in ("0", "off", "false", "no"):
    import warnings

    warnings.warn(f"tmdopt works in float64: {X64_ENV}={os.environ[X64_ENV]!r} is overridden (jax_enable_x64 is "
                  "set on import; see tmdopt.config)", RuntimeWarning, stacklevel=2)
jax.config.update("jax_enable_x64", True)

DTYPE = "float64"

FAST_COMPILE_ENV = "TMDOPT_FAST_COMPILE"
"""Environment variable: ``0``/``off``/``false``/``no`` keeps XLA's default CPU code generator."""
FAST_COMPILE_FLAG = "--xla_cpu_use_fusion_emitters=false"
"""The XLA flag tmdopt adds to ``XLA_FLAGS`` (see the module docstring)."""
FAST_COMPILE_JAXLIB = ((0, 6), (0, 11))
"""jaxlib versions ``[low, high)`` (major, minor) whose XLA has the flag (checked in each release's binary)."""

_OFF = ("0", "off", "false", "no")


def _version(text: str) -> tuple:
    """``(major, minor)`` of a version string such as ``"0.10.2"`` (``(0, 0)`` if unreadable)."""
    m = re.match(r"(\d+)\.(\d+)", text or "")
    return (int(m.group(1)), int(m.group(2))) if m else (0, 0)


def fast_compile_wanted(environ, jaxlib_version: str) -> bool:
    """Whether the fast-compile flag should be added, given an environment and a jaxlib version.

    Pure: the rules of the module docstring except the backend check.

    Args:
        environ: mapping of environment variables (e.g. ``os.environ``).
        jaxlib_version: e.g. ``"0.10.2"``.

    Returns:
        True where :data:`FAST_COMPILE_FLAG` should be appended to ``XLA_FLAGS``.
    """
    if str(environ.get(FAST_COMPILE_ENV, "1")).strip().lower() in _OFF:
        return False
    if "xla_cpu_use_fusion_emitters" in environ.get("XLA_FLAGS", ""):
        return False
    low, high = FAST_COMPILE_JAXLIB
    return low <= _version(jaxlib_version) < high


def _backend_started() -> bool:
    """Whether JAX has created a backend (then XLA has read its flags). JAX has no public query; if
    its private one is missing, assume not started (the flag then is merely ineffective)."""
    try:
        from jax._src import xla_bridge

        return bool(getattr(xla_bridge, "_backends", {}))
    except Exception:  # pragma: no cover - depends on JAX internals
        return False


def _apply_fast_compile() -> bool:
    import jaxlib

    if not fast_compile_wanted(os.environ, getattr(jaxlib, "__version__", "")) or _backend_started():
        return False
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {FAST_COMPILE_FLAG}".strip()
    return True


_FAST_COMPILE = _apply_fast_compile()


def fast_compile_applied() -> bool:
    """Whether importing tmdopt added :data:`FAST_COMPILE_FLAG` to ``XLA_FLAGS`` in this process."""
    return _FAST_COMPILE


def fast_compile_in_effect() -> bool:
    """Whether ``XLA_FLAGS`` holds :data:`FAST_COMPILE_FLAG` (added by this import, or inherited from a
    parent process that imported tmdopt, or set by you)."""
    return FAST_COMPILE_FLAG in os.environ.get("XLA_FLAGS", "").split()


def without_fast_compile(environ) -> dict:
    """A copy of ``environ`` for a subprocess that must use XLA's default CPU code generator.

    A child process inherits ``XLA_FLAGS`` with the flag that this process's import of tmdopt may
    have added (and a flag already in ``XLA_FLAGS`` is kept as the user's choice), so
    ``TMDOPT_FAST_COMPILE=0`` alone would not undo it: this removes the flag and sets that variable.

    Args:
        environ: mapping of environment variables (e.g. ``os.environ``).

    Returns:
        dict: the environment without :data:`FAST_COMPILE_FLAG` in ``XLA_FLAGS`` and with
        ``TMDOPT_FAST_COMPILE=0``.
    """
    env = dict(environ)
    flags = " ".join(f for f in env.get("XLA_FLAGS", "").split() if f != FAST_COMPILE_FLAG)
    if flags:
        env["XLA_FLAGS"] = flags
    else:
        env.pop("XLA_FLAGS", None)
    env[FAST_COMPILE_ENV] = "0"
    return env
