"""Start points of the multi-start tuning in a box (a family's own rule: :mod:`tmdopt.models.families`)."""

from __future__ import annotations

from typing import Mapping, Sequence
import numpy as np
from tmdopt.core import checks
from tmdopt.core.sequences import halton

__all__ = [
    "box_start_points", "MAX_STARTS",
]


MAX_STARTS = 100_000
"""Most starting designs of one tuning problem (``starts`` or rows of ``x0``)."""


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
