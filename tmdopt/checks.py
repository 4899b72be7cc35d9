"""Input validation shared by the public API.

Values are checked only where they are concrete. Inside ``jax.jit``, ``vmap`` or
``grad`` the parameters are tracers whose values are unknown at trace time, so
these checks pass silently there; a traced non-physical design then shows up
as an *unstable* result (``inf`` metrics, ``stable == False``), never as a
silent finite number.
"""

from __future__ import annotations

import math
import sys

import jax
import numpy as np


def concrete(value):
    """Return ``value`` as a numpy array, or None if it is a JAX tracer."""
    leaves = jax.tree_util.tree_leaves(value)
    if any(isinstance(v, jax.core.Tracer) for v in leaves):
        return None
    return np.asarray(value, dtype=float)


def _require(name: str, value, ok, what: str) -> None:
    if isinstance(value, (int, float)) and not isinstance(value, bool):  # fast path for plain numbers
        if math.isfinite(value) and ok(value):
            return
    arr = concrete(value)
    if arr is None:
        return
    good = np.isfinite(arr) & ok(arr)
    if not np.all(good):
        bad = arr[~good].reshape(-1)
        shown = repr(arr.item()) if arr.size == 1 else f"{bad[:3].tolist()} (of shape {arr.shape})"
        raise ValueError(f"{name} must be {what}, got {shown}")


_MAX = sys.float_info.max  # v <= _MAX is False for inf and nan: one comparison chain checks finiteness


def positive(name: str, value) -> None:
    """Raise ValueError unless every entry of ``value`` is finite and > 0."""
    if type(value) is float and 0.0 < value <= _MAX:  # the common case, without a function call
        return
    _require(name, value, lambda a: a > 0, "finite and > 0")


def nonnegative(name: str, value) -> None:
    """Raise ValueError unless every entry of ``value`` is finite and >= 0."""
    if type(value) is float and 0.0 <= value <= _MAX:
        return
    _require(name, value, lambda a: a >= 0, "finite and >= 0")


def finite(name: str, value) -> None:
    """Raise ValueError unless every entry of ``value`` is finite."""
    if type(value) is float and -_MAX <= value <= _MAX:
        return
    _require(name, value, lambda a: np.ones_like(a, dtype=bool), "finite")
