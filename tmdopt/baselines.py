"""Fair baselines: what the TMD is worth against doing something else with the same constraints.

:func:`baselines` holds a tuned TMD against

* ``rigid``: the same mass bolted rigidly to the body (``M_b + m_TMD``, no TMD) — free, it is
  evaluated in the TMD's own compiled solve;
* ``ks``: the passive car with ``K_s`` retuned alone for the same objective under the same
  constraints;
* ``ks_cb``: ``K_s`` and ``C_b`` retuned together.

Each baseline is judged by one feasibility rule (:func:`tmdopt.optimize.feasible_against`,
metric within 1e-6 relative of its bound). The optimize CLI (``--baselines``) and
``python -m tmdopt.reproduce`` both use this function.
"""

from __future__ import annotations

from typing import NamedTuple

from tmdopt.optimize import Design, OptimizeResult, feasible_against, optimize
from tmdopt.problem import PASSIVE_CONSTRAINTS, parse_constraints, parse_objective, METRICS

__all__ = ["BASELINES", "BASELINE_DESCRIPTIONS", "BASELINE_LABELS", "RETUNE", "Baseline", "baselines", "parse_baselines", "without_stroke"]

BASELINES = ("rigid", "ks", "ks_cb")
"""Names of the fair baselines, in report order."""

RETUNE = {"ks": ("ks",), "ks_cb": ("ks", "cb")}
"""Suspension parameters retuned by each passive-retune baseline."""

BASELINE_DESCRIPTIONS = {
    "rigid": "passive car with the TMD mass added rigidly to the body (M_b + m_TMD, no TMD)",
    "ks": "passive car (no TMD), ks retuned alone for the same objective under the same constraints",
    "ks_cb": "passive car (no TMD), ks and cb retuned alone for the same objective under the same constraints",
}
BASELINE_LABELS = {"rigid": "rigid mass", "ks": "Ks retuned", "ks_cb": "Ks,Cb retuned"}


class Baseline(NamedTuple):
    """One fair baseline.

    Attributes:
        name: one of :data:`BASELINES`. label: short column title. description: one sentence.
        design: the baseline :class:`~tmdopt.optimize.Design` (metrics on the same input).
        feasible: meets the TMD problem's absolute constraints (1e-6 relative).
        margin: ``{str(constraint): metric / bound - 1}``.
        result: the :class:`~tmdopt.optimize.OptimizeResult` of a retune (None for ``rigid``).
    """

    name: str
    label: str
    description: str
    design: Design
    feasible: bool
    margin: dict
    result: OptimizeResult | None = None


def parse_baselines(text) -> tuple:
    """``"rigid,ks"``, ``"all"``, ``"none"`` or a sequence -> names in :data:`BASELINES` order."""
    if not isinstance(text, (str, list, tuple)) or any(not isinstance(p, str) for p in ([] if isinstance(text, str) else text)):
        raise ValueError(f"baselines must be a comma string or a sequence of names among {', '.join(BASELINES)}, got {text!r}")
    parts = [p.strip().lower() for p in (text.split(",") if isinstance(text, str) else text) if p.strip()]
    if parts == ["none"]:
        return ()
    if parts == ["all"]:
        return BASELINES
    for p in parts:
        if p not in BASELINES:
            raise ValueError(f"baselines must be among {', '.join(BASELINES)} (or 'all' / 'none'), got {p!r}")
    return tuple(b for b in BASELINES if b in parts)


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
        result: the TMD's :class:`~tmdopt.optimize.OptimizeResult` if already solved (its rigid-mass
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
            design, r = result.rigid_mass, None
        else:
            r = (retuned or {}).get(name)
            if r is None:
                r = optimize(0.0, car, road, tune=RETUNE[name], objective=without_stroke(objective),
                             constraints=passive_cons, starts=starts, seed=seed)
            design = r.design
        ok, g = feasible_against(design, result.constraints)
        out[name] = Baseline(name, BASELINE_LABELS[name], BASELINE_DESCRIPTIONS[name], design, ok, g, r)
    return out
