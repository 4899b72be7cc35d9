"""Robust TMD tuning over payload, for every family: expected and worst-case objective over sprung-mass samples.

A real car's sprung mass varies with passengers and cargo; a TMD tuned for the
nominal body mass ``M_b`` is detuned when it changes. This module tunes the TMD
(and optionally the suspension) for a set of payload samples at once:

* samples: body masses ``M_b,p = (1 + δ_p) M_b`` with ``δ_p`` evenly spaced over
  ``payload`` (default −10 % … +40 % around the paper's 332 kg), the TMD mass
  fixed at ``μ M_b`` (nominal);
* per sample ``p``: the objective ``f_p = Σ_i w_i m_{i,p} / s_{i,p}`` with the
  metrics ``m`` (as :mod:`tmdopt.optimize`: acc, sws, dtl, stroke, wk_acc) on the
  same road and ``s_{i,p}`` the **passive car at the same payload** (so ``f_p`` is
  "fraction of passive at this load");
* ``mode="mean"``: minimise ``Σ_p π_p f_p`` (π uniform by default: the expected
  value under a uniform payload distribution);
* ``mode="worst"``: minimise ``max_p f_p`` by the **epigraph** form — an extra
  variable ``t`` (log-parametrised), objective ``t``, constraints
  ``f_p / t − 1 <= 0`` — which the augmented-Lagrangian solver handles exactly
  (no smoothing; the max is attained with KKT multipliers on the worst samples);
* constraints apply **per payload sample**: ``metric_p <= factor × passive_p`` (or
  an absolute bound), i.e. default "SWS and DTL no worse than the passive car at
  every load".

All samples are evaluated with ``vmap`` inside one objective; the solve is
:func:`tmdopt.tuning.optimize.constrained_minimize` (vmapped over multi-starts), compiled
once per structure. :func:`robust_optimize` takes any family's car (its metrics, defaults and constraints;
the body mass ``mb`` varied); :func:`detuning` gives metric-vs-payload curves of any quarter-car designs in
one call.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.models.quarter_car import TMD, QuarterCar
from tmdopt.tuning.problem import Structure, pick_best
from tmdopt.tuning.optimize import Design, design_of, problem_of
from tmdopt.models.families import family_of
from tmdopt.models.plant import METRICS, excitation_of, quarter_car_metric_vector
from tmdopt.roads.psd import ISO8608
from tmdopt.tuning.solver import SolverOptions, constrained_minimize

__all__ = ["MAX_PAYLOAD_SAMPLES", "PAYLOAD", "Detuning", "RobustResult", "RobustStructure", "detuning", "payload_masses", "robust_optimize"]

PAYLOAD = (-0.10, 0.40)
"""Default payload range: relative change of the body mass, −10 % to +40 %."""


@dataclasses.dataclass(frozen=True)
class RobustStructure(Structure):
    """A :class:`~tmdopt.tuning.problem.Structure` whose metrics are vmapped over samples of some car
    parameters (``vary``, default the body mass ``mb``: ``data["samples"]`` (P, len(vary))), for the
    design and the reference alike; ``mode`` "mean" or "worst" (epigraph variable ``t`` last)."""

    mode: str = "mean"
    vary: tuple = ("mb",)
    n_design: int = 0

    def params_of(self, x, data) -> dict:
        p = dict(data["params"])
        p.update(zip(self.tune[: self.n_design], [x[i] for i in range(self.n_design)]))
        return p

    def metrics_at(self, x, data):
        """(P, len(metrics)) metrics of the tuned values ``x`` (SI) at every sample."""
        params = self.params_of(x, data)
        return jax.vmap(lambda v: self.evaluate(self.plant, dict(params, **dict(zip(self.vary, v))), data))(data["samples"])

    def per_sample(self, u, data):
        x = self.physical(u, data)
        return x, self.metrics_at(x, data)

    def __call__(self, u, data):
        x, m = self.per_sample(u, data)
        fp = jnp.sum(data["weights"] * m / data["scales"], axis=1)  # (P,)
        idx = jnp.asarray([self.plant.metrics.index(c) for c in self.constrained], dtype=jnp.int32)
        g = (m[:, idx] / data["constraint_bounds"] - 1.0).reshape(-1) if self.constrained else jnp.zeros((0,), u.dtype)
        if self.mode == "worst":
            t = x[-1]
            f = t
            g = jnp.concatenate([fp / t - 1.0, g])
        else:
            f = jnp.sum(data["pweights"] * fp)
        return f, g, jnp.concatenate([fp, m.reshape(-1)])

    def finalize(self, data):
        """Per-sample normalisation (P, len(metrics)) and constraint bounds (P, m): the base rule
        (:meth:`~tmdopt.tuning.problem.Structure.finalize`) with the reference at each sample."""
        ref = data["reference"]

        def one(v):
            d, passive = Structure.finalize(self, dict(data, reference=dict(ref, **dict(zip(self.vary, v)))))
            return d["scales"], d["constraint_bounds"], passive

        scales, bounds_abs, passive = jax.vmap(one)(data["samples"])
        return dict(data, scales=scales, constraint_bounds=bounds_abs), passive


@functools.partial(jax.jit, static_argnames=("st",))
def _robust_prepare(st: RobustStructure, X0, data):
    """Passive metrics per sample, normalisation, per-sample bounds, starts in u (small program)."""
    d, passive = st.finalize(data)
    n = st.n_design
    U0 = jax.vmap(lambda x: st.to_u(x, d))(X0)
    if st.mode == "worst":  # epigraph variable t starts 1 % above the start's worst sample
        def t0(u):
            x, m = st.per_sample(jnp.concatenate([u[:n], jnp.zeros((1,))]), d)
            return jnp.log(1.01 * jnp.max(jnp.sum(d["weights"] * m / d["scales"], axis=1)))
        U0 = U0.at[:, n].set(jax.vmap(t0)(U0))
    return U0, d, passive


def _robust_solve(st, X0, data, options):
    U0, d, passive = _robust_prepare(st, X0, data)
    sol = constrained_minimize(st, U0, d, options)  # the generic solver, compiled once per structure
    X = jax.vmap(lambda u: st.physical(u, d))(sol.u)
    return sol, X, passive, d["constraint_bounds"], d


class RobustResult(NamedTuple):
    """Result of :func:`robust_optimize`.

    Attributes:
        design: best start's :class:`~tmdopt.tuning.optimize.Design` with metrics at the nominal
            body mass (``car`` is the nominal car).
        params: tuned values, ``{name: SI}``.
        objective: expected (mode "mean") or worst-case ("worst") fraction of passive.
        mode: "mean" | "worst". converged, feasible: flags of the best start.
        mb: (P,) body-mass samples, kg (the nominal one repeated where the samples leave it).
        samples: ``{name: (P,)}`` the varied car parameters' samples (SI). pweights: (P,) expectation weights.
        per_sample: (P,) objective f_p at each sample (fraction of passive at that load).
        metrics: ``{name: (P,) array}`` RMS metrics per sample (SI).
        passive: ``{name: (P,) array}`` the passive car's metrics per sample.
        starts: ``{"x": (S, n), "objective": (S,), "feasible": (S,), "converged": (S,)}``.
        tune: tuned variable names. solve: raw :class:`~tmdopt.tuning.optimize.SolveResult`.
        compared: one entry per design of ``compare``, evaluated the same way: ``{"params", "objective" (mean
            or worst of its per_sample, as ``mode``), "per_sample" (P,), "metrics" {name: (P,)}, "feasible"}``
            (feasible: every constraint held at every sample, to 1e-6).
    """

    design: Design
    params: dict
    objective: float
    mode: str
    converged: bool
    feasible: bool
    mb: np.ndarray
    samples: dict
    pweights: np.ndarray
    per_sample: np.ndarray
    metrics: dict
    passive: dict
    starts: dict
    tune: tuple
    solve: object
    compared: list = []


def payload_masses(car, payload=PAYLOAD, samples: int = 7) -> np.ndarray:
    """(samples,) body masses ``(1 + δ) M_b`` for δ evenly spaced over ``payload`` (kg), of any family's car.

    Raises:
        ValueError: ``samples < 1``, a range with ``1 + δ <= 0`` or lower > upper.
    """
    if not hasattr(car, "mb") or not hasattr(car, "check"):
        raise ValueError(f"car must be a car with a body mass mb (a QuarterCar, a HalfCar, ...), got {car!r}"[:300])
    car.check()
    if np.ndim(car.mb) != 0:
        raise ValueError(f"car.mb must be one number, got shape {np.shape(car.mb)}")
    samples = checks.integer("samples", samples, 1, MAX_PAYLOAD_SAMPLES, "MAX_PAYLOAD_SAMPLES")
    try:
        lo, hi = (float(v) for v in payload)
    except (TypeError, ValueError):
        raise ValueError(f"payload must be (lo, hi) relative changes of the body mass, got {payload!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and -1.0 < lo <= hi):
        raise ValueError(f"payload must be (lo, hi) with -1 < lo <= hi, got {payload!r}")
    return float(car.mb) * (1.0 + np.linspace(lo, hi, samples))


MAX_PAYLOAD_SAMPLES = 100_000
"""Most payload samples (body masses) of :func:`payload_masses`, :func:`robust_optimize` and :func:`detuning`."""


def _masses(name: str, masses, what: str = "body masses (kg)") -> np.ndarray:
    """(P,) body masses, kg (or other samples: ``what``), checked: real, finite, > 0, one axis,
    1 <= P <= MAX_PAYLOAD_SAMPLES."""
    checks.real(name, masses)
    mbs = np.atleast_1d(np.asarray(masses, dtype=float))
    if mbs.ndim != 1 or not 1 <= mbs.shape[0] <= MAX_PAYLOAD_SAMPLES:
        raise ValueError(f"{name} must be a 1-D (P,) array of {what} with 1 <= P <= {MAX_PAYLOAD_SAMPLES}, "
                         f"got shape {mbs.shape}")
    checks.positive(name, mbs)
    return mbs


def robust_optimize(
    mu: float | None = None,
    car=None,
    road=None,
    *,
    mode: str = "mean",
    payload=PAYLOAD,
    samples: int = 7,
    masses=None,
    parameters=None,
    pweights=None,
    compare=(),
    tune=None,
    objective=None,
    constraints="passive",
    bounds="default",
    starts: int = 16,
    seed: int = 0,
    x0=None,
    options: SolverOptions | None = None,
) -> RobustResult:
    """Tune for the expected (``mode="mean"``) or worst-case (``"worst"``) objective over payload, or over samples
    of any car parameters (e.g. an identified vehicle's, :func:`tmdopt.identification.parameter_samples`).

    Args:
        mu: TMD mass ratio to the *nominal* body mass (> 0; default the family's).
        car: nominal car of any family (default the paper's quarter car). The payload changes the body
            mass ``mb`` alone (the half car's pitch inertia and CG stay: a load at the CG).
        road: :class:`~tmdopt.roads.psd.RoadPSD` (w = 2, exact H2; default ISO C, 20 m/s)
            or :class:`~tmdopt.roads.psd.Sine`.
        mode: "mean" (weighted mean over samples) or "worst" (epigraph minimax).
        payload, samples: body-mass range (relative) and number of samples
            (:func:`payload_masses`); or give ``masses`` (P,) in kg directly.
        parameters: ``{name: (P,) values}`` (SI): samples of any of the car's parameters instead of the payload
            (sample ``p`` is one car; e.g. ``{"ks": ..., "cb": ...}``); not a tuned one, nor with ``masses``.
        pweights: (P,) nonnegative expectation weights (normalised; default uniform).
        compare: designs to evaluate on the same samples, each ``{name: value}`` of every tuned name (e.g. the
            ``params`` of tunings of other cars): :attr:`RobustResult.compared`.
        tune, objective, constraints, bounds, starts, seed, x0, options: as in
            :func:`tmdopt.tuning.optimize.optimize` (default the family's); constraints hold at every
            sample, with "passive" meaning the passive car at the same payload.

    Returns:
        :class:`RobustResult`.

    Raises:
        ValueError: bad argument (named).
    """
    road = ISO8608("C", 20.0) if road is None else road
    if excitation_of(road) == "profile":
        raise ValueError("robust_optimize supports a RoadPSD or a Sine road, not a Profile")
    if mode not in ("mean", "worst"):
        raise ValueError(f"mode must be 'mean' or 'worst', got {mode!r}")
    fam = family_of(car)
    mu = fam.default_mu if mu is None else mu
    checks.positive("mu", mu, scalar=True)
    problem, setup = problem_of(mu, car, road, tune=tune, objective=objective, constraints=constraints,
                                         bounds=bounds, starts=starts, seed=seed, x0=x0, rigid_mass=False)
    car = setup.car
    tune, worst, n = problem.tune, mode == "worst", len(problem.tune)
    vary, values, pw = _samples(car, payload, samples, masses, parameters, pweights, problem.data["params"], tune)
    compare = _compared(compare, tune, problem.structure.linear)
    base = problem.structure
    st = RobustStructure(**{f.name: getattr(base, f.name) for f in dataclasses.fields(base)}, mode=mode, vary=vary, n_design=n)
    data = dict(problem.data, pweights=jnp.asarray(pw), samples=jnp.asarray(values))
    X0 = problem.x0
    if worst:
        st = dataclasses.replace(st, tune=tune + ("t",), bounded=st.bounded + (False,),
                                 linear=st.linear + (False,) if st.linear else ())  # t on a log scale
        data.update({k: jnp.concatenate([data[k], jnp.zeros((1,))]) for k in ("log_lo", "log_hi", "log_ref")})
        X0 = np.concatenate([X0, np.ones((X0.shape[0], 1))], axis=1)
    sol, X, passive, _, d = _robust_solve(st, jnp.asarray(X0), data, SolverOptions(**fam.solver) if options is None else options)
    s = jax.tree_util.tree_map(np.asarray, sol)
    X = np.asarray(X)
    best = pick_best(s.feasible, s.f, s.g)
    params = dict(zip(tune, map(float, X[best, :n])))
    car_b, tmd_b = design_of(setup, tune, X[best, :n])
    P = values.shape[0]
    vocab = st.plant.metrics
    fp, m = s.aux[best][:P], s.aux[best][P:].reshape(P, len(vocab))
    keep = tuple(k for k in vocab if k != "wk_acc" or st.wk_acc)
    nominal = fam.design_metrics(car_b, tmd_b, road, wk=st.wk_acc)
    design = Design(car_b, tmd_b, {k: float(nominal[k]) for k in keep})
    return RobustResult(
        design=design, params=params, objective=float(s.f[best]), mode=mode, converged=bool(s.converged[best]),
        feasible=bool(s.feasible[best]), mb=values[:, vary.index("mb")] if "mb" in vary else np.full(P, float(car.mb)),
        samples={k: values[:, i] for i, k in enumerate(vary)}, pweights=pw, per_sample=fp,
        metrics={k: m[:, vocab.index(k)] for k in keep},
        passive={k: np.asarray(passive)[:, vocab.index(k)] for k in keep},
        starts={"x": X[:, :n], "objective": s.f, "feasible": s.feasible, "converged": s.converged},
        tune=tune, solve=sol, compared=_evaluate(st, d, compare, tune, keep, mode, pw))


def _samples(car, payload, samples, masses, parameters, pweights, params, tune):
    """The varied names, their (P, k) samples (SI) and (P,) normalised expectation weights, checked."""
    if parameters is not None and masses is not None:
        raise ValueError("give masses or parameters, not both (parameters may hold 'mb')")
    if parameters is None:
        vary = ("mb",)
        values = (payload_masses(car, payload, samples) if masses is None else _masses("masses", masses))[:, None]
    else:
        if not isinstance(parameters, dict) or not parameters:
            raise ValueError(f"parameters must be a non-empty dict {{name: (P,) values}}, got {parameters!r}"[:300])
        vary = tuple(parameters)
        for k in vary:
            if k not in params or k in tune:
                why = "is tuned" if k in tune else f"is not a parameter of the car ({', '.join(params)})"
                raise ValueError(f"parameters: {k!r} {why}")
        cols = [_masses(f"parameters[{k!r}]", parameters[k], "samples (SI)") for k in vary]  # > 0, 1-D, bounded
        if len({len(c) for c in cols}) != 1:
            sizes = ", ".join(f"{k}: {len(c)}" for k, c in zip(vary, cols))
            raise ValueError(f"parameters: every name needs the same number of samples, got {sizes}")
        values = np.stack(cols, axis=1)
    P = values.shape[0]
    if pweights is not None:
        checks.real("pweights", pweights)
    pw = np.full(P, 1.0 / P) if pweights is None else np.asarray(pweights, dtype=float)
    checks.nonnegative("pweights", pw)
    if pw.shape != (P,) or not pw.sum() > 0:
        raise ValueError(f"pweights must have shape ({P},) and a positive sum, got {pweights!r}")
    return vary, values, pw / pw.sum()


def _compared(compare, tune, linear) -> list:
    """The designs to compare, each as (len(tune),) tuned values, checked."""
    if isinstance(compare, dict) or not isinstance(compare, (list, tuple)):
        raise ValueError(f"compare must be a list of {{name: value}} designs, got {compare!r}"[:300])
    out = []
    for c in compare:
        if not isinstance(c, dict) or set(c) != set(tune):
            raise ValueError(f"compare: each design must give every tuned name ({', '.join(tune)}), got {c!r}"[:300])
        for k, lin in zip(tune, linear or (False,) * len(tune)):
            if lin and not (isinstance(c[k], (int, float)) and not isinstance(c[k], bool)):
                raise ValueError(f"compare[{k!r}] must be one number (a position, m), got {c[k]!r}"[:300])
            if lin:
                checks.finite(f"compare[{k!r}]", c[k])
            else:
                checks.positive(f"compare[{k!r}]", c[k], scalar=True)
        out.append({k: float(c[k]) for k in tune})
    return out


@functools.partial(jax.jit, static_argnames=("st",))
def _metrics_at(st, X, d):
    return jax.vmap(lambda x: st.metrics_at(x, d))(X)


def _evaluate(st, d, compare, tune, keep, mode, pw) -> list:
    """Each compared design's per-sample objective, metrics and feasibility (the tuning's own evaluation)."""
    if not compare:
        return []
    X = jnp.asarray([[c[k] for k in tune] for c in compare])
    m = np.asarray(_metrics_at(st, X, d))  # (C, P, metrics)
    w, scales = np.asarray(d["weights"]), np.asarray(d["scales"])
    vocab = st.plant.metrics
    idx = [vocab.index(c) for c in st.constrained]
    out = []
    for c, mc in zip(compare, m):
        fp = np.sum(w * mc / scales, axis=1)
        ok = bool(np.all(mc[:, idx] <= np.asarray(d["constraint_bounds"]) * (1 + 1e-6))) if idx else True
        out.append({"params": c, "objective": float(np.max(fp) if mode == "worst" else np.sum(pw * fp)),
                    "per_sample": fp, "metrics": {k: mc[:, vocab.index(k)] for k in keep}, "feasible": ok})
    return out


class Detuning(NamedTuple):
    """Metric-vs-payload curves of one or more designs.

    Attributes:
        mb: (P,) body masses, kg.
        metrics: ``{name: (D, P)}`` RMS metrics of each design at each body mass (SI).
        passive: ``{name: (P,)}`` the passive car at each body mass.
        ratio: ``{name: (D, P)}`` metrics / passive at the same mass (1 = passive).
    """

    mb: np.ndarray
    metrics: dict
    passive: dict
    ratio: dict


@functools.partial(jax.jit, static_argnums=(0, 6))
def _detuning_jit(excitation, car0, cars, tmds, inp, mbs, wk):
    """(D, P, 5) metrics of designs (cars, tmds batched (D,)) at body masses mbs (P,); (P, 5) passive car0."""
    def mv(car, tmd):
        return quarter_car_metric_vector(car, tmd, excitation, inp, 0.0, 0.0, wk)

    def at(car, tmd):
        return jax.vmap(lambda mb: mv(car._replace(mb=mb), tmd))(mbs)

    design = jax.vmap(at)(cars, tmds)
    passive = jax.vmap(lambda mb: mv(car0._replace(mb=mb), None))(mbs)
    return design, passive


def detuning(car: QuarterCar, tmds, road=None, masses=None, *, payload=PAYLOAD, samples: int = 51,
             wk: bool = False) -> Detuning:
    """Metrics of each design over body mass (the TMD mass stays fixed): detuning curves.

    Args:
        car: nominal car (its ks/cb are used for every design).
        tmds: a :class:`~tmdopt.models.quarter_car.TMD` or a sequence of them (D designs), or a list of
            :class:`~tmdopt.tuning.optimize.Design` (their car's ks/cb are then used).
        road: RoadPSD (default ISO C, 20 m/s) or Sine.
        masses: (P,) body masses, kg (default :func:`payload_masses` over ``payload``).
        wk: also compute ``wk_acc`` (ISO 2631-1 a_w).

    Returns:
        :class:`Detuning`.
    """
    checks.instance("car", car, QuarterCar)
    car.check()
    road = ISO8608("C", 20.0) if road is None else road
    exc = excitation_of(road)
    if exc == "profile":
        raise ValueError("detuning supports a RoadPSD or a Sine road")
    mbs = payload_masses(car, payload, samples) if masses is None else _masses("masses", masses)
    if isinstance(tmds, (TMD, Design)):
        items = [tmds]
    elif isinstance(tmds, (list, tuple)) and tmds and not hasattr(tmds, "_fields"):
        items = list(tmds)
    else:
        raise ValueError(f"tmds must be a TMD, a Design or a non-empty sequence of them, got {tmds!r}"[:300])
    cars, ts = [], []
    for it in items:
        c, t = (it.car, it.tmd) if isinstance(it, Design) else (car, it)
        checks.instance("tmds entry", t, TMD, "a TMD (or a Design with a TMD)")
        checks.instance("tmds entry car", c, QuarterCar)
        c.check()
        t.check()
        for nt, name in ((c, "car"), (t, "tmd")):
            if any(np.ndim(x) != 0 for x in nt):
                raise ValueError(f"tmds: each design's {name} must have scalar fields (one design each), got {nt!r}"[:300])
        cars.append(c)
        ts.append(t)
    stack = lambda seq, cls: cls(*(jnp.asarray([float(getattr(x, f)) for x in seq]) for f in cls._fields))
    inp = jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float64), road)
    d, p = _detuning_jit(exc, car, stack(cars, QuarterCar), stack(ts, TMD), inp, jnp.asarray(mbs), bool(wk))
    d, p = np.asarray(d), np.asarray(p)
    keep = METRICS[:3] + (("wk_acc",) if wk else ())
    return Detuning(mb=mbs, metrics={k: d[:, :, METRICS.index(k)] for k in keep},
                    passive={k: p[:, METRICS.index(k)] for k in keep},
                    ratio={k: d[:, :, METRICS.index(k)] / p[None, :, METRICS.index(k)] for k in keep})
