"""Time-domain simulation of the quarter car (+ TMD) on a sampled road: :func:`simulate` and its :class:`Simulation` (RMS, peak and histories of acc, SWS, DTL), over the linear-system kernels of :mod:`tmdopt.systems.simulate`."""

from __future__ import annotations

import functools
from typing import NamedTuple
import jax
import jax.numpy as jnp
from tmdopt.core import checks
from tmdopt.models.analysis import Metrics
from tmdopt.systems.builder import StateSpace
from tmdopt.core.dispatch import scalar_call
from tmdopt.systems.discretization import (
    MIN_EIG_DT,
    MAX_EIG_DT,
    check_dt,
    check_options,
    check_output_size,
    design_road_grid,
    discretize,
    grid_shape,
    road_samples,
    road_velocity,
    spectral_radius,
    spectral_radius_bound,
)
from tmdopt.models.quarter_car import quarter_car_state_matrix
from tmdopt.models.quarter_car import TMD, QuarterCar, check_design, quarter_car_state_space, valid_design
from tmdopt.roads.psd import Sine
from tmdopt.systems.simulate import (DEFAULT_CHUNK, STATIC_OPTIONS, block_defaults, finish, grid_designs_last,
    run_blocks, split_call)
from tmdopt.systems.gram import rms_kernel

__all__ = [
    "empty_simulation", "mask_simulation", "simulate", "Simulation",
]


class Simulation(NamedTuple):
    """Result of :func:`simulate` (quarter car [+ TMD] on a sampled road).

    Attributes:
        rms: :class:`~tmdopt.models.analysis.Metrics` of RMS values (m/s², m, N), ``batch``-shaped.
        peak: :class:`~tmdopt.models.analysis.Metrics` of peak |value| (m/s², m, N) if
            ``peak=True``, else ``None``.
        history: :class:`~tmdopt.models.analysis.Metrics` of time histories ``batch + (N,)``
            (acc, SWS, DTL) if ``history=True``, else ``None``.
        t: sample times ``(N,)``, s.
        stable: ``batch`` booleans.
    """

    rms: Metrics
    peak: Metrics
    history: Metrics | None
    t: jnp.ndarray
    stable: jnp.ndarray


def simulate(
    car: QuarterCar,
    tmd: TMD | None,
    road,
    dt: float | None = None,
    *,
    duration: float | None = None,
    t_start: float = 0.0,
    peak: bool = False,
    history: bool = False,
    method: str = "blocked",
    block: int | None = None,
    chunk: int = DEFAULT_CHUNK,
    group: int | None = None,
) -> Simulation:
    """Simulate the quarter car (+ TMD) on a sampled road; RMS / peak of acc, SWS, DTL.

    Args:
        car: :class:`~tmdopt.models.quarter_car.QuarterCar`; fields scalars or arrays (batched designs).
        tmd: :class:`~tmdopt.models.quarter_car.TMD` on the body (fields may be arrays), or ``None``
            for the passive car.
        road: road displacement x0 (m) at ``t_k = k dt``: a :class:`~tmdopt.roads.profiles.Profile`
            (e.g. from :func:`~tmdopt.roads.profiles.random_profile`), an array ``(..., N)``
            (leading axes: realizations), or a :class:`~tmdopt.roads.psd.Sine` (sampled
            over ``duration``; its fields may be arrays).
        dt: step, s. Default: the profile's dt, else 1e-3.
        duration: s; required for a Sine, optional truncation of a sampled road.
        t_start: metrics use samples with ``t_k >= t_start`` only (drop the transient).
        peak: also return the peak |value| of each metric (explicit method; for large
            batches about 10x slower than RMS alone).
        history: also return the time histories (``batch + (N,)`` each; explicit method).
        method, block, chunk, group: see :func:`simulate_ss`.

    Returns:
        :class:`Simulation`; batch shape ``broadcast(design batch, road batch)``.
        Units: acc m/s², SWS m, DTL N. Use ``tmdopt.improvement(passive.rms, tmd.rms)``
        for the % improvement on the same road realization.

    Raises:
        ValueError: non-physical parameters, ``dt <= 0``, NaN in the road, a ``t_start``
            past the end, or ``dt`` too large for the wheel-hop mode.
    """
    check_design(car, tmd)
    x0, dt = road_samples(road, dt, duration)
    k_start = check_options(dt, x0.shape[-1], t_start, method, block, chunk, group)
    batch = grid_shape((car, tmd), 0, x0, 1)
    check_output_size(batch, x0.shape[-1], 3, bool(history))
    if 0 in batch:  # an empty batch: empty results (as h2_metrics), nothing to simulate
        return empty_simulation(batch, x0.shape[-1], dt, bool(peak), bool(history))
    explicit = method == "scan" or bool(peak) or bool(history)
    block, group = block_defaults(explicit, block, group)
    # the simulation returns the dt check's bound too: one device call, one round trip
    out, bound = split_call(_qc_call(dt, k_start, peak, history, method, block, chunk, group), (car, tmd), 0, x0, 1,
                             Simulation)
    check_dt(quarter_car_state_matrix, (car, tmd), dt, bound, 0.0 if explicit else MIN_EIG_DT)
    if checks.traced((car, tmd, road)):  # values unseen by the checks: non-physical or too fast for dt -> inf
        ok = valid_design(car, tmd) & (road.valid() if isinstance(road, Sine) else True)
        if checks.traced((car, tmd)):  # the step-size check of check_dt, per design (its eigenvalues, not differentiated)
            rho = spectral_radius(jax.lax.stop_gradient(quarter_car_state_matrix(car, tmd)))
            ok = ok & (rho * dt <= MAX_EIG_DT)
        out = mask_simulation(out, jnp.broadcast_to(ok, batch))
    return out


