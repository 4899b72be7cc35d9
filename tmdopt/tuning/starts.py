"""Start points of the multi-start tuning: scrambled Halton points, in a box or by a family's rule."""

from __future__ import annotations

from typing import Mapping, Sequence
import numpy as np
from tmdopt.core import checks

__all__ = [
    "box_start_points", "halton", "MAX_STARTS",
]


MAX_STARTS = 100_000
"""Most starting designs of one tuning problem (``starts`` or rows of ``x0``)."""


_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53)


def halton(n: int, dims: int, seed: int) -> np.ndarray:
    """(n, dims) Halton points in [0, 1) with a seeded random shift (Cranley–Patterson); ``dims`` <= 16."""
    checks.integer("n", n, 0, MAX_STARTS, "MAX_STARTS")
    checks.integer("dims", dims, 1, len(_PRIMES))
    checks.integer("seed", seed, 0)
    primes = _PRIMES[:dims]
    out = np.empty((n, dims))
    for d, p in enumerate(primes):  # radical inverse of 1..n in base p, digit by digit over all points at once
        k = np.arange(1, n + 1, dtype=np.int64)
        f, r = 1.0, np.zeros(n)
        while k.any():
            f /= p
            r += f * (k % p)
            k //= p
        out[:, d] = r
    shift = np.random.default_rng(seed).random(dims) if seed else np.zeros(dims)
    return (out + shift) % 1.0


def box_start_points(n: int, tune: Sequence[str], bounds: Mapping, seed: int = 0, first=None) -> np.ndarray:
    """(n, len(tune)) log-uniform scrambled Halton points inside every tuned name's box (0.1 % in),
    row 0 replaced by ``first`` (a mapping ``{name: value}``) if given."""
    tune = tuple(tune)
    checks.integer("starts", n, 1, MAX_STARTS, "MAX_STARTS")
    checks.integer("seed", seed, 0)
    if len(tune) > 16:
        raise ValueError(f"box_start_points supports at most 16 tuned names (the Halton primes), got {len(tune)}")
    for v in tune:
        if not isinstance(bounds, Mapping) or bounds.get(v) is None:
            raise ValueError(f"bounds must give (lo, hi) for every tuned name, missing {v!r}")
    h = halton(n, len(tune), seed)
    lo = np.log([bounds[v][0] for v in tune])
    hi = np.log([bounds[v][1] for v in tune])
    X = np.exp(lo + (hi - lo) * (1e-3 + (1 - 2e-3) * h))
    if first is not None:
        X[0] = [np.clip(float(first[v]), np.exp(lo[j] + 1e-3 * (hi[j] - lo[j])), np.exp(hi[j] - 1e-3 * (hi[j] - lo[j])))
                for j, v in enumerate(tune)]
    return X
