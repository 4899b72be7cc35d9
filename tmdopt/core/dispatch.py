"""Fast dispatch of jitted functions on designs given as plain numbers.

Calling a jitted function with a pytree of Python floats costs one host-to-device
conversion per leaf (a quarter car, a TMD and a road are 13 leaves: ~60-90 µs on a
2-core CPU), several times the arithmetic. :func:`scalar_call` packs such leaves into
one float64 vector and calls a jitted function of that vector (cached per function,
pytree structure and static arguments), which costs one conversion. Trees that are
NamedTuples of numbers (the parameter types) are flattened by hand, cheaper than JAX's
pytree flattening; others by JAX.

Each output buffer of a call costs too (~5 µs per leaf on CPU). With ``host=True`` the
packed program returns its outputs as ONE float64 vector, copied to the host once and
cut there into numpy values of the outputs' shapes and dtypes: a result of scalars
(e.g. :class:`tmdopt.Metrics` of one design, as :func:`tmdopt.h2_metrics` and
:func:`tmdopt.sine_metrics` return it) comes back as numpy ``float64`` scalars, not JAX
arrays. Called inside a user's trace (a ``jit`` of a function whose design is Python
constants), the packed program's output is a tracer and is cut with ``jnp`` instead:
the results stay traced. :func:`host_caller` adds a shorter path for repeat calls with the
same argument types (what a notebook loop makes). On the 2-core VM of the benchmarks a single
:func:`tmdopt.h2_metrics` call from Python floats, input checks included, then costs ~45-50 µs
(10th percentile of interleaved per-call timings ~44 µs; ~52-60 µs through
:func:`scalar_call` alone): most of it is JAX's own dispatch. A bare ``jit`` call of a trivial
program on a 13-element numpy vector with its readback costs ~20-25 µs there, the H2
program's arithmetic ~5 µs more, and each Python step after an XLA call runs slower than
in a tight loop.

A concrete 0-d value (a NumPy scalar, a 0-d NumPy or JAX array that is not a tracer) is
read as its number and packed too: a design built by JAX arithmetic on concrete values
takes the same path as one typed in. Any other leaf (an array, a tracer inside a user's
``jit`` / ``grad`` / ``vmap``, a bool) takes the ordinary path, ``fn(*trees, **static)``, which returns what ``fn``
returns (JAX arrays). The packed program computes the same operations on the same
float64 values; XLA may fuse the two programs differently, so results agree to an ulp
or two (the tests compare both paths).
"""

from __future__ import annotations

import functools
from itertools import chain

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core.checks import one_number

_SCALAR_TYPES = (float, int, np.float64)
_PACKED: dict = {}
_NAMED: dict = {}  # tuple of tree types -> whether all are NamedTuples or None (flattened by hand)
_SCALAR_SET = frozenset(_SCALAR_TYPES)
MAX_PACKED = 256
"""Distinct (function, structure, static arguments) kept compiled by :func:`scalar_call`."""


