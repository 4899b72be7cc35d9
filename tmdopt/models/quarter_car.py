"""Presets built on :mod:`tmdopt.systems.builder`: the quarter car, the TMD, a 1-DOF primary.

Every model in tmdopt is assembled by :class:`tmdopt.systems.builder.Model`; the
functions here only name nodes, elements and parameters.

Correct equations of motion of the quarter car with a TMD on the body
(x_b body, x_w wheel, x_t TMD, x_0 road; the paper's Eqs. 1, 2, 6, 7 have
sign and index errors)::

    M_b x_b'' = -K_s (x_b - x_w) - C_b (x_b' - x_w') - K_TMD (x_b - x_t) - C_TMD (x_b' - x_t')
    M_w x_w'' =  K_s (x_b - x_w) + C_b (x_b' - x_w') - K_t (x_w - x_0) [- C_t (x_w' - x_0')]
    M_TMD x_t'' = K_TMD (x_b - x_t) + C_TMD (x_b' - x_t')

Outputs: body acceleration x_b'' (m/s²), suspension working space
SWS = x_b - x_w (m), dynamic tire load DTL = K_t (x_w - x_0) (N), TMD stroke
x_t - x_b (m).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from tmdopt.core import checks
from tmdopt.core.batching import broadcast_map
from tmdopt.systems.builder import GROUND, ROAD, Damper, Force, Mass, Model, Spring, acc, force, rel, replace


def _all_ok(positive, nonnegative=()):
    """``all(isfinite(x) & x > 0)`` over ``positive`` and ``>= 0`` over ``nonnegative`` (broadcast)."""
    ok = True
    for x in positive:
        x = jnp.asarray(x)
        ok = ok & jnp.isfinite(x) & (x > 0)
    for x in nonnegative:
        x = jnp.asarray(x)
        ok = ok & jnp.isfinite(x) & (x >= 0)
    return jnp.asarray(ok)


class QuarterCar(NamedTuple):
    """Quarter-car parameters (SI). A pytree: fields may be arrays for vmap.

    Attributes:
        mb: sprung (body) mass M_b, kg.
        mw: unsprung (wheel) mass M_w, kg.
        ks: suspension stiffness K_s, N/m.
        cb: suspension damping C_b, N·s/m.
        kt: tire stiffness K_t, N/m.
        ct: tire damping C_t, N·s/m (0 in the paper).
    """

    mb: jnp.ndarray | float = 332.0
    mw: jnp.ndarray | float = 40.0
    ks: jnp.ndarray | float = 25000.0
    cb: jnp.ndarray | float = 1500.0
    kt: jnp.ndarray | float = 200000.0
    ct: jnp.ndarray | float = 0.0

    @classmethod
    def paper(cls) -> "QuarterCar":
        """The paper's Table 1: 332 kg, 40 kg, 25 kN/m, 1500 N·s/m, 200 kN/m, no tire damping."""
        return cls()

    def check(self) -> None:
        """Raise ValueError naming the first non-physical concrete parameter."""
        if checks.plain_positive(self.mb, self.mw, self.ks, self.cb, self.kt) and checks.plain_nonnegative(self.ct):
            return  # all Python floats, all physical: what the checks below accept, without them
        for name in self._fields:
            checks.field(f"QuarterCar.{name}", getattr(self, name))
        for name in ("mb", "mw", "ks", "cb", "kt"):
            checks.positive(f"QuarterCar.{name}", getattr(self, name))
        checks.nonnegative("QuarterCar.ct", self.ct)

    def valid(self):
        """Traced-safe mask of physical designs (fields finite, > 0, ``ct >= 0``), batch-shaped booleans.

        The entry points use it under a user's jit/vmap/grad, where :meth:`check` cannot see
        the values, to turn a non-physical design into ``inf`` results."""
        return _all_ok([self.mb, self.mw, self.ks, self.cb, self.kt], [self.ct])

    @property
    def body_freq_hz(self):
        """Uncoupled body frequency sqrt(K_s/M_b)/(2π), Hz (the primary of Eq. 11)."""
        return jnp.sqrt(jnp.asarray(self.ks) / self.mb) / (2 * jnp.pi)


class TMD(NamedTuple):
    """Tuned mass damper parameters (SI). A pytree.

    Attributes:
        m: TMD mass, kg.
        k: TMD stiffness K_TMD, N/m.
        c: TMD damping C_TMD, N·s/m.
    """

    m: jnp.ndarray | float
    k: jnp.ndarray | float
    c: jnp.ndarray | float

    def check(self) -> None:
        """Raise ValueError naming the first non-physical concrete parameter."""
        if checks.plain_positive(*self):
            return  # all Python floats, finite and > 0: what the checks below accept
        for name in ("m", "k", "c"):
            checks.field(f"TMD.{name}", getattr(self, name))
            checks.positive(f"TMD.{name}", getattr(self, name))

    def valid(self):
        """Traced-safe mask of physical TMDs (fields finite and > 0), batch-shaped booleans."""
        return _all_ok([self.m, self.k, self.c])

    @property
    def freq_hz(self):
        """TMD natural frequency sqrt(k/m)/(2π), Hz."""
        return jnp.sqrt(jnp.asarray(self.k) / self.m) / (2 * jnp.pi)

    @property
    def zeta(self):
        """TMD damping ratio c / (2 sqrt(k m)) (relative to the TMD's own frequency)."""
        return jnp.asarray(self.c) / (2 * jnp.sqrt(jnp.asarray(self.k) * self.m))


