"""Tuned values a multi-start solve did not pin down: equally good starts far apart (a flat optimum)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from tmdopt.core import checks

__all__ = ["UNDETERMINED_RTOL", "UNDETERMINED_SPREAD", "undetermined_names"]


UNDETERMINED_RTOL = 1e-9
"""Starts whose objective is within this relative distance of the best count as equally good."""


UNDETERMINED_SPREAD = 1.1
"""A tuned value whose equally good starts span more than this ratio (max / min) is not determined."""


def undetermined_names(tune: Sequence[str], x, f, ok, best: int, rtol: float = UNDETERMINED_RTOL,
                       spread: float = UNDETERMINED_SPREAD) -> dict:
    """Tuned names that equally good starts put at clearly different values (a flat objective).

    A multistart solve that ends, from several starts, at the same objective (to ``rtol``) but at
    values of a tuned name more than ``spread``-fold apart has found a valley of optima along that
    name: the best start's value is then arbitrary (e.g. the series inerter's ``b_ser`` when its
    series damper makes the branch all but inactive). Uses only the solve's end points: no
    extra evaluation.

    Args:
        tune: tuned names (positive, log-scaled values). x: (S, len(tune)) end points, SI.
        f: (S,) objectives. ok: (S,) bool, converged and feasible. best: index of the best start.
        rtol: relative objective distance of an equally good start. spread: max / min ratio.

    Returns:
        ``{name: (min, max)}`` over the equally good starts, for each name whose ratio exceeds
        ``spread`` (empty with fewer than two such starts).

    Raises:
        ValueError: naming the argument whose shape or value does not fit.
    """
    if isinstance(tune, str) or not all(isinstance(v, str) for v in tune):
        raise ValueError(f"tune must be a sequence of names, got {tune!r}")
    tune = tuple(tune)
    x, f, ok = np.asarray(x, float), np.asarray(f, float), np.asarray(ok, bool)
    if x.ndim != 2 or x.shape[1] != len(tune):
        raise ValueError(f"x must be (starts, {len(tune)}) for tune {tune}, got shape {x.shape}")
    for name, a in (("f", f), ("ok", ok)):
        if a.shape != (x.shape[0],):
            raise ValueError(f"{name} must be ({x.shape[0]},) like x's starts, got shape {a.shape}")
    best = checks.integer("best", best, 0, x.shape[0] - 1)
    checks.nonnegative("rtol", rtol, scalar=True)
    if not (isinstance(spread, (int, float)) and not isinstance(spread, bool) and spread >= 1.0):
        raise ValueError(f"spread must be a ratio >= 1, got {spread!r}")
    if not (np.isfinite(f[best]) and ok[best]):
        return {}
    same = ok & np.isfinite(f) & (np.abs(f - f[best]) <= rtol * abs(f[best]))
    if same.sum() < 2:
        return {}
    lo, hi = x[same].min(axis=0), x[same].max(axis=0)
    return {v: (float(lo[j]), float(hi[j])) for j, v in enumerate(tune) if lo[j] > 0 and hi[j] > spread * lo[j]}
