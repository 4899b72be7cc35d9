"""What an identification leaves uncertain, carried on: the vehicle file's ``[identified]`` section and samples of
the identified vehicles for a robust tuning (:func:`tmdopt.studies.robust.robust_optimize`'s ``parameters``).

The estimates' logarithms are, asymptotically, jointly Gaussian with the inverse Fisher information as covariance
(:mod:`~tmdopt.identification.spectral`); :func:`parameter_samples` draws vehicles from that distribution (log-normal
values, correlations kept). A parameter on a flat direction of the information (no finite standard error) has no
distribution to draw from: it is refused, by name, rather than sampled from a made-up one. One merely flagged not
identifiable (its interval spans more than a factor 2) is sampled from its wide distribution: that is what a
robust tuning should see.
"""

from __future__ import annotations

import math

import numpy as np

from tmdopt.core import checks
from tmdopt.files.vehicles import Identified, Vehicle
from tmdopt.files.write import SECTIONS
from tmdopt.identification.spectral import Identification

__all__ = ["MAX_VEHICLE_SAMPLES", "identified_section", "parameter_samples"]

MAX_VEHICLE_SAMPLES = 10_000
"""Most vehicle samples :func:`parameter_samples` draws."""


def _vehicle_block(ident: Identification) -> tuple:
    """The freed vehicle parameters' names, log estimates (k,) and covariance (k, k)."""
    fields = set(ident.car._fields)
    idx = [i for i, n in enumerate(ident.names) if n in fields]
    names = tuple(ident.names[i] for i in idx)
    mean = np.log([ident.estimate[n] for n in names])
    return names, mean, np.asarray(ident.covariance)[np.ix_(idx, idx)]


def identified_section(ident: Identification, log: str) -> Identified:
    """The vehicle file's ``[identified]`` section of an identification (its freed vehicle parameters).

    Args:
        ident: :func:`~tmdopt.identification.spectral.identify`'s result.
        log: the log's file, as recorded.
    """
    checks.instance("ident", ident, Identification)
    names, _, _ = _vehicle_block(ident)
    section = SECTIONS[type(ident.car)]
    idx = [ident.names.index(n) for n in names]
    corr = np.asarray(ident.correlation)[np.ix_(idx, idx)]
    return Identified(str(log), section, names, tuple(float(ident.se[n]) for n in names),
                      tuple(tuple(float(x) for x in row) for row in corr), tuple(bool(ident.identifiable[n]) for n in names))


def parameter_samples(source, n: int = 16, seed: int = 0) -> dict:
    """Samples of the identified vehicle parameters from their joint log-normal distribution.

    Args:
        source: an :class:`~tmdopt.identification.spectral.Identification`, or a
            :class:`~tmdopt.files.vehicles.Vehicle` read from a file with an ``[identified]`` section.
        n: how many vehicles (1 to :data:`MAX_VEHICLE_SAMPLES`).
        seed: the random generator's seed.

    Returns:
        ``{name: (n,) values}``, SI, for every identified vehicle parameter; sample ``i`` of each name is one
        vehicle (correlations kept).

    Raises:
        ValueError: a source with a parameter without a finite standard error (named), or a bad argument.
    """
    n = checks.integer("n", n, 1, MAX_VEHICLE_SAMPLES, "MAX_VEHICLE_SAMPLES")
    seed = checks.integer("seed", seed, 0)
    if isinstance(source, Identification):
        names, mean, cov = _vehicle_block(source)
        bad = [m for m in names if not math.isfinite(source.se[m])]
    elif isinstance(source, Vehicle):
        sec = source.identified
        if sec is None:
            raise ValueError(f"source: {source.source} has no [identified] section (write one with tmdopt identify --out)")
        car = {"car": source.car, "half_car": source.half_car, "full_car": source.full_car}[sec.section]
        names = sec.parameters
        mean = np.log([float(getattr(car, m)) for m in names])
        se = np.asarray(sec.se_log)
        bad = [m for m, s in zip(names, se) if not math.isfinite(s)]
        cov = np.asarray(sec.correlation) * np.outer(se, se) if not bad else None
    else:
        raise ValueError(f"source must be an Identification or a Vehicle with an [identified] section, got "
                         f"{type(source).__name__}")
    if bad:
        raise ValueError(f"source: {', '.join(bad)} not identifiable from the log (no interval to sample): hold "
                         f"{'it' if len(bad) == 1 else 'them'} out of the identification's free parameters")
    if not names:
        raise ValueError("source: no vehicle parameter was identified")
    cov = 0.5 * (cov + cov.T)
    lam, V = np.linalg.eigh(cov)
    root = V * np.sqrt(np.clip(lam, 0.0, None))  # cov = root rootᵀ (positive semidefinite)
    z = np.random.default_rng(seed).standard_normal((n, len(names)))
    draws = np.exp(mean + z @ root.T)
    return {m: draws[:, i] for i, m in enumerate(names)}
