"""The quarter car's tuning problem: default bounds, start points (the paper's formula first), the set-up."""

from __future__ import annotations

import math
from typing import Mapping, NamedTuple, Sequence
import numpy as np
from tmdopt.core import checks
from tmdopt.models.quarter_car import TMD, QuarterCar, quarter_car_params
from tmdopt.roads.psd import ISO8608, RoadPSD, Sine
from tmdopt.models.formulas import paper_tmd
from tmdopt.models.plant import quarter_car_plant
from tmdopt.tuning.problem import prepare
from tmdopt.tuning.spec import PASSIVE_CONSTRAINTS, canonical_tune, resolve_bounds
from tmdopt.tuning.starts import MAX_STARTS, halton

__all__ = [
    "default_bounds", "design_of", "quarter_car_problem", "QuarterCarSetup", "start_points",
]


def default_bounds(car: QuarterCar, m_tmd: float) -> dict:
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


def start_points(n: int, car: QuarterCar, m_tmd: float | None, tune: Sequence[str], seed: int = 0,
                 bounds: Mapping | None = None, include_formula: bool = True) -> np.ndarray:
    """(n, len(tune)) starting designs in SI units.

    TMD frequency log-uniform from ¼ of the body mode ``sqrt(K_s/M_b)`` to 1.5× the
    wheel-hop frequency ``sqrt((K_s+K_t)/M_w)`` (0.35–17.7 Hz for the paper's car),
    TMD damping ratio log-uniform in [0.02, 1], ``ks``/``cb`` log-uniform in
    [0.5, 2] × the car's value; scrambled Halton points (``seed`` shifts them).
    Start 0 is the paper's formula design (Eq. 11, δ = 0.2, the car's ks/cb) when
    ``include_formula``. Points are moved 0.1 % inside ``bounds``.
    """
    n = checks.integer("starts", n, 1, MAX_STARTS, "MAX_STARTS")
    seed = checks.integer("seed", seed, 0)
    checks.instance("car", car, QuarterCar)
    car.check()
    canonical_tune(tune, m_tmd is not None)  # checked; the columns keep the given order
    tune = tuple(tune)
    if m_tmd is not None:
        checks.positive("m_tmd", m_tmd)
    fb = math.sqrt(float(car.ks) / float(car.mb)) / (2 * math.pi)
    fw = math.sqrt((float(car.ks) + float(car.kt)) / float(car.mw)) / (2 * math.pi)
    h = halton(n, 4, seed)
    f = np.exp(np.log(fb / 4) + h[:, 0] * (np.log(1.5 * fw) - np.log(fb / 4)))
    z = np.exp(np.log(0.02) + h[:, 1] * (np.log(1.0) - np.log(0.02)))
    pts = {"ks": float(car.ks) * 2.0 ** (2 * h[:, 2] - 1), "cb": float(car.cb) * 2.0 ** (2 * h[:, 3] - 1)}
    if m_tmd is not None:
        k = m_tmd * (2 * np.pi * f) ** 2
        pts.update(k_tmd=k, c_tmd=2 * z * np.sqrt(k * m_tmd))
    X = np.stack([pts[v] for v in tune], axis=1)
    if include_formula and n > 1 or n == 1:
        form = {"ks": float(car.ks), "cb": float(car.cb)}
        if m_tmd is not None:
            t = paper_tmd(m_tmd / float(car.mb), car)
            form.update(k_tmd=float(t.k), c_tmd=float(t.c))
        X[0] = [form[v] for v in tune]
    if bounds:
        for j, v in enumerate(tune):
            if bounds.get(v) is not None:
                lo, hi = np.log(bounds[v][0]), np.log(bounds[v][1])
                X[:, j] = np.exp(np.clip(np.log(X[:, j]), lo + 1e-3 * (hi - lo), hi - 1e-3 * (hi - lo)))
    return X


class QuarterCarSetup(NamedTuple):
    """What :func:`quarter_car_problem` resolved besides the problem: the car, the base TMD
    (fixed values of untuned k/c), the formula TMD, and whether start 0 is the formula design."""

    car: QuarterCar
    tmd: TMD | None
    formula: TMD | None
    formula_first: bool
    road: object


