"""Closed-form TMD tuning rules.

Conventions used by every rule here (and everywhere in tmdopt):

* mass ratio ``mu = m_TMD / m_primary``;
* frequency ratio ``f = ω_TMD / ω_primary`` with ``ω_TMD = sqrt(k/m_TMD)`` and
  ``ω_primary = sqrt(K_primary / M_primary)`` (undamped primary);
* damping ratio ``zeta = c / (2 sqrt(k m_TMD))``, relative to the TMD's *own*
  frequency. Den Hartog's book normalises by ``2 m_TMD ω_primary`` instead,
  which changes the power of (1 + mu) in his damping formula; the formula below
  is converted to this convention.

For the quarter car the paper (Eq. 11) treats the body as the primary:
``ω_primary = sqrt(K_s / M_b)`` — the wheel and the suspension damper are ignored.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.models.quarter_car import TMD, QuarterCar


def warburton_h2_force(mu):
    """Warburton's H2-optimal TMD for white-noise force on an undamped primary,
    minimising the primary displacement variance.

    Source: G. B. Warburton, "Optimum absorber parameters for various
    combinations of response and excitation parameters", Earthquake Eng.
    Struct. Dyn. 10 (1982) 381–401, Table I.

    ``f = sqrt(1 + mu/2) / (1 + mu)``,
    ``zeta = sqrt(mu (1 + 3 mu / 4) / (4 (1 + mu) (1 + mu / 2)))``.

    This ``f`` is exactly the paper's Eq. 11 (``K_TMD = mu K_s (1 + mu/2) / (1 + mu)²``);
    the paper then ignores the optimal zeta and uses ``C_TMD = 0.2 sqrt(M K)``.

    Args:
        mu: mass ratio (> 0), scalar or array.

    Returns:
        ``(f, zeta)``.
    """
    checks.field("mu", mu)
    checks.positive("mu", mu)
    mu = jnp.asarray(mu, dtype=jnp.float64)
    f = jnp.sqrt(1 + mu / 2) / (1 + mu)
    zeta = jnp.sqrt(mu * (1 + 3 * mu / 4) / (4 * (1 + mu) * (1 + mu / 2)))
    return f, zeta


def den_hartog(mu):
    """Den Hartog's H∞ (fixed-point) TMD for a harmonic force on an undamped primary.

    Source: J. P. Den Hartog, *Mechanical Vibrations* (4th ed., 1956), §3.3.
    ``f = 1 / (1 + mu)``; Den Hartog's damping ``c / (2 m_TMD ω_primary) =
    sqrt(3 mu / (8 (1 + mu)³))`` becomes, in this module's convention,
    ``zeta = sqrt(3 mu / (8 (1 + mu)))``.

    The fixed-point method equalises the two fixed points of the response and
    puts the maxima approximately on them; it is not the exact H∞ optimum (the
    exact minimax peak is a few tenths of a percent lower; see
    :mod:`tmdopt.reproduce.validate`).

    Args:
        mu: mass ratio (> 0).

    Returns:
        ``(f, zeta)``.
    """
    checks.field("mu", mu)
    checks.positive("mu", mu)
    mu = jnp.asarray(mu, dtype=jnp.float64)
    return 1.0 / (1 + mu), jnp.sqrt(3 * mu / (8 * (1 + mu)))


def tmd_from_ratios(mu, f, zeta, m_primary, k_primary) -> TMD:
    """TMD with mass ``mu m_primary``, frequency ratio ``f`` and damping ratio ``zeta``.

    Args:
        mu, f, zeta: dimensionless (see module conventions).
        m_primary: primary mass, kg. k_primary: primary stiffness, N/m.

    Returns:
        :class:`TMD` with ``k = m f² k_primary / m_primary`` and ``c = 2 zeta sqrt(k m)``.
    """
    for name, v in (("mu", mu), ("f", f), ("zeta", zeta), ("m_primary", m_primary), ("k_primary", k_primary)):
        checks.field(name, v)
        checks.positive(name, v)
    m = mu * m_primary
    k = m * f**2 * (k_primary / m_primary)
    tmd = TMD(m=m, k=k, c=2 * zeta * jnp.sqrt(k * m))
    return _checked_result(tmd, "tmd_from_ratios")


def _checked_result(tmd: TMD, who: str) -> TMD:
    """Refuse a TMD whose concrete fields overflowed (huge inputs); one design of concrete scalars comes
    back with Python-float fields, so that the per-call fast path of the metrics
    (:mod:`tmdopt.core.dispatch`) takes it as it takes a design typed in by hand."""
    values = []
    for name in TMD._fields:
        v = checks.concrete(getattr(tmd, name))
        if v is not None and not (np.isfinite(v).all() and (v > 0).all()):
            raise ValueError(f"{who}: the inputs give a non-finite or non-positive TMD.{name} ({v.tolist()!r}); "
                             "they are out of range")
        values.append(v)
    if all(v is not None and np.ndim(v) == 0 for v in values):
        return TMD(*(float(v) for v in values))
    return tmd


def paper_k_tmd(mu, ks):
    """The paper's Eq. 11: ``K_TMD = ½ (mu + 2) K_s mu / (mu + 1)²`` (N/m).

    Args:
        mu: mass ratio (> 0). ks: suspension stiffness K_s, N/m (> 0).
    """
    checks.field("mu", mu)
    checks.field("ks", ks)
    checks.positive("mu", mu)
    checks.positive("ks", ks)
    # written as products of ratios: no overflow for a huge mu
    return 0.5 * ((mu + 2) / (mu + 1)) * ks * (mu / (mu + 1))


def paper_tmd(mu, car: QuarterCar | None = None, delta: float = 0.2) -> TMD:
    """The paper's TMD (Table 2/3): ``m = mu M_b``, Eq. 11 stiffness, ``C = delta sqrt(m K)``.

    The paper writes ``C_TMD = δ · M_TMD · K_TMD`` (Table 2) but its Table 3 is
    reproduced by ``δ · sqrt(M_TMD K_TMD)`` with δ = 0.2, i.e. a fixed TMD
    damping ratio of δ/2 = 0.1, whatever mu. Warburton's optimum
    (:func:`warburton_h2_force`) is 0.070 / 0.110 / 0.153 / 0.209 for
    mu = 2 / 5 / 10 / 20 %: the paper's TMD is over-damped at 2 %, about right at
    5 % and increasingly under-damped above.

    Args:
        mu: mass ratio (> 0).
        car: the quarter car (default: the paper's).
        delta: the paper's damping coefficient (> 0).

    Returns:
        :class:`TMD`; ``paper_tmd(0.2)`` is ``TMD(m=66.4, k≈3819.4, c≈100.7)``.
    """
    car = QuarterCar.paper() if car is None else car
    checks.field("mu", mu)
    checks.field("delta", delta)
    checks.positive("mu", mu)
    checks.positive("delta", delta, scalar=True)
    checks.instance("car", car, QuarterCar)
    car.check()
    m = mu * car.mb
    k = paper_k_tmd(mu, car.ks)
    tmd = TMD(m=m, k=k, c=delta * jnp.sqrt(m * k))
    return _checked_result(tmd, "paper_tmd")
