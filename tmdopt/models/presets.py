"""More vehicle models through the builder: TMD on the wheel, two TMDs, a seat mass.

Each preset is a few lines on :class:`tmdopt.systems.builder.Model` and
:func:`tmdopt.models.quarter_car.attach_tmd` (a seat is structurally the same as a TMD: a
mass on a spring and a damper hung on the body). Every metric function is an
exact H2 RMS on an ISO 8608 w = 2 road (:func:`road_rms`, reusing
:func:`tmdopt.systems.h2.h2_squared` and, for the ISO 2631-1 weighted RMS,
:func:`tmdopt.models.comfort.weighted_h2_squared`); they broadcast over batched
fields, ``jit``, ``vmap`` and ``grad`` like :func:`tmdopt.models.analysis.h2_metrics`,
so the optimizer can tune any of them with the same code.

Node names: ``body``, ``wheel`` (quarter car), ``tmd`` / ``tmd1`` / ``tmd2``
(TMD masses), ``seat``. Parameters: the :class:`~tmdopt.models.quarter_car.QuarterCar`
fields and ``m_<node>``, ``k_<node>``, ``c_<node>`` of each attached mass.

Equations of motion of the seat model (x_s seat, the rest as in
:mod:`tmdopt.models.quarter_car`)::

    M_s x_s'' = -k_s (x_s - x_b) - c_s (x_s' - x_b')
    M_b x_b'' = ... + k_s (x_s - x_b) + c_s (x_s' - x_b')
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from tmdopt.core import checks
from tmdopt.core.batching import broadcast_map
from tmdopt.systems.builder import Model, Output, StateSpace, acc, force, rel
from tmdopt.models.comfort import weighted_h2_squared
from tmdopt.systems.h2 import h2_squared, safe_sqrt
from tmdopt.models.quarter_car import TMD, QuarterCar, attach_tmd, check_design, quarter_car_model
from tmdopt.roads.psd import RoadPSD


class Seat(NamedTuple):
    """Seat (cushion + share of the occupant) on the body: mass m (kg), spring k (N/m), damper c (N·s/m).

    A pytree: fields may be arrays. There is no standard seat; :meth:`example`
    gives illustrative numbers, not data from the paper or a standard.
    """

    m: jnp.ndarray | float
    k: jnp.ndarray | float
    c: jnp.ndarray | float

    @classmethod
    def example(cls) -> "Seat":
        """Illustrative seat: 50 kg at 4 Hz with damping ratio 0.25 (k ≈ 31.6 kN/m, c ≈ 628 N·s/m)."""
        m, f, zeta = 50.0, 4.0, 0.25
        k = m * (2 * 3.141592653589793 * f) ** 2
        return cls(m, k, 2 * zeta * (k * m) ** 0.5)

    def check(self) -> None:
        for name in self._fields:
            checks.field(f"Seat.{name}", getattr(self, name))
        checks.positive("Seat.m", self.m)
        checks.positive("Seat.k", self.k)
        checks.nonnegative("Seat.c", self.c)


def _attached(p: dict, name: str, part) -> dict:
    p.update({f"m_{name}": part.m, f"k_{name}": part.k, f"c_{name}": part.c})
    return p


def _check_road(road: RoadPSD, who: str) -> None:
    checks.instance("road", road, RoadPSD)
    road.check()
    w = checks.concrete(road.waviness)
    if w is not None and not (w == 2.0).all():
        raise ValueError(f"{who} needs road waviness 2 (white road velocity), got {road.waviness!r}")


# ------------------------------------------------------------------ generic engine
def road_rms(model: Model, params: dict, outputs: tuple[Output, ...], road: RoadPSD,
             weighted: int | None = None) -> jnp.ndarray:
    """Exact RMS of builder outputs on an ISO 8608 w = 2 road (optionally + one Wk-weighted output).

    Args:
        model: builder model with a road input (static; hashable).
        params: parameter dict; values scalars or arrays broadcasting to a batch shape.
        outputs: output selectors (static tuple).
        road: :class:`~tmdopt.roads.psd.RoadPSD` (w = 2), fields may be batched too.
        weighted: index into ``outputs`` of an acceleration to weight with ISO 2631-1
            Wk (its a_w is appended as the last column), or None.

    Returns:
        (..., len(outputs) [+1]) RMS values in the outputs' units; ``inf`` for an
        unstable design or an output with direct feedthrough.

    Raises:
        ValueError: model without a road, missing or non-physical concrete
            parameters, bad ``weighted`` index, or waviness other than 2.
    """
    if not model.has_road:
        raise ValueError("road_rms needs a model with a road input")
    model.check_params(params)
    _check_road(road, "road_rms")
    outputs = tuple(outputs)
    if weighted is not None and not 0 <= weighted < len(outputs):
        raise ValueError(f"weighted must index outputs (0..{len(outputs) - 1}), got {weighted!r}")
    params = {k: params[k] for k in model.param_names}
    out = _road_rms(model, params, outputs, road, weighted)
    if checks.traced((params, road)):  # values unseen by the checks: non-physical -> inf
        ok = model.valid_params(params) & road.valid()
        out = checks.inf_where_invalid(out, jnp.broadcast_to(ok, jnp.shape(out)[:-1]))
    return out


@functools.partial(jax.jit, static_argnums=(0, 2, 4))
def _road_rms(model, params, outputs, road, weighted):
    return broadcast_map(lambda p, r: road_rms_unchecked(model, p, outputs, r, weighted), params, road)


def road_rms_unchecked(model: Model, params: dict, outputs, road: RoadPSD, weighted: int | None = None):
    """:func:`road_rms` for one unbatched design without validation (for use inside jit/vmap/grad)."""
    ss = model.state_space(params, tuple(outputs))
    if weighted is None:
        var = h2_squared(ss, 0, "astrom")
    else:
        var = weighted_h2_squared(ss, weighted, 0)
    return safe_sqrt(var * road.velocity_intensity)


# ------------------------------------------------------------------ TMD on the wheel
class PlacementMetrics(NamedTuple):
    """RMS metrics of a one-TMD quarter car (m/s², m, N, m, m/s²).

    Attributes:
        acc: body acceleration. sws: x_b - x_w. dtl: K_t (x_w - x_0).
        stroke: TMD stroke x_tmd - x_host. wk_acc: ISO 2631-1 Wk-weighted body acceleration.
    """

    acc: jnp.ndarray
    sws: jnp.ndarray
    dtl: jnp.ndarray
    stroke: jnp.ndarray
    wk_acc: jnp.ndarray


@functools.lru_cache(maxsize=None)
def wheel_tmd_model() -> Model:
    """Quarter car with the TMD (node ``tmd``) on the unsprung mass instead of the body."""
    return attach_tmd(quarter_car_model(False), "wheel", "tmd")


def wheel_tmd_outputs() -> tuple[Output, ...]:
    """(acc body, SWS, DTL, TMD stroke x_tmd - x_w)."""
    return (acc("body"), rel("body", "wheel"), force("tire_spring"), rel("tmd", "wheel"))


def wheel_tmd_params(car: QuarterCar, tmd: TMD) -> dict:
    return _attached(dict(car._asdict()), "tmd", tmd)


def wheel_tmd_metrics(car: QuarterCar, tmd: TMD, road: RoadPSD) -> PlacementMetrics:
    """Exact RMS metrics of the quarter car with a TMD on the wheel (:class:`PlacementMetrics`)."""
    check_design(car, tmd, tmd_required=True)
    rms = road_rms(wheel_tmd_model(), wheel_tmd_params(car, tmd), wheel_tmd_outputs(), road, weighted=0)
    return PlacementMetrics(*jnp.moveaxis(rms, -1, 0))


# ------------------------------------------------------------------ two TMDs
class TwoTMDMetrics(NamedTuple):
    """RMS metrics of a two-TMD quarter car (m/s², m, N, m, m, m/s²).

    Attributes:
        acc, sws, dtl: as in :class:`PlacementMetrics`. stroke1, stroke2: TMD strokes
        relative to their hosts. wk_acc: Wk-weighted body acceleration.
    """

    acc: jnp.ndarray
    sws: jnp.ndarray
    dtl: jnp.ndarray
    stroke1: jnp.ndarray
    stroke2: jnp.ndarray
    wk_acc: jnp.ndarray


@functools.lru_cache(maxsize=None)
def two_tmd_model(host1: str = "body", host2: str = "wheel") -> Model:
    """Quarter car with TMD ``tmd1`` on ``host1`` and ``tmd2`` on ``host2`` (each "body" or "wheel")."""
    for h in (host1, host2):
        if h not in ("body", "wheel"):
            raise ValueError(f"TMD host must be 'body' or 'wheel', got {h!r}")
    return attach_tmd(attach_tmd(quarter_car_model(False), host1, "tmd1"), host2, "tmd2")


def two_tmd_outputs(host1: str = "body", host2: str = "wheel") -> tuple[Output, ...]:
    """(acc body, SWS, DTL, stroke tmd1 - host1, stroke tmd2 - host2)."""
    return (acc("body"), rel("body", "wheel"), force("tire_spring"), rel("tmd1", host1), rel("tmd2", host2))


def two_tmd_params(car: QuarterCar, tmd1: TMD, tmd2: TMD) -> dict:
    return _attached(_attached(dict(car._asdict()), "tmd1", tmd1), "tmd2", tmd2)


def two_tmd_metrics(car: QuarterCar, tmd1: TMD, tmd2: TMD, road: RoadPSD,
                    hosts: tuple[str, str] = ("body", "wheel")) -> TwoTMDMetrics:
    """Exact RMS metrics of the quarter car with two TMDs on ``hosts`` (:class:`TwoTMDMetrics`)."""
    check_design(car, tmd1, tmd_required=True)
    checks.instance("tmd2", tmd2, TMD)
    tmd2.check()
    h1, h2 = hosts
    rms = road_rms(two_tmd_model(h1, h2), two_tmd_params(car, tmd1, tmd2), two_tmd_outputs(h1, h2), road, weighted=0)
    return TwoTMDMetrics(*jnp.moveaxis(rms, -1, 0))


# ------------------------------------------------------------------ seat
class SeatMetrics(NamedTuple):
    """RMS metrics of the quarter car with a seat (m/s², m/s², m/s², m, N, m).

    Attributes:
        seat_wk_acc: ISO 2631-1 Wk-weighted seat acceleration (the standard's seated
            measurement point). seat_acc: unweighted seat acceleration.
        acc, sws, dtl: body acceleration, x_b - x_w, K_t (x_w - x_0).
        seat_stroke: x_seat - x_b.
    """

    seat_wk_acc: jnp.ndarray
    seat_acc: jnp.ndarray
    acc: jnp.ndarray
    sws: jnp.ndarray
    dtl: jnp.ndarray
    seat_stroke: jnp.ndarray


@functools.lru_cache(maxsize=None)
def seat_model(with_tmd: bool = True) -> Model:
    """Quarter car (with or without the body TMD) plus a seat mass (node ``seat``) on the body."""
    return attach_tmd(quarter_car_model(with_tmd), "body", "seat")


def seat_outputs() -> tuple[Output, ...]:
    """(acc seat, acc body, SWS, DTL, seat stroke x_seat - x_b)."""
    return (acc("seat"), acc("body"), rel("body", "wheel"), force("tire_spring"), rel("seat", "body"))


def seat_params(car: QuarterCar, tmd: TMD | None, seat: Seat) -> dict:
    p = dict(car._asdict())
    if tmd is not None:
        _attached(p, "tmd", tmd)
    return _attached(p, "seat", seat)


def seat_metrics(car: QuarterCar, tmd: TMD | None, seat: Seat, road: RoadPSD) -> SeatMetrics:
    """Exact RMS metrics of the quarter car (+ body TMD or ``None``) with a seat (:class:`SeatMetrics`)."""
    check_design(car, tmd)
    checks.instance("seat", seat, Seat)
    seat.check()
    rms = road_rms(seat_model(tmd is not None), seat_params(car, tmd, seat), seat_outputs(), road, weighted=0)
    a = jnp.moveaxis(rms, -1, 0)
    return SeatMetrics(a[5], a[0], a[1], a[2], a[3], a[4])
