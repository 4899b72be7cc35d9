"""Fair baselines: what the TMD is worth against doing something else with the same constraints.

:func:`baselines` holds a tuned TMD against

* ``rigid``: the same mass bolted rigidly to the body (``M_b + m_TMD``, no TMD) — free, it is
  evaluated in the TMD's own compiled solve;
* ``ks``: the passive car with ``K_s`` retuned alone for the same objective under the same
  constraints;
* ``ks_cb``: ``K_s`` and ``C_b`` retuned together;
* ``tmd_retune``: the TMD and ``K_s``, ``C_b`` tuned together;
* ``isd``, ``isd_series``, ``tmdi``, ``skyhook``: the other devices of :mod:`tmdopt.devices.catalog` (parallel and
  series inerter suspensions, TMD-inerter, ideal skyhook damper), each tuned for the same objective under the same
  constraints (:func:`tmdopt.devices.catalog.tune_device`);
* ``lq``: the LQ limit (:func:`tmdopt.devices.lq.lq_limit`), the best full-state-feedback active
  suspension (an actuator between body and wheel) with SWS and DTL no worse than passive — the
  yardstick of :func:`share_of_limit` (random road of waviness 2, objective ``acc`` only);
* ``lq_mass``: the same LQ limit on the car carrying the TMD's mass rigidly on the body
  (``M_b + m_TMD``) under the passive car's absolute SWS/DTL bounds: the yardstick for devices
  that add mass (a TMD, with a retuned suspension, can beat ``lq``, which keeps the car's masses).

Note that the ideal skyhook pushes against the inertial reference, which no suspension between
body and wheel can: it may beat the LQ limit (share > 100 %); its realisable form is the clipped
semi-active damper (:func:`tmdopt.models.nonlinear.simulate_semi_active`).

Each baseline is judged by one feasibility rule (:func:`tmdopt.tuning.optimize.feasible_against`,
metric within 1e-6 relative of its bound). The optimize CLI (``--baselines``) and
``python -m tmdopt.reproduce`` both use this function.
"""

from __future__ import annotations

from typing import NamedTuple

import math

from tmdopt.core import checks
from tmdopt.devices.catalog import DEVICE_DESCRIPTIONS, DEVICE_LABELS, DEVICES, device_plant, tune_device
from tmdopt.devices.lq import lq_limit, lq_plant
from tmdopt.models.quarter_car import TMD, quarter_car_params
from tmdopt.tuning.optimize import Design, OptimizeResult, feasible_against, optimize
from tmdopt.tuning.spec import PASSIVE_CONSTRAINTS, Constraint, parse_constraints, parse_objective
from tmdopt.models.plant import METRICS, excitation_of, quarter_car_plant

__all__ = ["BASELINES", "BASELINE_DESCRIPTIONS", "BASELINE_LABELS", "RETUNE", "Baseline", "baselines", "design_plant",
           "parse_baselines", "parse_names", "share_of_limit", "without_stroke"]

BASELINES = ("rigid", "ks", "ks_cb", "tmd_retune", "isd", "isd_series", "tmdi", "skyhook", "lq", "lq_mass")
"""Names of the fair baselines, in report order."""

RETUNE = {"ks": ("ks",), "ks_cb": ("ks", "cb")}
"""Suspension parameters retuned by each passive-retune baseline."""

BASELINE_DESCRIPTIONS = {
    "rigid": "passive car with the TMD mass added rigidly to the body (M_b + m_TMD, no TMD)",
    "ks": "passive car (no TMD), ks retuned alone for the same objective under the same constraints",
    "ks_cb": "passive car (no TMD), ks and cb retuned alone for the same objective under the same constraints",
    "tmd_retune": "TMD with ks and cb retuned together (k_tmd, c_tmd, ks, cb tuned)",
    **DEVICE_DESCRIPTIONS,
    "lq": "LQ limit: full-state-feedback active suspension (actuator between body and wheel), LQ weights tuned",
    "lq_mass": "LQ limit on the car with the TMD mass added rigidly to the body (M_b + m_TMD), passive car's SWS/DTL bounds",
}
BASELINE_LABELS = {"rigid": "rigid mass", "ks": "Ks retuned", "ks_cb": "Ks,Cb retuned", "tmd_retune": "TMD+retune",
                   **DEVICE_LABELS, "lq": "LQ limit", "lq_mass": "LQ, +m_TMD"}


