"""Fair baselines, for every family: what the TMD is worth against doing something else with the same constraints.

:func:`baselines` holds a tuned TMD (:func:`tmdopt.optimize`) against, in this order
(:func:`baseline_names` of a family; each family says which it has):

* ``rigid``: the same mass bolted rigidly to the body (no TMD), where the family evaluates that
  companion in the TMD's own compiled solve (the quarter car) — free;
* the family's passive retunes (:attr:`~tmdopt.models.families.Family.retunes`; the quarter car's
  ``ks`` and ``ks_cb``, the half car's ``retune`` of the four suspension values): no device, the
  suspension retuned for the same objective under the same constraints (:func:`tmdopt.optimize`,
  ``mu = 0``);
* ``tmd_retune``: the TMD and every variable of the family tuned together;
* the family's devices (:attr:`~tmdopt.models.families.Family.devices`: ``isd``, ``isd_series``,
  ``tmdi``, ``skyhook``), each tuned for the same objective under the same constraints
  (:func:`tmdopt.devices.catalog.tune_device`); a device that starts from a retune
  (:attr:`~tmdopt.models.devices.Device.start_from`) in the same call contains its optimum;
* ``lq``: the family's LQ limit (:func:`tmdopt.devices.lq.lq_limit`), the best full-state-feedback
  active suspension with the constraints no worse than passive — the yardstick of
  :func:`share_of_limit` (random road of waviness 2, the family's LQ objective only);
* ``lq_mass``: the same LQ limit on the car carrying the TMD's mass rigidly on the body
  (``mb (1 + mu)``) under the passive car's absolute bounds: the yardstick for devices that add mass
  (a TMD with a retuned suspension can beat ``lq``, which keeps the car's masses).

The ideal skyhook pushes against the inertial reference, which no suspension between body and wheel
can: it may beat the LQ limit (share > 100 %); its realisable form is the clipped semi-active damper
(:func:`tmdopt.models.nonlinear.simulate_semi_active`).

Each baseline is judged by one feasibility rule (:func:`tmdopt.tuning.optimize.feasible_against`,
metric within 1e-6 relative of its bound, over the constraints on metrics the design has). The
optimize command (``--baselines``) and ``python -m tmdopt.reproduce`` both use this function.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tmdopt.core import checks
from tmdopt.core.progress import steps
from tmdopt.devices.catalog import tune_device
from tmdopt.devices.lq import lq_limit, state_feedback
from tmdopt.models.families import family_of
from tmdopt.models.plant import excitation_of
from tmdopt.roads.psd import RoadPSD
from tmdopt.tuning.optimize import Design, OptimizeResult, feasible_against, optimize, plant_of
from tmdopt.tuning.spec import Constraint, parse_constraints, parse_objective

__all__ = ["Baseline", "baseline_labels", "check_baseline_road", "baseline_names", "baselines", "parse_baselines", "parse_names",
           "share_of_limit", "without_stroke"]

_LABELS = {"rigid": "rigid mass", "tmd_retune": "TMD+retune", "lq": "LQ limit", "lq_mass": "LQ, +m_TMD"}


def baseline_names(car) -> tuple:
    """The baselines ``car``'s family has (a car, a family or its name), in report order."""
    fam = family_of(car)
    rigid = ("rigid",) if "rigid_mass" in fam.companions(fam.example(), 1.0) else ()
    active = ("lq", "lq_mass") if fam.active is not None else ()
    return rigid + tuple(fam.retunes) + ("tmd_retune",) + tuple(fam.devices) + active


def baseline_labels(car) -> dict:
    """``{name: (label, description)}`` of ``car``'s family's baselines."""
    fam = family_of(car)
    out = {"rigid": (_LABELS["rigid"], "passive car with the TMD mass added rigidly to the body (M_b + m_TMD, no TMD)")}
    out.update({k: (r.label, r.description) for k, r in fam.retunes.items()})
    out["tmd_retune"] = (_LABELS["tmd_retune"], f"TMD with every variable tuned together ({', '.join(fam.variables)})")
    out.update({k: (d.label, d.description) for k, d in fam.devices.items()})
    if fam.active is not None:
        out["lq"] = (_LABELS["lq"], fam.active.description)
        out["lq_mass"] = (_LABELS["lq_mass"], "LQ limit on the car with the TMD mass added rigidly to the body "
                          "(mb + m_TMD), the passive car's absolute bounds")
    return {k: out[k] for k in baseline_names(fam)}