def empty_simulation(batch: tuple, n_samples: int, dt: float, peak: bool, history: bool) -> Simulation:
    """The :class:`Simulation` of an empty batch (a 0 in ``batch``): empty arrays of the right shapes.

    Args:
        batch: the broadcast batch shape (contains 0). n_samples: samples N. dt: step, s.
        peak, history: whether peak / histories were asked for.
    """
    z = jnp.zeros(batch)
    m = Metrics(z, z, z)
    h = jnp.zeros(tuple(batch) + (n_samples,))
    return Simulation(m, m if peak else None, Metrics(h, h, h) if history else None, jnp.arange(n_samples) * dt,
                      jnp.zeros(batch, bool))


def mask_simulation(sim: Simulation, ok) -> Simulation:
    """``sim`` with ``inf`` metrics (and ``stable`` False) where the batch mask ``ok`` is False
    (:func:`tmdopt.core.checks.inf_where_invalid`; the sample times are kept)."""
    rms, peak, hist, stable = checks.inf_where_invalid((sim.rms, sim.peak, sim.history, sim.stable), ok)
    return Simulation(rms, peak, hist, sim.t, stable)


def _qc_call(dt, k_start, peak, history, method, block, chunk, group):
    """``call(design, x0)`` of the compiled quarter-car simulation; a design of Python floats
    travels as one packed argument (:func:`tmdopt.core.dispatch.scalar_call`)."""
    static = dict(dt=dt, k_start=k_start, peak=bool(peak), history=bool(history), method=method, block=block,
                  chunk=int(chunk), group=group)
    return lambda d, r: scalar_call(_simulate_qc, *d, rest=(r,), with_bound=not checks.traced((d, r)), **static)



def _qc_ss(design):
    car, tmd = design
    ss = quarter_car_state_space(car, tmd)
    return StateSpace(ss.A, ss.B, ss.C[:3], ss.D[:3])


@functools.partial(jax.jit, static_argnames=STATIC_OPTIONS)
def _simulate_qc(car, tmd, x0, dt, k_start, peak, history, method, block, chunk, group, with_bound=True):
    """(:class:`Simulation`, the dt check's spectral-radius bound, or None without ``with_bound``)."""
    out = _simulate_qc_impl(car, tmd, x0, dt, k_start, peak, history, method, block, chunk, group)
    return out, (spectral_radius_bound(quarter_car_state_matrix(car, tmd)) if with_bound else None)


def _simulate_qc_impl(car, tmd, x0, dt, k_start, peak, history, method, block, chunk, group):
    N = x0.shape[-1]
    count = N - k_start
    if method == "blocked" and not (peak or history):

        def kernel(design, x0):
            rms, stable = rms_kernel(jax.vmap(_qc_ss)(design), road_velocity(x0, dt), dt, k_start, block)
            return Metrics(rms[:, 0], rms[:, 1], rms[:, 2]), stable

        rms, stable = grid_designs_last(kernel, (car, tmd), 0, x0, 1, group)
        return Simulation(rms, None, None, jnp.arange(N) * dt, stable)

    def one(design, x0):
        ss = _qc_ss(design)
        s, m, y = run_blocks(discretize(ss, dt), road_velocity(x0, dt), k_start, history, method, block, chunk)
        rms, pk, stable = finish(ss, s, m, count)
        hist = Metrics(y[:, 0], y[:, 1], y[:, 2]) if history else None
        return Metrics(*rms), (Metrics(*pk) if peak else None), hist, stable

    rms, peak, hist, stable = design_road_grid(one, (car, tmd), 0, x0, 1, group)
    return Simulation(rms, peak, hist, jnp.arange(N) * dt, stable)
