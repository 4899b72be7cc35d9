"""Input validation shared by the public API.

Values are checked only where they are concrete. Inside ``jax.jit``, ``vmap`` or
``grad`` the parameters are tracers whose values are unknown at trace time, so
these checks pass silently there; the entry points then turn a traced
non-physical value into ``inf`` results (:func:`traced`, the ``valid`` masks of
the parameter types), and a traced non-physical design shows up as an
*unstable* result (``inf`` metrics, ``stable == False``), never as a silent
finite number.

Type checks (:func:`real`, :func:`field`, :func:`instance`, :func:`integer`) raise
ValueError naming the argument and what it expected (a str, None, complex value or
a wrong parameter type never reaches a traceback from deep inside).
"""

from __future__ import annotations

import math
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np


SWITCH_ON = ("1", "on", "true", "yes")
"""The values of an environment switch that mean on (case and surrounding spaces ignored)."""
SWITCH_OFF = ("0", "off", "false", "no")
"""The values that mean off."""


def env_switch(name: str) -> bool | None:
    """``True``/``False`` when environment variable ``name`` says on/off (:data:`SWITCH_ON`, :data:`SWITCH_OFF`),
    ``None`` when it is unset or empty.

    Raises:
        ValueError: any other value (naming the variable and the value).
    """
    raw = os.environ.get(name, "").strip().lower()
    if not raw:
        return None
    if raw in SWITCH_ON:
        return True
    if raw in SWITCH_OFF:
        return False
    raise ValueError(f"{name} must be one of {'/'.join(SWITCH_ON + SWITCH_OFF)}, got {os.environ[name]!r}")


def traced(value) -> bool:
    """Whether any leaf of the pytree ``value`` is a JAX tracer (inside a user's jit/vmap/grad)."""
    return any(isinstance(v, jax.core.Tracer) for v in jax.tree_util.tree_leaves(value))


def real(name: str, value):
    """``value`` as a real float numpy array, or None if it is traced.

    Raises:
        ValueError: naming ``name``, for None, a str/bytes, a mapping, a complex or
            non-numeric value.
    """
    if isinstance(value, jax.core.Tracer):
        return None
    if value is None or isinstance(value, (str, bytes, dict)):
        raise ValueError(f"{name} must be a real number or array, got {value!r}")
    if traced(value):
        return None
    try:
        arr = np.asarray(value)
    except Exception:  # ragged nestings and the like
        raise ValueError(f"{name} must be a real number or array, got {value!r}") from None
    if arr.dtype.kind == "c":
        raise ValueError(f"{name} must be real, got a complex value {value!r}"[:300])
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"{name} must be a real number or array, got {value!r}"[:300])
    return arr.astype(float)


def concrete(value):
    """Return ``value`` as a numpy float array, or None if it is a JAX tracer."""
    if traced(value):
        return None
    return real("value", value)


def one_number(value) -> float | None:
    """``value`` as a float where it is one concrete real number other than a Python one: a NumPy
    scalar (not a bool) or a 0-d NumPy or JAX array that is not a tracer; else None."""
    if isinstance(value, (np.floating, np.integer)):
        return float(value)
    if isinstance(value, np.ndarray):
        return float(value) if value.shape == () and value.dtype.kind in "fiu" else None
    if (isinstance(value, jax.Array) and not isinstance(value, jax.core.Tracer) and value.shape == ()
            and getattr(value.dtype, "kind", None) in ("f", "i", "u") and value.is_fully_addressable):
        return float(value)
    return None


def _require(name: str, value, ok, what: str, scalar: bool = False) -> None:
    if isinstance(value, (int, float)) and not isinstance(value, bool):  # fast path for plain numbers
        if math.isfinite(value) and ok(value):
            return
    else:
        v = one_number(value)  # a NumPy scalar, a concrete 0-d array
        if v is not None and math.isfinite(v) and ok(v):
            return
    if scalar and (isinstance(value, (bool, np.bool_)) or np.ndim(value) != 0):
        raise ValueError(f"{name} must be one number ({what}), got {value!r}"[:300])
    arr = real(name, value)
    if arr is None:
        return
    good = np.isfinite(arr) & ok(arr)
    if not np.all(good):
        bad = arr[~good].reshape(-1)
        shown = repr(arr.item()) if arr.size == 1 else f"{bad[:3].tolist()} (of shape {arr.shape})"
        raise ValueError(f"{name} must be {what}, got {shown}")


_MAX = sys.float_info.max  # v <= _MAX is False for inf and nan: one comparison chain checks finiteness


def positive(name: str, value, scalar: bool = False) -> None:
    """Raise ValueError unless every entry of ``value`` is finite and > 0 (``scalar``: and it is one
    number, not a bool, an empty or a longer array)."""
    if type(value) is float and 0.0 < value <= _MAX:  # the common case, without a function call
        return
    _require(name, value, lambda a: a > 0, "finite and > 0", scalar)


