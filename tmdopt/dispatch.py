"""Fast dispatch of jitted functions on designs given as plain Python numbers.

Calling a jitted function with a pytree of Python floats costs one host-to-device
conversion per leaf (a quarter car, a TMD and a road are 13 leaves: ~60-90 µs on a
2-core CPU), several times the arithmetic. :func:`scalar_call` packs such leaves into
one float64 vector and calls a jitted function of that vector (cached per function,
pytree structure and static arguments), which costs one conversion: a single call of
:func:`tmdopt.h2_metrics` from Python floats then takes ~10-20 µs instead of ~80 µs.

Any other leaf (an array, a tracer inside a user's ``jit`` / ``grad`` / ``vmap``, a
bool) takes the ordinary path, ``fn(*trees, **static)``. The packed program computes
the same operations on the same float64 values; XLA may fuse the two programs
differently, so results agree to an ulp or two (the tests compare both paths).
"""

from __future__ import annotations

import functools

import jax
import numpy as np

_SCALAR_TYPES = (float, int, np.float64)
_PACKED: dict = {}
MAX_PACKED = 256
"""Distinct (function, structure, static arguments) kept compiled by :func:`scalar_call`."""


def scalar_call(fn, *trees, rest=(), **static):
    """``fn(*trees, *rest, **static)``, the leaves of ``trees`` packed into one float64 vector
    when every one of them is a Python number.

    Args:
        fn: a pure (usually jitted) function.
        *trees: its first positional arguments (pytrees; ``None`` allowed).
        rest: further positional arguments (arrays), passed through as arguments of the
            packed function.
        **static: hashable keyword arguments, passed as static values.

    Returns:
        What ``fn`` returns (JAX arrays).
    """
    leaves, treedef = jax.tree_util.tree_flatten(trees)
    for x in leaves:
        if type(x) not in _SCALAR_TYPES:
            return fn(*trees, *rest, **static)
    key = (fn, treedef, len(rest), tuple(static.items()) if len(static) < 2 else tuple(sorted(static.items())))
    packed = _PACKED.get(key)
    if packed is None:
        if len(_PACKED) >= MAX_PACKED:
            _PACKED.clear()
        packed = _PACKED[key] = jax.jit(functools.partial(_unpack_trees, fn, treedef, key[3]))
    return packed(np.array(leaves, dtype=np.float64), *rest)


def _unpack_trees(fn, treedef, static, v, *rest):
    trees = jax.tree_util.tree_unflatten(treedef, [v[i] for i in range(treedef.num_leaves)])
    return fn(*trees, *rest, **dict(static))