def scalar_call(fn, *trees, rest=(), host=False, **static):
    """``fn(*trees, *rest, **static)``, the leaves of ``trees`` packed into one float64 vector
    when every one of them is one concrete number (a Python or NumPy number, a 0-d array).

    Args:
        fn: a pure (usually jitted) function.
        *trees: its first positional arguments (pytrees; ``None`` allowed).
        rest: further positional arguments (arrays), passed through as arguments of the
            packed function.
        host: on the packed path, return ``fn``'s outputs as numpy values (one transfer
            for all outputs, see the module docstring). Outputs must be real (bool, int
            or float; ints exact below 2^53); only without ``rest``.
        **static: hashable keyword arguments, passed as static values.

    Returns:
        What ``fn`` returns: JAX arrays, or with ``host`` on the packed path numpy values
        (numpy ``float64`` scalars for scalar float outputs) of the same pytree.
    """
    leaves, structure = _flatten(trees)
    if leaves is None:
        return fn(*trees, *rest, **static)
    if host and rest:
        raise ValueError("scalar_call: host=True takes no rest arguments")
    key = (fn, structure, len(rest), host, tuple(static.items()) if len(static) < 2 else tuple(sorted(static.items())))
    packed = _PACKED.get(key)
    if packed is None:
        if len(_PACKED) >= MAX_PACKED:
            _PACKED.clear()
        packed = _PACKED[key] = _compile(fn, structure, len(leaves), key[4], host)
    if not host:
        return packed(np.array(leaves, dtype=np.float64), *rest)
    jitted, out_def, specs, (make, plain) = packed
    flat = jitted(np.array(leaves, dtype=np.float64))
    if isinstance(flat, jax.core.Tracer):  # inside a user's trace: cut the traced vector
        return out_def.unflatten(_cut(flat, specs, jnp))
    if make is not None:  # a NamedTuple of float64 scalars: its fields are the vector's entries
        return make(_host_scalars(flat))
    if plain:  # float64 scalars
        return out_def.unflatten([*_host_scalars(flat)])
    return out_def.unflatten(_cut(np.asarray(flat), specs, np))


def host_caller(fn, **static):
    """A function equal to ``lambda *trees: scalar_call(fn, *trees, host=True, **static)``, with a
    shorter path for the calls a notebook loop makes.

    Once a combination of NamedTuple (or ``None``) argument types has taken the packed path, a
    later call with those types and every field one concrete number goes straight to the packed
    program: no pytree flattening, no cache key of static arguments, the NamedTuple output
    (e.g. :class:`tmdopt.Metrics`) rebuilt with its ``_make``. Measured on the 2-core VM, this
    saves ~7 µs of a ~50 µs :func:`tmdopt.h2_metrics` call (interleaved per-call timings, 10th
    percentile). Any other call (arrays, tracers, a user's trace) takes :func:`scalar_call`.

    Args:
        fn: a pure (usually jitted) function whose outputs are real (see ``scalar_call``'s ``host``).
        **static: hashable keyword arguments, passed as static values.

    Returns:
        ``call(*trees)``: what ``scalar_call(fn, *trees, host=True, **static)`` returns.
    """
    short: dict = {}  # tuple of argument types -> (jitted packed program, output _make, no None)
    items = tuple(sorted(static.items()))

    def call(*trees):
        types = tuple(map(type, trees))
        entry = short.get(types)
        if entry is not None:
            jitted, make, whole = entry
            leaves = [*chain.from_iterable(trees)] if whole else [x for t in trees if t is not None for x in t]
            if not _SCALAR_SET.issuperset(map(type, leaves)):
                leaves = _numbers(leaves)  # concrete 0-d values read as numbers, else None
            if leaves is not None:
                flat = jitted(np.array(leaves, dtype=np.float64))
                if not isinstance(flat, jax.core.Tracer):
                    return make(_host_scalars(flat))
        out = scalar_call(fn, *trees, host=True, **static)
        packed = _PACKED.get((fn, types, 0, True, items))  # set where the trees took the packed path
        if entry is None and packed is not None and packed[3][0] is not None:
            if len(short) >= MAX_PACKED:
                short.clear()
            short[types] = (packed[0], packed[3][0], type(None) not in types)
        return out

    return call


def _host_scalars(flat):
    """The entries of the JAX vector ``flat`` as numpy float64 scalars (one read-back; ``tolist`` and
    ``np.float64`` are cheaper than iterating the array)."""
    return map(np.float64, np.asarray(flat).tolist())


