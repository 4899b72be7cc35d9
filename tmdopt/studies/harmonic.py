"""Harmonic objectives, for every family: the peak of a frequency response (H∞) and the response at one frequency.

Responses are per metre of road *displacement*, ``|H_y(j2πf)|`` for any of the family's outputs y (the quarter
car's acc (1/s²), sws (–) or dtl (N/m)), from :func:`tmdopt.models.analysis.freq_response` of the family's plant;
for a car with a wheelbase the rear road is the front one delayed by the wheelbase at ``speed``
(``H = H_front + H_rear e^{-jωτ}``).

* :func:`peak_response`: exact peak over a band — a log-spaced grid (``num`` points)
  then Newton polish of ``|H|²`` in log-frequency at the best grid point (as
  :mod:`tmdopt.reproduce.validate` does for Den Hartog). Differentiable in the design by the
  envelope theorem (the peak location is held fixed under differentiation).
* :func:`harmonic_optimize`: minimise the peak (``objective="peak"``) or the
  response at ``freq_hz`` (``objective="freq"``, e.g. the paper's 2 Hz sine), both
  divided by the passive car's, optionally subject to RMS constraints on a random
  or sine road (:class:`tmdopt.tuning.optimize.Constraint`); solved by
  :func:`tmdopt.tuning.optimize.constrained_minimize` over multi-starts.
* :func:`sine_story`: what a design does under a sine road at steady state
  (:func:`tmdopt.sine_metrics`), from rest (:func:`tmdopt.models.simulate.simulate`, the
  transient included, and its peak) and on the random road (:func:`tmdopt.h2_metrics`).

A TMD tuned to cancel body motion at one frequency is an undamped absorber
(``k = m (2π f)²``, ``c → 0``): it nulls the steady state at that frequency but
leaves two lightly damped modes beside it, which ring when the sine starts from
rest and amplify a broadband (random) road.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.models.analysis import MAX_POINTS, freq_response, h2_metrics, sine_metrics
from tmdopt.models.families import family_of
from tmdopt.systems.stability import is_stable
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.tuning.optimize import Design
from tmdopt.tuning.problem import Structure, finalize, pick_best
from tmdopt.tuning.optimize import design_of, problem_of
from tmdopt.models.plant import excitation_of
from tmdopt.roads.psd import ISO8608, RoadPSD, Sine
from tmdopt.tuning.solver import SolverOptions, constrained_minimize

__all__ = ["HarmonicStructure", "harmonic_optimize", "peak_response", "response_at", "sine_story"]


def _mag2(plant, params, out: int, f, tau=None):
    """|H_out(j2πf)|² per metre of road displacement; f scalar Hz (``tau``: the rear road's delay, s)."""
    ss = plant.state_space(params)
    H = freq_response(ss, jnp.reshape(f, (1,)))[0, out]
    H = H[0] if tau is None else H[0] + H[1] * jnp.exp(-2j * jnp.pi * f * tau)
    H = H * (2j * jnp.pi * f)
    return jnp.real(H * jnp.conj(H))


def _peak(plant, params, out: int, f_min: float, f_max: float, num: int, tau=None, newton: int = 8):
    """(peak |H|, f_peak Hz) over [f_min, f_max]: log grid + Newton polish in log f."""
    lf = jnp.linspace(math.log(f_min), math.log(f_max), num)
    ps, tz = jax.lax.stop_gradient((params, tau))
    m = jax.vmap(lambda x: _mag2(plant, ps, out, jnp.exp(x), tz))(lf)
    x0 = lf[jnp.argmax(m)]
    d1 = jax.grad(lambda x: _mag2(plant, ps, out, jnp.exp(x), tz))
    d2 = jax.grad(d1)
    h = (lf[1] - lf[0])

    def step(x, _):
        c = d2(x)
        xn = x - d1(x) / jnp.where(c < 0, c, -1.0)
        return jnp.clip(jnp.where(c < 0, xn, x), jnp.maximum(x0 - h, lf[0]), jnp.minimum(x0 + h, lf[-1])), None

    xs, _ = jax.lax.scan(step, x0, None, length=newton)
    xs = jax.lax.stop_gradient(xs)
    ok = is_stable(plant.state_space(params).A)
    return jnp.where(ok, jnp.sqrt(_mag2(plant, params, out, jnp.exp(xs), tau)), jnp.inf), jnp.exp(xs)


@functools.partial(jax.jit, static_argnums=(0, 2, 3, 4, 5))
def _peak_jit(plant, params, out, f_min, f_max, num, tau):
    return _peak(plant, params, out, f_min, f_max, num, tau)


def _design(car, tmd, output: str, speed, what: str):
    """The family's plant, parameters, output index and rear-road delay (None without a wheelbase) of one design."""
    fam = family_of(car)
    checks.instance("car", car, fam.car_type)
    car.check()
    if tmd is not None:
        checks.instance("tmd", tmd, fam.tmd_type)
        tmd.check()
    for name, x in (("car", car), ("tmd", tmd)):
        if x is not None and any(np.ndim(v) for v in x):
            raise ValueError(f"{name} must be one design (scalar fields) for {what}, got {x!r}"[:300])
    plant = fam.plant(0 if tmd is None else 1)
    if not isinstance(output, str) or output not in plant.names:
        raise ValueError(f"output must be one of {', '.join(plant.names)}, got {output!r}")
    params = fam.params(car, tmd)
    tau = None
    if plant.wheelbase:
        if speed is None:
            raise ValueError(f"speed (m/s) is needed for {what} of a car with a wheelbase (the rear road's delay)")
        checks.positive("speed", speed, scalar=True)
        tau = float(plant.tau(params, float(speed)))
    elif speed is not None:
        raise ValueError(f"speed is only for a car with a wheelbase, got speed={speed!r}")
    return plant, params, plant.names.index(output), tau


def peak_response(car, tmd, output: str | None = None, f_min: float = 0.3, f_max: float = 30.0, num: int = 600,
                  speed: float | None = None):
    """Exact peak of ``|H_output(j2πf)|`` over ``[f_min, f_max]`` Hz (per metre of road), any family.

    Args:
        car, tmd: unbatched design of any family (tmd None: passive car).
        output: one of the family's outputs (default its objective: the quarter car's "acc" (1/s²); "sws" (–),
            "dtl" (N/m), ...).
        f_min, f_max: band, Hz. num: grid points (log-spaced) before the Newton polish;
            the grid must resolve the peak's half-power width.
        speed: m/s, for a car with a wheelbase (the rear road delayed).

    Returns:
        ``(peak, f_peak)`` floats; ``(inf, f)`` for an unstable design.
    """
    checks.positive("f_min", f_min, scalar=True)
    checks.positive("f_max", f_max, scalar=True)
    if not f_max > f_min:
        raise ValueError(f"f_max must be > f_min, got f_max={f_max!r}, f_min={f_min!r}")
    checks.integer("num", num, 2, MAX_POINTS, "MAX_POINTS")
    output = family_of(car).default_objective if output is None else output
    plant, params, out, tau = _design(car, tmd, output, speed, "peak_response")
    p, f = _peak_jit(plant, params, out, float(f_min), float(f_max), int(num), tau)
    return float(p), float(f)


def response_at(car, tmd, freq_hz: float, output: str | None = None, speed: float | None = None) -> float:
    """``|H_output(j2πf)|`` at one frequency (per metre of road displacement), any family; inf if unstable.

    The family's steady-state metrics (``design_metrics``) under a sine of amplitude √2: RMS = |H|."""
    checks.positive("freq_hz", freq_hz, scalar=True)
    fam = family_of(car)
    output = fam.default_objective if output is None else output
    _design(car, tmd, output, speed, "response_at")
    sine = Sine(math.sqrt(2.0), float(freq_hz))  # amplitude √2 -> RMS = |H|
    return float(fam.design_metrics(car, tmd, sine, speed=speed)[output])


@dataclasses.dataclass(frozen=True)
class HarmonicStructure(Structure):
    """A :class:`~tmdopt.tuning.problem.Structure` of any family whose objective is |H_out| at
    ``data["freq"]`` (``kind="freq"``) or its peak over the band (``"peak"``), divided by the
    passive car's (``data["href"]``), the rear road delayed by ``data["tau"]`` for a car with a
    wheelbase; the RMS constraints as in the base structure."""

    kind: str = "freq"
    output: int = 0
    f_min: float = 0.3
    f_max: float = 30.0
    num: int = 600

    def value(self, x, data):
        p = self.params_of(x, data)
        tau = data.get("tau")
        if self.kind == "peak":
            return _peak(self.plant, p, self.output, self.f_min, self.f_max, self.num, tau)
        v = jnp.sqrt(_mag2(self.plant, p, self.output, data["freq"], tau))
        return jnp.where(is_stable(self.plant.state_space(p).A), v, jnp.inf), data["freq"]

    def __call__(self, u, data):
        x = self.physical(u, data)
        v, fpk = self.value(x, data)
        metrics = self.metrics(x, data)
        return v / data["href"], self.constraint_values(metrics, data), jnp.concatenate([metrics, jnp.stack([v, fpk])])


def harmonic_optimize(
    mu: float | None = None,
    car=None,
    *,
    objective: str = "freq",
    output: str | None = None,
    freq_hz: float = 2.0,
    band=(0.3, 30.0),
    road=None,
    constraints=(),
    tune=None,
    bounds="default",
    starts: int = 16,
    seed: int = 0,
    options: SolverOptions | None = None,
    speed: float | None = None,
):
    """Tune the TMD of any family for a harmonic objective: response at ``freq_hz`` or peak over ``band``.

    Args:
        mu: TMD mass ratio (> 0; default the family's). car: any family's (default the paper's quarter car).
        objective: "freq" (|H_output| at ``freq_hz``) or "peak" (H∞ over ``band``, Hz).
        output: one of the family's outputs (default its objective: the quarter car's "acc"; "sws", "dtl", ...).
        road: input for the RMS constraints (RoadPSD or Sine; default the sine
            ``Sine(0.06, freq_hz)``); constraints: as :func:`tmdopt.tuning.optimize.optimize`
            (default none).
        tune, bounds, starts, seed, options: as :func:`tmdopt.tuning.optimize.optimize` (default the family's).
        speed: m/s, for a car with a wheelbase (the rear road delayed; required there).

    Returns:
        dict: ``design`` (:class:`~tmdopt.tuning.optimize.Design`, metrics on ``road``),
        ``params``, ``objective`` (fraction of passive), ``value`` (|H| of the design),
        ``passive_value``, ``f_peak`` (Hz; ``freq_hz`` for "freq"), ``formula``
        (the Eq. 11 TMD's value), ``converged``, ``feasible``.
    """
    if objective not in ("freq", "peak"):
        raise ValueError(f"objective must be 'freq' or 'peak', got {objective!r}")
    fam = family_of(car)
    mu = fam.default_mu if mu is None else mu
    output = fam.default_objective if output is None else output
    names = fam.plant(1).names
    if not isinstance(output, str) or output not in names:
        raise ValueError(f"output must be one of {', '.join(names)}, got {output!r}")
    checks.positive("freq_hz", freq_hz, scalar=True)
    f_min, f_max = (float(b) for b in band)
    checks.positive("band lower", f_min)
    if not f_max > f_min:
        raise ValueError(f"band must be (lo, hi) with hi > lo, got {band!r}")
    checks.positive("mu", mu)
    if fam.plant(0).wheelbase and speed is None:
        raise ValueError(f"speed (m/s) is needed for the harmonic tuning of a car with a wheelbase ({fam.name})")
    road = Sine(0.06, float(freq_hz)) if road is None else road
    if excitation_of(road) == "profile":
        raise ValueError("harmonic_optimize constraints need a RoadPSD or Sine road")
    problem, setup = problem_of(mu, car, road, tune=tune, constraints=constraints or (), bounds=bounds,
                                starts=starts, seed=seed, rigid_mass=False,
                                speed=None if isinstance(road, RoadPSD) else speed)
    car, form = setup.car, setup.formula
    base = problem.structure
    st = HarmonicStructure(**{f.name: getattr(base, f.name) for f in dataclasses.fields(base)}, kind=objective,
                           output=base.plant.names.index(output), f_min=f_min, f_max=f_max)
    data, _ = finalize(problem)  # absolute constraint bounds from the passive car on ``road``
    kw = {"speed": speed} if fam.plant(0).wheelbase else {}
    if objective == "peak":
        p_val, _ = peak_response(car, None, output, f_min, f_max, st.num, **kw)
        f_val, _ = peak_response(car, form, output, f_min, f_max, st.num, **kw)
    else:
        p_val, f_val = response_at(car, None, freq_hz, output, **kw), response_at(car, form, freq_hz, output, **kw)
    data = dict(data, freq=jnp.asarray(float(freq_hz)), href=jnp.asarray(p_val))
    if base.plant.wheelbase:
        data["tau"] = jnp.asarray(float(base.plant.tau({k: float(v) for k, v in problem.data["params"].items()},
                                                        float(speed))))
    U0 = jax.vmap(lambda x: st.to_u(x, data))(jnp.asarray(problem.x0))
    sol = jax.tree_util.tree_map(np.asarray, constrained_minimize(
        st, U0, data, SolverOptions(**fam.solver) if options is None else options))
    X = np.asarray(jax.vmap(lambda u: st.physical(u, data))(jnp.asarray(sol.u)))
    best = pick_best(sol.feasible, sol.f, sol.g)
    params = dict(zip(st.tune, map(float, X[best])))
    car_b, tmd_b = design_of(setup, st.tune, X[best])
    aux = sol.aux[best]
    vocab = st.plant.metrics
    metrics = {k: float(aux[i]) for i, k in enumerate(vocab) if k != "wk_acc"}
    return {
        "design": Design(car_b, tmd_b, metrics), "params": params, "objective": float(sol.f[best]),
        "value": float(aux[len(vocab)]), "f_peak": float(aux[len(vocab) + 1]), "passive_value": float(p_val),
        "formula_value": float(f_val), "converged": bool(sol.converged[best]), "feasible": bool(sol.feasible[best]),
    }


def sine_story(car: QuarterCar, designs: dict, sine: Sine = Sine(0.06, 2.0), road=None, duration: float = 8.0,
               dt: float = 2e-3, window: float = 1.0) -> dict:
    """Sine road at steady state vs from rest, and the random-road cost, for named designs.

    Args:
        car: the car (its ks/cb used for every design unless a design is a
            :class:`~tmdopt.tuning.optimize.Design`, whose car is used).
        designs: ``{name: TMD | None | Design}`` (None: passive).
        sine: the sine road. road: random road for the H2 numbers (default ISO C, 20 m/s).
        duration: simulated time from rest, s. dt: step, s.
        window: length of the first window for the start-up RMS, s.

    Returns:
        ``{name: {"steady_acc_rms", "startup_acc_rms" (first ``window`` s from rest),
        "late_acc_rms" (last ``window`` s), "peak_acc_from_rest", "steady_sws_rms",
        "startup_sws_rms", "random_acc_rms", "random_sws_rms", "random_dtl_rms"}}`` (SI),
        plus per design ``"history"``: (t, acc) arrays of the simulation from rest.
    """
    from tmdopt.models.simulate import simulate

    road = ISO8608("C", 20.0) if road is None else road
    checks.instance("designs", designs, dict, "a dict {name: TMD | None | Design}")
    checks.instance("sine", sine, Sine)
    checks.positive("duration", duration, scalar=True)
    checks.positive("dt", dt, scalar=True)
    checks.positive("window", window, scalar=True)
    out = {}
    for name, d in designs.items():
        c, t = (d.car, d.tmd) if isinstance(d, Design) else (car, d)
        ss = sine_metrics(c, t, sine)
        sim = simulate(c, t, sine, dt, duration=duration, history=True)
        tt = np.asarray(sim.t)
        acc, sws = np.asarray(sim.history.acc), np.asarray(sim.history.sws)
        first, last = tt < window, tt >= tt[-1] - window
        rr = h2_metrics(c, t, road)
        out[name] = {
            "steady_acc_rms": float(ss.acc), "steady_sws_rms": float(ss.sws),
            "startup_acc_rms": float(np.sqrt(np.mean(acc[first] ** 2))),
            "startup_sws_rms": float(np.sqrt(np.mean(sws[first] ** 2))),
            "late_acc_rms": float(np.sqrt(np.mean(acc[last] ** 2))),
            "peak_acc_from_rest": float(np.max(np.abs(acc))),
            "random_acc_rms": float(rr.acc), "random_sws_rms": float(rr.sws), "random_dtl_rms": float(rr.dtl),
            "history": (tt, acc),
        }
    return out
