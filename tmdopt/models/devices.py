"""What a vehicle family says about its other devices: each one's model and tuned values, and its active
suspension (the LQ limit). The baselines above (:mod:`tmdopt.devices`) are written once for every family
from these descriptions (:attr:`tmdopt.models.families.Family.devices`, ``.retunes``, ``.active``).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Mapping

from tmdopt.core import checks

__all__ = ["B_MIN", "Active", "Device", "Retune", "with_values"]

B_MIN = 1e-6
"""Lower bound of every inertance, kg (1 mg: the device switched off, to 2.5e-8 of the wheel mass)."""


@dataclasses.dataclass(frozen=True)
class Device:
    """A passive device of a family, tuned as a baseline against the family's passive car.

    Attributes:
        name: key (e.g. ``"isd"``). label: short column title. description: one sentence.
        tune: the tuned names (positive values, log scale).
        plant: ``() -> Plant`` through the one builder (the family's passive metric vocabulary).
        params: ``(car, tmd) -> {name: value}``, the plant's whole parameter pytree with the device's
            defaults (``tmd``: the TMD a ``with_tmd`` device carries, else None), SI.
        bounds: ``(car, m_tmd) -> {name: (lo, hi)}`` for every tuned name, SI (``m_tmd``: the TMD's
            mass, kg, or the family's device mass of its default ratio).
        with_tmd: the device carries the family's TMD (its stroke is then a metric, and the objective
            and constraints keep it); it starts from the TMD the baselines are compared with.
        start_from: name of the family's retune (:class:`Retune`) whose optimum, with every device
            value on its lower bound (the device switched off), is start 0 when that retune is in the
            same call: the device's optimum then contains the retune's. None: start 0 is ``params``.
    """

    name: str
    label: str
    description: str
    tune: tuple
    plant: Callable
    params: Callable
    bounds: Callable
    with_tmd: bool = False
    start_from: str | None = None


@dataclasses.dataclass(frozen=True)
class Retune:
    """A passive car (no device) with some of the family's variables retuned: the fairest baseline.

    Attributes:
        name: key (e.g. ``"ks_cb"``). label: short column title. description: one sentence.
        tune: the family's variables retuned (tuned by :func:`tmdopt.optimize` with ``mu = 0``).
    """

    name: str
    label: str
    description: str
    tune: tuple


@dataclasses.dataclass(frozen=True)
class Active:
    """The family's ideal active suspension: actuators with full-state feedback ``u = −K x``, the
    gain from the Riccati equation for weights on passive-normalised outputs (the LQ limit).

    Attributes:
        plant: ``() -> Plant``, the actuated model closed by the LQ gain (its ``closed_loop``).
        variables: the tuned weights (dimensionless). bounds: ``{weight: (lo, hi)}``.
        params: ``(car, reference) -> {name: value}``, the closed loop's parameter pytree with the
            weights 1 and the passive RMS values ``reference`` (``{metric: value}``) that normalise them.
        objective: the metric the LQ rows minimise (weight 1).
        body_constraints: metrics the LQ rows also keep no worse than passive (beyond the tuning's).
        gain: ``(full_params) -> (m, n)`` the state-feedback gain K, N per state unit.
        description: one sentence (the ``lq`` row's).
    """

    plant: Callable
    variables: tuple
    bounds: Mapping
    params: Callable
    objective: str
    gain: Callable
    description: str
    body_constraints: tuple = ()


def with_values(params: dict, values: Mapping, name: str) -> dict:
    """``params`` with the entries of ``values`` set (each one real number, of a name ``params`` has).

    Raises:
        ValueError: naming device ``name`` and the parameter it has not, or the bad value.
    """
    out = dict(params)
    for k, v in values.items():
        if k not in out:
            raise ValueError(f"device {name!r} has no parameter {k!r} (has {', '.join(out)})")
        a = checks.real(k, v)
        if a is None or a.ndim != 0:
            raise ValueError(f"{k} must be one real number, got {v!r}"[:300])
        out[k] = float(a)
    return out