def check_design(car, tmd, *, tmd_required: bool = False) -> None:
    """Check a quarter-car design: ``car`` a :class:`QuarterCar`, ``tmd`` a :class:`TMD` or ``None``.

    Concrete fields are checked (:meth:`QuarterCar.check`, :meth:`TMD.check`); traced ones pass.

    Args:
        car: the quarter car. tmd: its TMD, or ``None`` (the passive car).
        tmd_required: refuse ``tmd=None``.

    Raises:
        ValueError: naming ``car`` / ``tmd`` (wrong type: e.g. None, a plain tuple) or the bad field.
    """
    checks.instance("car", car, QuarterCar)
    car.check()
    if tmd is None and not tmd_required:
        return
    checks.instance("tmd", tmd, TMD, "a TMD" if tmd_required else "a TMD or None (the passive car)")
    tmd.check()


def valid_design(car: QuarterCar, tmd: TMD | None):
    """Traced-safe mask of physical designs: :meth:`QuarterCar.valid` and :meth:`TMD.valid` (batch booleans)."""
    ok = car.valid()
    return ok if tmd is None else ok & tmd.valid()


class SDOF(NamedTuple):
    """Single-degree-of-freedom primary structure (SI): mass m, spring k, damper c >= 0."""

    m: jnp.ndarray | float = 1.0
    k: jnp.ndarray | float = 1.0
    c: jnp.ndarray | float = 0.0

    def check(self) -> None:
        for name in self._fields:
            checks.field(f"SDOF.{name}", getattr(self, name))
        checks.positive("SDOF.m", self.m)
        checks.positive("SDOF.k", self.k)
        checks.nonnegative("SDOF.c", self.c)


def attach_tmd(model: Model, host: str, name: str = "tmd") -> Model:
    """Return ``model`` with a TMD (mass + spring + damper) hung on node or point ``host``.

    The new node is ``name``; its parameters are ``m_<name>``, ``k_<name>``,
    ``c_<name>`` and its elements ``<name>_spring`` / ``<name>_damper``
    (element force ``k (x_tmd - x_host)``).
    """
    hosts = model.nodes + tuple(p.name for p in model.points)
    if host not in hosts:
        raise ValueError(f"attach_tmd: host node {host!r} not in {hosts}")
    return replace(
        model,
        masses=model.masses + (Mass(name, f"m_{name}"),),
        springs=model.springs + (Spring(f"{name}_spring", name, host, f"k_{name}"),),
        dampers=model.dampers + (Damper(f"{name}_damper", name, host, f"c_{name}"),),
    )


@functools.lru_cache(maxsize=None)
def quarter_car_model(with_tmd: bool = True) -> Model:
    """Topology of the quarter car (nodes ``body``, ``wheel``[, ``tmd``]) on a road."""
    base = Model(
        masses=(Mass("body", "mb"), Mass("wheel", "mw")),
        springs=(Spring("suspension_spring", "body", "wheel", "ks"), Spring("tire_spring", "wheel", ROAD, "kt")),
        dampers=(Damper("suspension_damper", "body", "wheel", "cb"), Damper("tire_damper", "wheel", ROAD, "ct")),
    )
    return attach_tmd(base, "body") if with_tmd else base


def quarter_car_outputs(with_tmd: bool = True):
    """Outputs (acc, SWS, DTL[, TMD stroke]) of :func:`quarter_car_model`."""
    outs = (acc("body"), rel("body", "wheel"), force("tire_spring"))
    return outs + ((rel("tmd", "body"),) if with_tmd else ())


def quarter_car_params(car: QuarterCar, tmd: TMD | None) -> dict:
    """Parameter pytree of :func:`quarter_car_model` for ``car`` and ``tmd``."""
    p = dict(car._asdict())
    if tmd is not None:
        p.update(m_tmd=tmd.m, k_tmd=tmd.k, c_tmd=tmd.c)
    return p


def quarter_car_state_space(car: QuarterCar, tmd: TMD | None):
    """State space of the quarter car (+ TMD) with outputs :func:`quarter_car_outputs`.

    Input: road velocity (m/s). State ``[x_b-x_0, x_w-x_0, (x_t-x_0), x_b', x_w', (x_t')]``.
    """
    with_tmd = tmd is not None
    return quarter_car_model(with_tmd).state_space(quarter_car_params(car, tmd), quarter_car_outputs(with_tmd))