def _flatten(trees):
    """``(leaves, structure)`` of ``trees`` when every leaf is one concrete number (:func:`_numbers`), else
    ``(None, None)``.

    Trees that are all ``None`` or NamedTuples of numbers (the parameter types) are flattened by
    hand, ``structure`` their types (rebuilt with ``_make``: the same values whatever pytree
    rules apply); any other pytree by JAX, ``structure`` its treedef."""
    types = tuple(map(type, trees))
    named = _NAMED.get(types)
    if named is None:
        if len(_NAMED) >= MAX_PACKED:
            _NAMED.clear()
        named = _NAMED[types] = all(tp is type(None) or (issubclass(tp, tuple) and hasattr(tp, "_fields")) for tp in types)
    if named:
        leaves = [x for t in trees if t is not None for x in t]
        for x in leaves:
            if type(x) not in _SCALAR_TYPES:
                break  # e.g. an array field, or a nested tree: JAX's flattening below
        else:
            return leaves, types
        leaves = _numbers(leaves)
        if leaves is not None:
            return leaves, types
    leaves, treedef = jax.tree_util.tree_flatten(trees)
    leaves = _numbers(leaves)
    return (None, None) if leaves is None else (leaves, treedef)


def _numbers(leaves):
    """``leaves`` as numbers when every one is a Python number or one concrete real value
    (:func:`tmdopt.core.checks.one_number`: a NumPy scalar, a 0-d NumPy or JAX array, not a tracer),
    else None. Booleans are not numbers here."""
    out = []
    for x in leaves:
        v = x if type(x) in _SCALAR_TYPES else one_number(x)
        if v is None:
            return None
        out.append(v)
    return out


def _compile(fn, structure, n, static, host):
    """The jitted packed program of ``fn`` on ``n`` leaves of ``structure`` (with ``host``: ``(jitted,
    out treedef, [(shape, dtype)], make)``, its outputs concatenated into one float64 vector; ``make``
    the output NamedTuple's ``_make`` where every field is a float64 scalar, else None, and ``plain``
    whether every output is a float64 scalar)."""
    body = functools.partial(_unpack_trees, fn, structure, static)
    if not host:
        return jax.jit(body)
    shapes = jax.eval_shape(body, jax.ShapeDtypeStruct((n,), np.float64))
    out_leaves, out_def = jax.tree_util.tree_flatten(shapes)
    specs = [(tuple(s.shape), np.dtype(s.dtype)) for s in out_leaves]
    for shape, dtype in specs:
        if dtype.kind not in "biuf":
            raise ValueError(f"scalar_call: host=True needs real outputs, got {dtype}")
    plain = all(shape == () and dtype == np.float64 for shape, dtype in specs)
    # a NamedTuple (e.g. tmdopt.Metrics) whose fields are all float64 scalars is rebuilt with its
    # ``_make`` from the host vector (iterating a numpy vector yields numpy float64 scalars)
    kind = type(shapes)
    named = issubclass(kind, tuple) and hasattr(kind, "_fields") and len(shapes) > 0
    make = kind._make if plain and named and all(isinstance(x, jax.ShapeDtypeStruct) for x in shapes) else None

    def stacked(v):
        outs = jax.tree_util.tree_leaves(body(v))
        return jnp.concatenate([jnp.ravel(y).astype(jnp.float64) for y in outs]) if outs else jnp.zeros(0)

    return jax.jit(stacked), out_def, specs, (make, plain)


def _cut(flat, specs, xp):
    """``flat`` cut into the leaves ``specs`` (shape, dtype) describes, with ``xp`` (numpy or jnp)."""
    out, at = [], 0
    for shape, dtype in specs:
        size = int(np.prod(shape, dtype=int))
        out.append(xp.asarray(flat[at:at + size].reshape(shape)).astype(dtype))
        at += size
    return out


def _unpack_trees(fn, structure, static, v, *rest):
    """``fn`` of the trees that :func:`_flatten` packed into ``v``."""
    if isinstance(structure, tuple):  # NamedTuple types (or None)
        trees, at = [], 0
        for tp in structure:
            n = 0 if tp is type(None) else len(tp._fields)
            trees.append(None if tp is type(None) else tp._make([v[i] for i in range(at, at + n)]))
            at += n
    else:
        trees = jax.tree_util.tree_unflatten(structure, [v[i] for i in range(structure.num_leaves)])
    return fn(*trees, *rest, **dict(static))