def nonnegative(name: str, value, scalar: bool = False) -> None:
    """Raise ValueError unless every entry of ``value`` is finite and >= 0 (``scalar``: and it is one
    number, not a bool, an empty or a longer array)."""
    if type(value) is float and 0.0 <= value <= _MAX:
        return
    _require(name, value, lambda a: a >= 0, "finite and >= 0", scalar)


def plain_positive(*values) -> bool:
    """Whether every value is a Python ``float`` or one concrete number (:func:`one_number`; not an
    int or a bool), finite and > 0.

    A fast predicate for the all-float designs of the entry points: where it is True,
    :func:`field` and :func:`positive` accept every value, so a ``check`` method may skip them
    (where it is False, the full checks run and raise their usual messages)."""
    for v in values:
        if type(v) is not float:
            v = one_number(v)  # a NumPy scalar or a concrete 0-d array: the same checks accept it
            if v is None:
                return False
        if not 0.0 < v <= _MAX:
            return False
    return True


def plain_nonnegative(*values) -> bool:
    """As :func:`plain_positive` with ``>= 0`` (True only where :func:`field` and :func:`nonnegative`
    accept every value)."""
    for v in values:
        if type(v) is not float:
            v = one_number(v)
            if v is None:
                return False
        if not 0.0 <= v <= _MAX:
            return False
    return True


def finite(name: str, value) -> None:
    """Raise ValueError unless every entry of ``value`` is finite."""
    if type(value) is float and -_MAX <= value <= _MAX:
        return
    _require(name, value, lambda a: np.ones_like(a, dtype=bool), "finite")


def field(name: str, value) -> None:
    """Raise ValueError unless ``value`` can be a parameter field: a real number or an array
    (numpy / JAX; not a list, tuple, str, None or complex value)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) or one_number(value) is not None:
        return
    if isinstance(value, (list, tuple)):
        raise ValueError(f"{name} must be a real number or an array (numpy / jax), got a {type(value).__name__} "
                         f"{value!r}"[:300])
    real(name, value)


def instance(name: str, value, types, what: str | None = None) -> None:
    """Raise ValueError unless ``isinstance(value, types)``, naming ``name`` and the expected type."""
    if not isinstance(value, types):
        if what is None:
            ts = types if isinstance(types, tuple) else (types,)
            what = " or ".join("None" if t is type(None) else f"a {t.__name__}" for t in ts)
        raise ValueError(f"{name} must be {what}, got {type(value).__name__} {value!r}"[:300])


def integer(name: str, value, lo: int = 0, hi: int | None = None, hi_name: str | None = None) -> int:
    """``value`` as an int, checked ``lo <= value <= hi`` (a bool or a float is refused);
    ``hi_name`` names the documented constant behind ``hi`` in the message."""
    rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]" + (f" ({hi_name})" if hi_name else "")
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo or (hi is not None and value > hi):
        raise ValueError(f"{name} must be an integer {rng}, got {value!r}")
    return int(value)


def inf_where_invalid(tree, ok):
    """Every float leaf of ``tree`` with ``inf`` where the mask ``ok`` is False.

    ``ok`` has the batch shape of the leaves (leaves may have further trailing axes, e.g. a
    history's time axis).

    The entry points apply it to traced inputs (whose values :func:`positive` and friends
    cannot see), so a non-physical traced value gives ``inf``, never a plausible number.
    Boolean leaves (``stable``) become False there; ``None`` leaves stay ``None``.
    """
    ok = jnp.asarray(ok)

    def one(x):
        x = jnp.asarray(x)
        m = jnp.reshape(ok, ok.shape + (1,) * max(0, x.ndim - ok.ndim)) if ok.ndim < x.ndim else ok
        if x.dtype == jnp.bool_:
            return x & m
        return jnp.where(m, x, jnp.inf)

    return jax.tree_util.tree_map(one, tree)


@jax.custom_jvp
def nan_gradient_where_infinite(x, inputs):
    """``x`` unchanged, with a NaN derivative with respect to ``inputs`` (a pytree: the design and road
    the value came from) wherever ``x`` is infinite (an unstable or non-physical design's RMS), in
    forward and reverse mode: the masking ``where(ok, value, inf)`` alone gives a derivative of 0 there,
    a plausible number."""
    return x


@nan_gradient_where_infinite.defjvp
def _nan_gradient_jvp(primals, tangents):
    (x, inputs), (dx, dinputs) = primals, tangents
    bad = jnp.where(jnp.isinf(x), jnp.nan, 0.0)  # a constant coefficient: the tangent stays linear (transposable)
    extra = sum((bad * d for d in jax.tree_util.tree_leaves(dinputs)
                 if jnp.issubdtype(jnp.result_type(d), jnp.inexact)), jnp.zeros_like(x))
    return x, dx * jnp.where(jnp.isinf(x), jnp.nan, 1.0) + extra
