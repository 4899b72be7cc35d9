"""Road inputs: ISO 8608 random roads and the paper's sine.

PSD convention: every PSD in tmdopt is **one-sided** (defined for n, f >= 0 and
integrating to the variance over [0, ∞)).

ISO 8608: ``Gd(n) = Gd(n0) (n / n0)^(-w)``, n in cycles/m, n0 = 0.1 cycles/m,
waviness w = 2 by default (any w > 0 accepted). Gd(n0) is the *geometric mean*
of the class range unless ``bound="lower"`` / ``"upper"`` is asked for (public
code often uses the upper bound by mistake).

At speed V the temporal PSD is ``G(f) = Gd(f / V) / V`` (m²/Hz). The paper's
Eq. 12, ``PSD(f) = G V^(p-1) / f^p``, is the same law with ``G = Gd(n0) n0^p``
and ``p = w`` (:meth:`RoadPSD.from_paper`).

For w = 2 the road *velocity* is white noise with one-sided PSD
``4π² Gd(n0) n0² V`` per Hz, i.e. intensity ``q = 2π² Gd(n0) n0² V``
(``E[v0(t) v0(t+τ)] = q δ(τ)``); an output's variance is then
``q ‖H_v‖₂²`` with H_v the transfer function from road velocity. tmdopt's
analytic path uses exactly that.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from tmdopt.core import checks

N0 = 0.1
"""ISO 8608 reference spatial frequency, cycles/m."""

#: Gd(n0) in m³ (lower bound, geometric mean, upper bound) per ISO 8608 class.
ISO8608_GD0 = {
    "A": (None, 16e-6, 32e-6),
    "B": (32e-6, 64e-6, 128e-6),
    "C": (128e-6, 256e-6, 512e-6),
    "D": (512e-6, 1024e-6, 2048e-6),
    "E": (2048e-6, 4096e-6, 8192e-6),
    "F": (8192e-6, 16384e-6, 32768e-6),
    "G": (32768e-6, 65536e-6, 131072e-6),
    "H": (131072e-6, 262144e-6, None),
}
_BOUNDS = {"lower": 0, "mean": 1, "upper": 2}


class RoadPSD(NamedTuple):
    """A power-law random road. A pytree (fields may be arrays for vmap).

    Attributes:
        gd0: Gd(n0), spatial displacement PSD at n0, m³ (= m² per cycle/m).
        speed: vehicle speed V, m/s.
        waviness: exponent w (2 for the classic ISO classes).
        n0: reference spatial frequency, cycles/m.
    """

    gd0: jnp.ndarray | float
    speed: jnp.ndarray | float
    waviness: jnp.ndarray | float = 2.0
    n0: jnp.ndarray | float = N0

    @classmethod
    def from_paper(cls, G, p, speed) -> "RoadPSD":
        """The paper's Eq. 12 ``PSD(f) = G V^(p-1) / f^p`` (G in m²·(cycles/m)^(p-1))."""
        return cls(gd0=G / N0**p, speed=speed, waviness=p)

    def check(self) -> None:
        """Raise ValueError naming the first non-physical concrete field."""
        if checks.plain_positive(*self):
            return  # all Python floats, finite and > 0: what the checks below accept
        for name in self._fields:
            checks.field(f"road.{name}", getattr(self, name))
        checks.positive("road.gd0", self.gd0)
        checks.positive("road.speed", self.speed)
        checks.positive("road.waviness", self.waviness)
        checks.positive("road.n0", self.n0)

    def valid(self):
        """Traced-safe mask of physical roads (every field finite and > 0), batch-shaped booleans."""
        ok = True
        for x in self:
            x = jnp.asarray(x)
            ok = ok & jnp.isfinite(x) & (x > 0)
        return jnp.asarray(ok)

    def spatial_psd(self, n):
        """One-sided spatial PSD Gd(n), m³, at spatial frequency n (cycles/m)."""
        return self.gd0 * (jnp.asarray(n) / self.n0) ** (-self.waviness)

    def temporal_psd(self, f):
        """One-sided temporal PSD of the road displacement G(f) = Gd(f/V)/V, m²/Hz."""
        return self.spatial_psd(jnp.asarray(f) / self.speed) / self.speed

    @property
    def velocity_intensity(self):
        """White-noise intensity q of the road velocity (m²/s), valid for w = 2."""
        return 2.0 * jnp.pi**2 * self.gd0 * self.n0**2 * self.speed


