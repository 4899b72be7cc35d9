"""What a vehicle family says about its other devices: each one's model and tuned values, and its active
suspension (the LQ limit). The baselines above (:mod:`tmdopt.devices`) are written once for every family
from these descriptions (:attr:`tmdopt.models.families.Family.devices`, ``.retunes``, ``.active``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable, Mapping

import jax.numpy as jnp

from tmdopt.core import checks
from tmdopt.systems.builder import StateSpace

__all__ = ["AXLES", "B_MIN", "DEVICE_LABELS", "DEVICE_NAMES", "Active", "Device", "Retune", "axle_bounds_of", "axle_device_bounds",
           "axle_device_defaults", "axle_device_tune", "RETUNE_LABEL", "checked_lq_reference", "checked_lq_weights", "device_table",
           "with_values", "without_states"]

B_MIN = 1e-6
"""Lower bound of every inertance, kg (1 mg: the device switched off, to 2.5e-8 of the wheel mass)."""

DEVICE_NAMES = ("isd", "isd_series", "tmdi", "skyhook")
"""The passive devices every family has, in report order."""

DEVICE_LABELS = {"isd": "ISD", "isd_series": "ISD series", "tmdi": "TMDI", "skyhook": "skyhook"}
"""Short column titles of the devices."""

RETUNE_LABEL = "susp. retune"
"""Column title of a family's passive suspension retune."""

AXLES = ("front", "rear")
"""The axles of a family whose device values are per axle (the half car's and the full car's)."""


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


def device_table(tune: Mapping, descriptions: Mapping, plant: Callable, params: Callable, bounds: Callable) -> dict:
    """``{name: Device}`` of a family's :data:`DEVICE_NAMES`: ``plant(name)``, ``params(name, car, tmd)`` and
    ``bounds(name, car, m_tmd)`` are the family's; ``tmdi`` carries the TMD, the others start from its ``retune``."""
    return {name: Device(name, DEVICE_LABELS[name], descriptions[name], tune[name],
                         plant=functools.partial(plant, name),
                         params=lambda car, tmd, name=name: params(name, car, tmd),
                         bounds=lambda car, m_tmd, name=name: bounds(name, car, m_tmd),
                         with_tmd=name == "tmdi", start_from=None if name == "tmdi" else "retune")
            for name in DEVICE_NAMES}


def axle_device_tune(suspension: tuple) -> dict:
    """Tuned names of each device of a family with values per axle (:data:`AXLES`): the suspension values
    ``suspension`` and the device's own (``b_isd_<axle>``; ``b_ser_<axle>``, ``c_ser_<axle>``; ``c_sky_<axle>``); the
    TMDI tunes ``k_tmd, c_tmd, b_tmdi``."""
    per = {"isd": ("b_isd",), "isd_series": ("b_ser", "c_ser"), "skyhook": ("c_sky",)}
    out = {k: tuple(suspension) + tuple(f"{v}_{ax}" for v in vs for ax in AXLES) for k, vs in per.items()}
    out["tmdi"] = ("k_tmd", "c_tmd", "b_tmdi")
    return {k: out[k] for k in DEVICE_NAMES}


def axle_device_defaults(name: str, car) -> dict:
    """The default values of device ``name``'s own parameters on a car with per-axle ``cb_<axle>``: 10 kg per
    inerter, the series and skyhook dampers the axle's C_b (N·s/m)."""
    if name == "isd":
        return {f"b_isd_{ax}": 10.0 for ax in AXLES}
    if name == "isd_series":
        return {**{f"b_ser_{ax}": 10.0 for ax in AXLES}, **{f"c_ser_{ax}": float(getattr(car, f"cb_{ax}")) for ax in AXLES}}
    if name == "tmdi":
        return {"b_tmdi": 10.0}
    if name == "skyhook":
        return {f"c_sky_{ax}": float(getattr(car, f"cb_{ax}")) for ax in AXLES}
    return {}


def axle_device_bounds(car, corner_share: float) -> dict:
    """Bounds of the per-axle devices' own parameters: inertances [:data:`B_MIN`, 5 mb] kg (the series
    inerters [0.1, 5 mb] kg), skyhook and series dampers [1e-3, 20] × the critical damping
    2 sqrt(K_s · mb · corner_share) of the body share each device carries (½ on a half car, ¼ on a full car)."""
    mb = float(car.mb)
    d = {"b_tmdi": (B_MIN, 5.0 * mb)}
    for ax in AXLES:
        c_crit = 2.0 * math.sqrt(float(getattr(car, f"ks_{ax}")) * mb * corner_share)
        d[f"c_sky_{ax}"] = d[f"c_ser_{ax}"] = (1e-3 * c_crit, 20.0 * c_crit)
        d[f"b_isd_{ax}"], d[f"b_ser_{ax}"] = (B_MIN, 5.0 * mb), (0.1, 5.0 * mb)
    return d


def axle_bounds_of(tune: tuple, default_bounds, suspension: tuple, car, m_tmd, corner_share: float) -> dict:
    """``{name: (lo, hi)}`` of the names ``tune`` of a per-axle device: the suspension values and ``k_tmd``,
    ``c_tmd`` from the family's ``default_bounds(car, m_tmd)`` (``m_tmd`` kg, default 10 % of mb), the device's
    own from :func:`axle_device_bounds`.

    Raises:
        ValueError: ``m_tmd`` not positive.
    """
    m_tmd = 0.1 * float(car.mb) if m_tmd is None else m_tmd
    checks.positive("m_tmd", m_tmd, scalar=True)
    d = {k: v for k, v in default_bounds(car, float(m_tmd)).items() if k in tuple(suspension) + ("k_tmd", "c_tmd")}
    d.update(axle_device_bounds(car, corner_share))
    return {v: d[v] for v in tune}


def without_states(ss: StateSpace, drop) -> StateSpace:
    """``ss`` without the states ``drop`` (indices): e.g. a massless joint's displacement, a pure integrator no
    other state and no output sees (every output is then exactly as it was)."""
    keep = jnp.asarray([i for i in range(ss.A.shape[0]) if i not in set(drop)])
    A, B, C, D = ss
    return StateSpace(A[keep][:, keep], B[keep], C[:, keep], D)


def checked_lq_reference(reference, keys: tuple) -> dict:
    """``{key: float}`` of the passive RMS values ``reference`` that normalise an LQ problem's weights.

    Raises:
        ValueError: ``reference`` is not a dict with every key, or a value is not positive.
    """
    if not isinstance(reference, dict) or not set(keys) <= set(reference):
        raise ValueError(f"reference must be a dict with the RMS values {', '.join(keys)}, got {reference!r}"[:300])
    for k in keys:
        checks.positive(f"reference['{k}']", reference[k], scalar=True)
    return {k: float(reference[k]) for k in keys}


def checked_lq_weights(weights: Mapping, variables: tuple) -> None:
    """Refuse an LQ weight that is not among ``variables`` or not positive (ValueError naming it)."""
    for k, v in weights.items():
        if k not in variables:
            raise ValueError(f"weights must be among {', '.join(variables)}, got {k!r}")
        checks.positive(k, v, scalar=True)