@functools.lru_cache(maxsize=None)
def sdof_model(excitation: str = "force", with_tmd: bool = True) -> Model:
    """Topology of a 1-DOF primary (node ``primary``) with an optional TMD.

    Args:
        excitation: ``"force"`` (point force ``force`` on the primary, spring and
            damper to fixed ground) or ``"base"`` (spring and damper to a moving
            base, the ``road`` input).
        with_tmd: attach a TMD to the primary.
    """
    if excitation not in ("force", "base"):
        raise ValueError(f"excitation must be 'force' or 'base', got {excitation!r}")
    end = GROUND if excitation == "force" else ROAD
    base = Model(
        masses=(Mass("primary", "m"),),
        springs=(Spring("primary_spring", "primary", end, "k"),),
        dampers=(Damper("primary_damper", "primary", end, "c"),),
        forces=(Force("force", "primary"),) if excitation == "force" else (),
    )
    return attach_tmd(base, "primary") if with_tmd else base


def sdof_params(primary: SDOF, tmd: TMD | None) -> dict:
    p = dict(primary._asdict())
    if tmd is not None:
        p.update(m_tmd=tmd.m, k_tmd=tmd.k, c_tmd=tmd.c)
    return p


def invariant_points(car: QuarterCar) -> dict:
    """The quarter car's invariant points (Hedrick & Butsuen, 1990): frequencies where a response
    per unit road displacement is the same whatever acts between body and wheel (spring, damper,
    inerter, actuator, any controller), because there the tire force balances the wheel's inertia.

    * body acceleration: ``|x_b'' / x_0| = K_t / M_b`` at ``ω = sqrt(K_t / M_w)`` (the wheel's
      tire-only frequency);
    * SWS: ``|(x_b − x_w) / x_0| = (M_b + M_w) / M_b`` at ``ω = sqrt(K_t / (M_b + M_w))``.

    Both assume no tire damping (C_t = 0) and nothing from the body or wheel to ground. A TMD on
    the body moves them: with TMD mass m_t it is the sprung *momentum* that is invariant,
    ``|(M_b x_b'' + m_t x_t'') / x_0| = K_t`` at ``sqrt(K_t / M_w)``, so the body acceleration
    there depends on the TMD (a rigid mass gives ``K_t / (M_b + m_t)``); the SWS point moves to
    ``sqrt(K_t / (M_b + m_t + M_w))`` only in the rigid limit. An ideal skyhook (body to ground)
    is not bound by them.

    Returns:
        ``{"acc": (f Hz, value 1/s²), "sws": (f Hz, value, dimensionless)}``.
    """
    checks.instance("car", car, QuarterCar)
    car.check()
    mb, mw, kt = float(car.mb), float(car.mw), float(car.kt)
    return {"acc": (math.sqrt(kt / mw) / (2 * math.pi), kt / mb),
            "sws": (math.sqrt(kt / (mb + mw)) / (2 * math.pi), (mb + mw) / mb)}


@jax.jit
def quarter_car_state_matrix(car, tmd):
    """State matrices ``A`` of the quarter car (+ TMD) designs, ``batch + (n, n)``, 1/s.

    Args:
        car: :class:`~tmdopt.models.quarter_car.QuarterCar` (fields scalars or arrays).
        tmd: :class:`~tmdopt.models.quarter_car.TMD` (fields may be arrays) or ``None``.

    Returns:
        ``A`` of :func:`~tmdopt.models.quarter_car.quarter_car_state_space` over the broadcast batch,
        ``batch + (n, n)`` (n = 4 without, 6 with a TMD).
    """
    return broadcast_map(lambda c, t: quarter_car_state_space(c, t).A, car, tmd)


def quarter_car_default_bounds(car: QuarterCar, m_tmd: float) -> dict:
    """Documented physical box bounds per variable, ``{name: (lo, hi)}`` in SI units.

    * ``k_tmd``: TMD natural frequency 0.1–30 Hz, ``k = m (2π f)²``. Above 30 Hz
      (≈ 2.5× the paper car's wheel hop) the TMD moves with the body at every
      mode of the quarter car: a rigid added mass. Below 0.1 Hz it is a free
      mass on a damper.
    * ``c_tmd``: ``[1e-3, 20] × 2 m_tmd ω_body`` with ``ω_body = sqrt(K_s/M_b)``
      (TMD damping ratio 0.001–20 at the body mode).
    * ``ks``, ``cb``: ``[1/4, 4] ×`` the car's value.
    """
    wb = math.sqrt(float(car.ks) / float(car.mb))
    cref = 2.0 * m_tmd * wb
    return {
        "k_tmd": (m_tmd * (2 * math.pi * 0.1) ** 2, m_tmd * (2 * math.pi * 30.0) ** 2),
        "c_tmd": (1e-3 * cref, 20.0 * cref),
        "ks": (float(car.ks) / 4.0, float(car.ks) * 4.0),
        "cb": (float(car.cb) / 4.0, float(car.cb) * 4.0),
    }