def ISO8608(road_class: str, speed: float, waviness: float = 2.0, bound: str = "mean") -> RoadPSD:
    """ISO 8608 road of class A–H at ``speed`` m/s.

    Args:
        road_class: "A" … "H" (case-insensitive).
        speed: vehicle speed, m/s (> 0).
        waviness: PSD exponent w (default 2).
        bound: which Gd(n0) of the class range: "mean" (geometric mean, default),
            "lower" or "upper".

    Returns:
        :class:`RoadPSD`. ``ISO8608("C", 20.0).gd0 == 256e-6``.

    Raises:
        ValueError: unknown class or bound, class without that bound (A lower, H
            upper), non-positive speed or waviness.
    """
    if not isinstance(road_class, str):
        raise ValueError(f"road_class must be one of A-H (a str), got {road_class!r}")
    key = road_class.strip().upper()
    if key not in ISO8608_GD0:
        raise ValueError(f"road_class must be one of A-H, got {road_class!r}")
    if bound not in _BOUNDS:
        raise ValueError(f"bound must be 'lower', 'mean' or 'upper', got {bound!r}")
    gd0 = ISO8608_GD0[key][_BOUNDS[bound]]
    if gd0 is None:
        raise ValueError(f"ISO 8608 class {key} has no {bound} bound")
    checks.field("speed", speed)
    checks.field("waviness", waviness)
    checks.positive("speed", speed)
    checks.positive("waviness", waviness)
    scalar = lambda v: float(v) if not hasattr(v, "shape") else v  # noqa: E731
    return RoadPSD(gd0=gd0, speed=scalar(speed), waviness=scalar(waviness))


class Sine(NamedTuple):
    """Sinusoidal road ``x0(t) = amplitude · sin(2π · freq · t)``.

    Attributes:
        amplitude: m (the paper: 0.06).
        freq: Hz (the paper: 2).
    """

    amplitude: jnp.ndarray | float = 0.06
    freq: jnp.ndarray | float = 2.0

    @classmethod
    def paper(cls) -> "Sine":
        return cls()

    def check(self) -> None:
        """Raise ValueError naming the first non-physical concrete field."""
        if checks.plain_positive(*self):
            return  # all Python floats, finite and > 0: what the checks below accept
        for name in self._fields:
            checks.field(f"sine.{name}", getattr(self, name))
        checks.positive("sine.amplitude", self.amplitude)
        checks.positive("sine.freq", self.freq)

    def valid(self):
        """Traced-safe mask of physical sines (amplitude and frequency finite and > 0)."""
        a, f = jnp.asarray(self.amplitude), jnp.asarray(self.freq)
        return jnp.isfinite(a) & (a > 0) & jnp.isfinite(f) & (f > 0)

def iso_class(gd0) -> str:
    """ISO 8608 class letter of a road with displacement PSD ``gd0`` = Gd(n0), m³.

    By the standard's class boundaries (:data:`ISO8608_GD0`): class X holds
    ``lower_X <= Gd(n0) < upper_X`` (A below 32e-6, H from 131072e-6 up).

    Raises:
        ValueError: ``gd0`` not finite and > 0.
    """
    checks.positive("gd0", gd0)
    g = float(gd0)
    for key, (_, _, upper) in ISO8608_GD0.items():
        if upper is None or g < upper:
            return key
    raise AssertionError("unreachable")  # H has no upper bound
