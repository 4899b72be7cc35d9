"""Low-discrepancy sequences: scrambled Halton points for multi-start designs."""

from __future__ import annotations

import numpy as np

from tmdopt.core import checks

__all__ = ["MAX_POINTS", "halton"]

MAX_POINTS = 10_000_000
"""Most points of one :func:`halton` call."""

_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53)


def halton(n: int, dims: int, seed: int) -> np.ndarray:
    """(n, dims) Halton points in [0, 1) with a seeded random shift (Cranley–Patterson); ``dims`` <= 16."""
    checks.integer("n", n, 0, MAX_POINTS, "MAX_POINTS")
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