class Baseline(NamedTuple):
    """One fair baseline, of any family.

    Attributes:
        name: one of the family's :func:`baseline_names`. label: short column title. description: one sentence.
        design: the baseline :class:`~tmdopt.tuning.optimize.Design` (metrics on the same input).
        feasible: meets the TMD problem's absolute constraints (1e-6 relative).
        margin: ``{str(constraint): metric / bound - 1}``.
        result: the :class:`~tmdopt.tuning.optimize.OptimizeResult` of its tuning (None for ``rigid``).
        params: the tuned values (SI; for ``lq`` and ``lq_mass`` the weights), ``{}`` for ``rigid``.
        plant, plant_params: the :class:`~tmdopt.models.plant.Plant` and full parameter pytree of the
            design (for :func:`tmdopt.models.plant.road_transmissibility` and plots).
        share: share of the LQ limit's improvement of the LQ objective (:func:`share_of_limit`; NaN
            without the ``lq`` row).
        gain: the LQ rows' state-feedback gain K (``(actuators, states)``, N per state unit), else None.
    """

    name: str
    label: str
    description: str
    design: Design
    feasible: bool
    margin: dict
    result: OptimizeResult | None = None
    params: dict = {}
    plant: object = None
    plant_params: dict = {}
    share: float = math.nan
    gain: np.ndarray | None = None

    @property
    def metrics(self) -> dict:
        """The design's RMS metrics, ``{name: value}`` (SI)."""
        return self.design.metrics


def parse_baselines(text, car=None) -> tuple:
    """``"rigid,ks"``, ``"all"``, ``"none"`` or a sequence -> names of ``car``'s family (default the quarter
    car) in report order."""
    fam = family_of(car)
    return parse_names(text, baseline_names(fam))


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


def without_stroke(objective, car=None) -> dict:
    """The objective weights without the TMD stroke (a passive car has none); the family's default
    objective (``car``'s, default the quarter car's) if nothing is left."""
    fam = family_of(car)
    w = {k: float(v) for k, v in zip(fam.metrics, parse_objective(objective, fam.metrics)) if v > 0 and k != "stroke"}
    return w or {fam.default_objective: 1.0}


def _lq_applies(fam, road, objective) -> bool:
    """The LQ limit is computed for the family's LQ objective alone on a random road."""
    w = {k for k, v in zip(fam.metrics, parse_objective(objective, fam.metrics)) if v > 0}
    return (road is None or excitation_of(road) == "random") and w == {fam.active.objective}


def check_baseline_road(car, road) -> None:
    """Refuse a road the baselines of ``car``'s family cannot use: a car with a wheelbase needs a waviness-2
    RoadPSD (the exact delayed H2 of every device).

    Raises:
        ValueError: naming the road.
    """
    fam = family_of(car)
    if road is not None and fam.plant(0).wheelbase and (
            not isinstance(road, RoadPSD) or float(np.asarray(road.waviness)) != 2.0):
        raise ValueError(f"road must be a waviness-2 RoadPSD for the {fam.name} baselines, got {road!r}"[:300])


