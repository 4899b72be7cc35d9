"""Tune any family's other devices (inerters, the TMD-inerter, the skyhook damper) as baselines.

Each family describes its devices once (:attr:`tmdopt.models.families.Family.devices`, a
:class:`~tmdopt.models.devices.Device` each: its builder model, tuned names, defaults and bounds;
:mod:`tmdopt.models.quarter_car_devices`, :mod:`tmdopt.models.half_car_devices`). :func:`tune_device` tunes
any of them by :func:`tmdopt.tuning.optimize.tune_plant` — the same constrained problem, solver and
passive reference as the TMD (:func:`tmdopt.optimize`) — and returns the one
:class:`~tmdopt.tuning.optimize.OptimizeResult`.
"""

from __future__ import annotations

from typing import Mapping

from tmdopt.core import checks
from tmdopt.models.devices import with_values
from tmdopt.models.families import family_of
from tmdopt.tuning.optimize import OptimizeResult, tune_plant
from tmdopt.tuning.solver import SolverOptions
from tmdopt.tuning.starts import box_start_points

__all__ = ["device_names", "device_of", "tune_device"]


def device_names(car) -> tuple:
    """The device names of ``car``'s family (a car or a family, :func:`tmdopt.models.families.family_of`)."""
    return tuple(family_of(car).devices)


def device_of(name: str, car):
    """The :class:`~tmdopt.models.devices.Device` ``name`` of ``car``'s family.

    Raises:
        ValueError: ``name`` is not one of the family's devices.
    """
    fam = family_of(car)
    if not isinstance(name, str) or name not in fam.devices:
        raise ValueError(f"name (the device) must be one of {', '.join(fam.devices) or 'none'} for the {fam.name}, "
                         f"got {name!r}")
    return fam.devices[name]


def tune_device(name: str, car=None, road=None, *, mu: float | None = None, tmd=None, objective=None,
                constraints="passive", starts: int = 16, seed: int = 0, bounds: Mapping | None = None,
                retune: OptimizeResult | None = None, options: SolverOptions | None = None,
                **values) -> OptimizeResult:
    """Tune device ``name`` of ``car``'s family for ``objective`` under ``constraints`` against the passive car.

    Args:
        name: one of the family's devices (:func:`device_names`). car: any family's car (default the
            paper's quarter car). road: as :func:`tmdopt.optimize`.
        mu: the TMD's mass ratio for a device that carries one (default the family's); tmd: that TMD
            (default the family's formula for ``mu``): its values start the tuning.
        objective, constraints: as :func:`tmdopt.optimize` (default the family's).
        starts, seed: multi-start points in the box (row 0 the device's defaults, or, with ``retune``
            for a device that starts from it, the retune's optimum with the device switched off).
        bounds: overrides of the device's default bounds. retune: a solved retune of the family
            (:attr:`~tmdopt.models.devices.Device.start_from`). options: solver options (default the family's).
        values: fixed parameter values (the device's parameter names).

    Returns:
        :class:`~tmdopt.tuning.optimize.OptimizeResult` (``params``: the tuned values).

    Raises:
        ValueError: naming the bad argument.
    """
    fam = family_of(car)
    car = fam.example() if car is None else car
    checks.instance("car", car, fam.car_type)
    car.check()
    dev = device_of(name, car)
    mu = fam.default_mu if mu is None else mu
    checks.positive("mu", mu, scalar=True)
    if dev.with_tmd:
        tmd = fam.formula(float(mu), car) if tmd is None else tmd
        checks.instance("tmd", tmd, fam.tmd_type)
        tmd.check()
    elif tmd is not None:
        raise ValueError(f"tmd is only for a device that carries one, got tmd={tmd!r} for {name!r}"[:300])
    params = with_values(dev.params(car, tmd), values, name)
    bnd = dev.bounds(car, float(tmd.m) if tmd is not None else fam.device_mass(mu, car))
    if bounds is not None:
        checks.instance("bounds", bounds, Mapping)
        extra = [k for k in bounds if k not in dev.tune]
        if extra:
            raise ValueError(f"bounds: {extra[0]!r} is not tuned by {name!r} (tunes {', '.join(dev.tune)})")
        bnd.update(bounds)
    first = params
    if retune is not None and dev.start_from is not None:
        checks.instance("retune", retune, OptimizeResult)
        first = {**params, **{k: bnd[k][0] for k in dev.tune}, **retune.params}
    X0 = box_start_points(starts, dev.tune, bnd, seed, first)
    return tune_plant(dev.plant(), params, road, car=car, tmd=tmd, tune=dev.tune, bounds=bnd, objective=objective,
                      constraints=constraints, x0=X0, options=options)