def quarter_car_problem(mu: float = 0.2, car: QuarterCar | None = None, road=None, *, tune=("k_tmd", "c_tmd"),
                        objective="acc", constraints=PASSIVE_CONSTRAINTS, bounds=None, starts: int = 64,
                        seed: int = 0, x0=None, tmd: TMD | None = None, t_start: float = 0.0,
                        rigid_mass: bool = True, band=None) -> tuple:
    """The tuning problem of the quarter car with a TMD of mass ``mu·M_b`` on the body.

    Args: as :func:`tmdopt.optimize` (``mu = 0``: no TMD, tune ks/cb only).
        rigid_mass: evaluate the fair baseline "TMD mass added rigidly to the body" as a
            companion design (free: same compiled program).

    Returns:
        ``(TuningProblem, QuarterCarSetup)``.
    """
    car = QuarterCar.paper() if car is None else car
    if not isinstance(car, QuarterCar):
        raise ValueError(f"car must be a QuarterCar, got {type(car).__name__}")
    car.check()
    _one_design("car", car)
    road = ISO8608("C", 20.0) if road is None else road
    if isinstance(road, (RoadPSD, Sine)):
        _one_design("road", road)
    checks.field("mu", mu)
    checks.nonnegative("mu", mu, scalar=True)
    if np.ndim(mu) != 0:
        raise ValueError(f"mu must be one number, got shape {np.shape(mu)}")
    checks.integer("starts", starts, 1, MAX_STARTS, "MAX_STARTS")
    checks.integer("seed", seed, 0)
    if tmd is not None:
        checks.instance("tmd", tmd, TMD)
        tmd.check()
        _one_design("tmd", tmd)
    with_tmd = float(mu) > 0
    tune = canonical_tune(tune, with_tmd)
    m_tmd = float(mu) * float(car.mb) if with_tmd else None
    formula = paper_tmd(float(mu), car) if with_tmd else None
    base = None
    if with_tmd:
        base = TMD(m_tmd, float(formula.k), float(formula.c)) if tmd is None else TMD(m_tmd, float(tmd.k), float(tmd.c))
        base.check()
    defaults = default_bounds(car, m_tmd if with_tmd else 1.0)
    bnd = resolve_bounds(bounds, tune, defaults)
    formula_first = x0 is None and with_tmd and tmd is None
    if x0 is None:
        X0 = start_points(starts, car, m_tmd, tune, seed, {v: b for v, b in bnd.items() if b is not None})
        form = dict(k_tmd=float(formula.k), c_tmd=float(formula.c), ks=float(car.ks), cb=float(car.cb)) if with_tmd else {}
        in_box = all(bnd[v] is None or bnd[v][0] < X0[0, j] < bnd[v][1] for j, v in enumerate(tune))
        formula_first = formula_first and in_box and np.allclose(X0[0], [form[v] for v in tune], rtol=1e-12)
    else:
        X0 = x0
    params = {k: float(v) for k, v in quarter_car_params(car, base).items()}
    ref = {k: float(v) for k, v in car._asdict().items()}
    companions = {"rigid_mass": dict(ref, mb=float(car.mb) + m_tmd)} if (with_tmd and rigid_mass) else {}
    problem = prepare(quarter_car_plant(with_tmd), params, road, reference=quarter_car_plant(False), reference_params=ref,
                      tune=tune, objective=objective, constraints=constraints, bounds=bnd, defaults=defaults, x0=X0,
                      companions=companions, t_start=t_start, band=band)
    return problem, QuarterCarSetup(car, base, formula, bool(formula_first), road)


def _one_design(name: str, nt) -> None:
    """Refuse a batched NamedTuple (a tuning problem tunes one design on one input)."""
    for f in nt._fields:
        if np.ndim(getattr(nt, f)) != 0:
            raise ValueError(f"{name}.{f} must be one number for a tuning problem (tune one design on one "
                             f"input; loop or vmap over designs outside), got shape {np.shape(getattr(nt, f))}")


def design_of(setup: QuarterCarSetup, tune: tuple, x) -> tuple:
    """(car, tmd) with the tuned values ``x`` (SI) applied."""
    params = dict(zip(tune, map(float, x)))
    car = setup.car._replace(ks=params.get("ks", float(setup.car.ks)), cb=params.get("cb", float(setup.car.cb)))
    if setup.tmd is None:
        return car, None
    t = setup.tmd
    return car, TMD(t.m, params.get("k_tmd", t.k), params.get("c_tmd", t.c))