class Baseline(NamedTuple):
    """One fair baseline.

    Attributes:
        name: one of :data:`BASELINES`. label: short column title. description: one sentence.
        design: the baseline :class:`~tmdopt.tuning.optimize.Design` (metrics on the same input).
        feasible: meets the TMD problem's absolute constraints (1e-6 relative).
        margin: ``{str(constraint): metric / bound - 1}``.
        result: the :class:`~tmdopt.tuning.optimize.OptimizeResult` of a retune (None for ``rigid``), the
            :class:`~tmdopt.tuning.plants.PlantResult` of a device, or the :class:`~tmdopt.devices.lq.LQResult`.
        params: the tuned values (SI; for ``lq`` the weights ``q_sws``, ``q_dtl``), ``{}`` for ``rigid``.
        plant, plant_params: the :class:`~tmdopt.models.plant.Plant` and full parameter pytree of the
            design (for :func:`tmdopt.models.plant.road_transmissibility` and plots).
    """

    name: str
    label: str
    description: str
    design: Design
    feasible: bool
    margin: dict
    result: object = None
    params: dict = {}
    plant: object = None
    plant_params: dict = {}


def parse_baselines(text) -> tuple:
    """``"rigid,ks"``, ``"all"``, ``"none"`` or a sequence -> names in :data:`BASELINES` order."""
    return parse_names(text, BASELINES)


def parse_names(text, names: tuple, what: str = "baselines") -> tuple:
    """``"a,b"``, ``"all"``, ``"none"`` or a sequence -> the named entries of ``names``, in ``names`` order.

    Raises:
        ValueError: naming ``what``, for a name not in ``names`` or a value that is not text / a sequence of text.
    """
    if not isinstance(text, (str, list, tuple)) or any(not isinstance(p, str) for p in ([] if isinstance(text, str) else text)):
        raise ValueError(f"{what} must be a comma string or a sequence of names among {', '.join(names)}, got {text!r}")
    parts = [p.strip().lower() for p in (text.split(",") if isinstance(text, str) else text) if p.strip()]
    if parts == ["none"]:
        return ()
    if parts == ["all"]:
        return tuple(names)
    for p in parts:
        if p not in names:
            raise ValueError(f"{what} must be among {', '.join(names)} (or 'all' / 'none'), got {p!r}")
    return tuple(b for b in names if b in parts)


def share_of_limit(passive: float, value: float, limit: float) -> float:
    """Share of the limit's improvement, ``(passive − value) / (passive − limit)`` (1 = as good as the
    limit, 0 = passive, negative = worse than passive); NaN if the limit does not improve.

    Raises:
        ValueError: an argument that is not one real number, or negative (an RMS value is >= 0;
            inf / NaN, an unstable or missing result, give NaN).
    """
    for name, v in (("passive", passive), ("value", value), ("limit", limit)):
        a = checks.real(name, v)
        if a is None or a.ndim != 0 or a < 0:
            raise ValueError(f"{name} must be one RMS value >= 0 (or inf / NaN), got {v!r}"[:300])
    gain = float(passive) - float(limit)
    if not (math.isfinite(gain) and gain > 0 and math.isfinite(float(value))):
        return math.nan
    return (float(passive) - float(value)) / gain


def without_stroke(objective) -> dict:
    """The objective weights without the TMD stroke (a passive car has none); acc if nothing is left."""
    w = {k: float(v) for k, v in zip(METRICS, parse_objective(objective)) if v > 0 and k != "stroke"}
    return w or {"acc": 1.0}