def baselines(mu: float | None = None, car=None, road=None, *, which="all", objective=None, constraints="passive",
              starts: int = 16, seed: int = 0, result: OptimizeResult | None = None,
              retuned: dict | None = None) -> dict:
    """The fair baselines of a TMD of mass ratio ``mu`` on ``car`` (any family) under the TMD problem's constraints.

    Args:
        mu: TMD mass ratio (> 0; default the result's TMD's, else the family's). car, road: as :func:`tmdopt.optimize`
            (defaults: the paper's quarter car, ISO 8608 class C at 20 m/s).
        which: baseline names (:func:`parse_baselines` accepts text; default all the family's).
        objective, constraints: the TMD problem's (default the family's; the stroke is dropped for
            the designs without a TMD).
        starts, seed: multi-starts of each tuning (the LQ rows at most 8).
        result: the TMD's :class:`~tmdopt.tuning.optimize.OptimizeResult` if already solved (its companions
            and absolute constraint bounds are reused); otherwise it is solved here.
        retuned: ``{name: OptimizeResult}`` retunes already solved (reused, not recomputed).

    Returns:
        ``{name: Baseline}`` in the family's order; each row's ``share`` filled in when ``lq`` is among them.

    Raises:
        ValueError: naming the bad argument.
    """
    fam = family_of(car if car is not None else (result.design.car if isinstance(result, OptimizeResult) else None))
    car = fam.example() if car is None else car
    checks.instance("car", car, fam.car_type)
    if result is not None and not isinstance(result, OptimizeResult):
        raise ValueError(f"result must be an OptimizeResult (from tmdopt.optimize), got {type(result).__name__}")
    if result is not None and result.design.tmd is not None:  # the result's TMD mass sets mu
        got = float(result.design.tmd.m) / fam.device_mass(1.0, result.passive.car)
        if mu is not None and not math.isclose(float(mu), got, rel_tol=1e-9):
            raise ValueError(f"mu={mu!r} contradicts the result's TMD ({result.design.tmd.m:g} kg: mu = {got:.6g}); "
                             "leave mu out or give the result's")
        mu = got
    mu = fam.default_mu if mu is None else mu
    checks.positive("mu", mu, scalar=True)
    which = parse_baselines(which, fam)
    checks.integer("starts", starts, 1)
    check_baseline_road(fam, road)
    objective = fam.default_objective if objective is None else objective
    parse_objective(objective, fam.metrics)
    constraints = tuple(Constraint(m) for m in fam.constraints) if constraints == "passive" else \
        parse_constraints(constraints, fam.metrics)
    if result is None:
        result = optimize(mu, car, road, objective=objective, constraints=constraints, starts=starts, seed=seed)
    car = result.passive.car
    cons = tuple(c for c, _ in result.constraints)
    passive_cons = tuple(c for c in cons if c.metric != "stroke")
    passive_obj = without_stroke(objective, fam)
    labels = baseline_labels(fam)
    out = {}
    which = tuple(n for n in which if (n != "rigid" or result.rigid_mass is not None)
                  and (n not in ("lq", "lq_mass") or _lq_applies(fam, road, objective)))  # the rows that apply
    with steps(len(which), "baselines") as step:
        for name in which:
            step(labels[name][0])
            out[name] = _one_baseline(name, fam, car, road, mu, result, retuned, out, labels, objective, cons,
                                      passive_obj, passive_cons, starts, seed)
    if "lq" in out:
        key = fam.active.objective
        p, lim = result.passive.metrics[key], out["lq"].metrics[key]
        out = {k: b._replace(share=share_of_limit(p, b.metrics[key], lim)) for k, b in out.items()}
    return out


def _one_baseline(name, fam, car, road, mu, result, retuned, done, labels, objective, cons, passive_obj, passive_cons,
                  starts, seed) -> Baseline:
    """The :class:`Baseline` of one row that applies; ``done``: the rows before it."""
    gain = None
    if name == "rigid":
        design, r = result.rigid_mass, None
    elif name in fam.retunes:
        r = (retuned or {}).get(name)
        if r is None:
            r = optimize(0.0, car, road, tune=fam.retunes[name].tune, objective=passive_obj,
                         constraints=passive_cons, starts=starts, seed=seed)
        design = r.design
    elif name == "tmd_retune":
        r = (retuned or {}).get(name)
        if r is None:
            r = optimize(mu, car, road, tune=fam.variables, objective=objective, constraints=cons, starts=starts,
                         seed=seed)
        design = r.design
    elif name in fam.devices:
        dev = fam.devices[name]
        start = done.get(dev.start_from) if dev.start_from else None
        r = tune_device(name, car, road, mu=mu, tmd=result.design.tmd if dev.with_tmd else None,
                        objective=objective if dev.with_tmd else passive_obj,
                        constraints=cons if dev.with_tmd else passive_cons, starts=starts, seed=seed,
                        retune=None if start is None else start.result)
        design = r.design
    else:  # lq, lq_mass
        c, cs = car, passive_cons + tuple(Constraint(m) for m in fam.active.body_constraints)
        if name == "lq_mass":
            c = car._replace(mb=float(car.mb) * (1.0 + float(mu)))
            cs = tuple(Constraint(k.metric, b) for k, b in result.constraints if k.metric != "stroke") + tuple(
                Constraint(m, result.passive.metrics[m]) for m in fam.active.body_constraints)
        r = lq_limit(c, road, constraints=cs, starts=min(starts, 8), seed=seed)
        design, gain = r.design, state_feedback(r)
    ok, g = feasible_against(design, tuple((k, b) for k, b in result.constraints if k.metric in design.metrics))
    if r is None:
        plant, pp = plant_of(design)
    else:
        plant, pp = r.plant, dict(r.full_params)
    return Baseline(name, labels[name][0], labels[name][1], design, ok, g, r, {} if r is None else dict(r.params),
                    plant, pp, gain=gain)