def baselines(mu: float = 0.2, car=None, road=None, *, which=BASELINES, objective="acc",
              constraints=PASSIVE_CONSTRAINTS, starts: int = 16, seed: int = 0,
              result: OptimizeResult | None = None, retuned: dict | None = None) -> dict:
    """The fair baselines of a TMD of mass ratio ``mu`` under the TMD problem's constraints.

    Args:
        mu: TMD mass ratio (> 0). car, road: as :func:`tmdopt.optimize` (defaults: the paper's car,
            ISO 8608 class C at 20 m/s).
        which: baseline names (:func:`parse_baselines` accepts text).
        objective, constraints: the TMD problem's (the stroke is dropped for the passive retunes).
        starts, seed: multi-starts of each retune.
        result: the TMD's :class:`~tmdopt.tuning.optimize.OptimizeResult` if already solved (its rigid-mass
            companion and absolute constraint bounds are reused); otherwise it is solved here.
        retuned: ``{name: OptimizeResult}`` retunes already solved (reused, not recomputed).

    Returns:
        ``{name: Baseline}`` in :data:`BASELINES` order.

    Raises:
        ValueError: naming the bad argument.
    """
    which = parse_baselines(which)
    constraints = parse_constraints(constraints)
    if result is None:
        result = optimize(mu, car, road, objective=objective, constraints=constraints, starts=starts, seed=seed)
    car = result.passive.car
    passive_cons = tuple(c for c in constraints if c.metric != "stroke")
    out = {}
    for name in which:
        if name == "rigid":
            if result.rigid_mass is None:
                continue
            design, r, params = result.rigid_mass, None, {}
        elif name in RETUNE or name == "tmd_retune":
            r = (retuned or {}).get(name)
            if r is None and name == "tmd_retune":
                r = optimize(mu, car, road, tune=("k_tmd", "c_tmd", "ks", "cb"), objective=objective,
                             constraints=constraints, starts=starts, seed=seed)
            elif r is None:
                r = optimize(0.0, car, road, tune=RETUNE[name], objective=without_stroke(objective),
                             constraints=passive_cons, starts=starts, seed=seed)
            design, params = r.design, dict(r.params)
        elif name in DEVICES:
            cons = constraints if name == "tmdi" else passive_cons
            obj = objective if name == "tmdi" else without_stroke(objective)
            r = tune_device(name, car, road, mu=mu, objective=obj, constraints=cons, starts=starts, seed=seed)
            design, params = _device_design(name, car, r), dict(r.params)
        else:  # lq, lq_mass
            if not _lq_applies(road, objective):
                continue
            c, cons = car, passive_cons
            if name == "lq_mass":
                c = car._replace(mb=float(car.mb) * (1.0 + float(mu)))
                cons = tuple(Constraint(k.metric, bound) for k, bound in result.constraints if k.metric != "stroke")
            r = lq_limit(c, road, constraints=cons, starts=min(starts, 8), seed=seed)
            design, params = Design(c, None, dict(r.metrics, stroke=0.0)), dict(r.weights)
        ok, g = feasible_against(design, result.constraints)
        if name in DEVICES:
            plant, pp = device_plant(name), dict(r.full_params)
        elif name in ("lq", "lq_mass"):
            plant, pp = lq_plant(), dict(r.result.full_params)
        else:
            plant, pp = design_plant(design)
        out[name] = Baseline(name, BASELINE_LABELS[name], BASELINE_DESCRIPTIONS[name], design, ok, g, r, params, plant, pp)
    return out


def design_plant(design: Design) -> tuple:
    """``(Plant, params)`` of a quarter-car :class:`~tmdopt.tuning.optimize.Design` (passive or + TMD)."""
    checks.instance("design", design, Design)
    return quarter_car_plant(design.tmd is not None), {k: float(v) for k, v in quarter_car_params(design.car, design.tmd).items()}


def _lq_applies(road, objective) -> bool:
    """The LQ limit is computed for raw body acceleration on a white-road-velocity RoadPSD only."""
    w = {k: v for k, v in zip(METRICS, parse_objective(objective)) if v > 0}
    return (road is None or excitation_of(road) == "random") and set(w) == {"acc"}


def _device_design(name: str, car, r) -> Design:
    p = r.full_params
    c = car._replace(ks=p["ks"], cb=p["cb"])
    tmd = TMD(p["m_tmd"], p["k_tmd"], p["c_tmd"]) if name == "tmdi" else None
    m = dict(r.metrics)
    m.setdefault("stroke", 0.0)
    return Design(c, tmd, m)
