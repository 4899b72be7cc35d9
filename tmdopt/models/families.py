"""The vehicle families, each described once: what a family supplies to every front end above it.

A :class:`Family` is a vehicle model's own part of a tuning: its car and device types and its
example car, its plant (through the one builder, :mod:`tmdopt.models.plant`), its metric vocabulary
and units, its tunable variables (canonical order; which of them are on a linear scale), their
default bounds and the rule for multi-start points, its passive reference, its closed-form start
(the paper's formula, on the heave-equivalent quarter car for a car with more than one axle), how
tuned values become a design, and how one design's metrics are computed on any road. Tuning,
baselines, reports and the commands take a family and never ask which one it is.

* :data:`QUARTER_CAR`: :class:`~tmdopt.models.quarter_car.QuarterCar` + :class:`~tmdopt.models.quarter_car.TMD`.
* :data:`HALF_CAR`: :class:`~tmdopt.models.half_car.HalfCar` + :class:`~tmdopt.models.half_car.HalfCarTMD`
  (pitch, the rear road delayed by the wheelbase, the TMD's position ``s_tmd`` tuned on a linear scale).
* :data:`FULL_CAR`: :class:`~tmdopt.models.full_car.FullCar` + :class:`~tmdopt.models.full_car.FullCarTMD`
  (pitch and roll, four corners, a two-track road with left/right coherence, the TMD's position
  ``(s_tmd, y_tmd)`` in the plane tuned on a linear scale).

:func:`family_of` finds the family of a car; :func:`register` adds one (a new family needs nothing
outside its own module and this call).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Mapping, Sequence

import numpy as np

from tmdopt.core import checks
from tmdopt.core.sequences import MAX_POINTS, halton
from tmdopt.models.devices import Active
from tmdopt.systems.builder import acc, rel
from tmdopt.models.full_car import (CORNERS, FULL_CAR_METRICS, FULL_CAR_UNITS, FullCar, FullCarTMD, footprint,
                                    full_car_default_bounds, full_car_metrics, full_car_params, full_car_plant)
from tmdopt.models.full_car import FULL_CAR_SUSPENSION
from tmdopt.models.full_car_devices import FULL_CAR_ACTIVE, FULL_CAR_DEVICES, FULL_CAR_RETUNES
from tmdopt.models.formulas import paper_tmd
from tmdopt.models.half_car_devices import HALF_CAR_ACTIVE, HALF_CAR_DEVICES, HALF_CAR_RETUNES
from tmdopt.models.half_car import (HALF_CAR_METRICS, HALF_CAR_UNITS, SUSPENSION, HalfCar, HalfCarTMD,
                                    half_car_default_bounds, half_car_metrics, heave_equivalent,
                                    half_car_params, half_car_plant)
from tmdopt.models.plant import METRICS, UNITS, Plant, metrics_of, quarter_car_plant
from tmdopt.models.quarter_car_devices import QUARTER_CAR_ACTIVE, QUARTER_CAR_DEVICES, QUARTER_CAR_RETUNES
from tmdopt.models.quarter_car import TMD, QuarterCar, invariant_points, quarter_car_default_bounds, quarter_car_params

__all__ = [
    "DEFAULT_FAMILY", "FAMILIES", "Family", "FULL_CAR", "FULL_CAR_VARIABLES", "full_car_start_points", "HALF_CAR", "HALF_CAR_VARIABLES", "QUARTER_CAR", "QUARTER_CAR_VARIABLES", "family_of",
    "half_car_default_bounds", "half_car_start_points", "heave_equivalent", "quarter_car_default_bounds",
    "quarter_car_start_points", "register",
]


@dataclasses.dataclass(frozen=True)
class Family:
    """What one vehicle family supplies to the tuning layer (SI units throughout).

    Attributes:
        name: the family's name (``--model``, JSON ``config.model``).
        car_type, tmd_type: its car and device (TMD) parameter types (NamedTuples).
        example: ``() -> car``, the default car.
        variables: tunable names in canonical order. linear: those on a linear scale (positions, m:
            may be negative; bounds required); the others are tuned in log space.
        default_tune: what is tuned by default.
        default_objective: the metric minimised by default.
        metrics: the metric vocabulary (RMS values; keys of every metrics dict of the family).
        units: SI unit of every metric and variable name.
        constraints: metrics constrained by default to be no worse than the passive car.
        passive_metrics: the metrics a passive (device-less) design reports.
        profile_omits: metrics a tuned design leaves out on a sampled profile, where the time domain
            does not simulate them (the others it lacks there are reported NaN: unavailable).
        solver: solver options of the family (``SolverOptions`` fields), e.g. a stiffer first penalty.
        default_mu: the device mass ratio of a tuning by default.
        needs_device: whether a tuning needs a device (``mu > 0``); else ``mu = 0`` tunes the suspension alone.
        default_starts: multi-start points of a tuning by default.
        plant: ``(n_devices) -> Plant``; ``plant(0)`` is the passive reference.
        params: ``(car, tmd | None) -> {name: value}``, the plant's parameter pytree.
        device_mass: ``(mu, car) -> kg``, the device mass of a mass ratio.
        formula: ``(mu, car) -> tmd``, the closed-form design (start 0 of the tuning).
        default_bounds: ``(car, m_tmd) -> {name: (lo, hi)}``.
        start_points: ``(n, car, m_tmd, tune, seed, bounds) -> (n, len(tune))`` starts, SI (row 0 the formula).
        apply: ``(car, tmd, {name: value}) -> (car, tmd)``, tuned values on a design.
        design_metrics: ``(car, tmd, road, *, speed, t_start, band, wk) -> {metric: value}`` of one design.
        companions: ``(car, m_tmd) -> {name: (car, params)}``, fair reference designs evaluated with the
            tuning (e.g. the device mass added rigidly to the body).
        formula_is_start: whether start 0 is exactly the formula design (its metrics are then read
            from the solve instead of computed again).
        devices: ``{name: Device}``, the family's other devices (:class:`~tmdopt.models.devices.Device`),
            in report order: the baselines of :mod:`tmdopt.devices`.
        retunes: ``{name: Retune}``, the passive car with some variables retuned (no device).
        active: the family's LQ limit (:class:`~tmdopt.models.devices.Active`), or None.
        labels: ``{name: (row label, scale, format spec[, short name])}`` of variables and metrics in
            tables (e.g. SWS in mm: scale 1e3); a name not there is shown as ``name (unit)``.
        plotted: ``((metric, title), ...)``, the panels of the transmissibility figure.
        plot_marks: ``(car) -> {metric: (f_Hz, |H|)}``, points marked on those panels (the quarter
            car's invariant points), or None.
        formula_text: the closed-form start in words (reports, JSON ``config.formula``).
        plan: ``(car) -> (outline, wheels, seat)`` of a body seen from above (``((x_lo, x_hi), (y_lo, y_hi))``,
            ``[(x, y), ...]``, ``(x, y)``, m; x forward, y left), or None: the top view with the TMD positions
            (``--plan-plot``) of a family whose device has a position in the plane.
        sensors: ``{channel: Output}``: what a measured log's channels are in the family's model (builder outputs of
            ``plant(0).model``, SI), for identification (:mod:`tmdopt.identification`); empty: not yet.
    """

    name: str
    car_type: type
    tmd_type: type
    example: Callable
    variables: tuple
    linear: tuple
    default_tune: tuple
    default_objective: str
    metrics: tuple
    units: Mapping
    constraints: tuple
    passive_metrics: tuple
    profile_omits: tuple
    solver: Mapping
    default_mu: float
    needs_device: bool
    default_starts: int
    plant: Callable[[int], Plant]
    params: Callable
    device_mass: Callable
    formula: Callable
    default_bounds: Callable
    start_points: Callable
    apply: Callable
    design_metrics: Callable
    companions: Callable
    formula_is_start: bool
    devices: Mapping = dataclasses.field(default_factory=dict)
    retunes: Mapping = dataclasses.field(default_factory=dict)
    active: Active | None = None
    labels: Mapping = dataclasses.field(default_factory=dict)
    plotted: tuple = ()
    plot_marks: Callable | None = None
    formula_text: str = ""
    plan: Callable | None = None
    sensors: Mapping = dataclasses.field(default_factory=dict)

    def label(self, name: str) -> tuple:
        """``(row label, scale, format spec, short name)`` of a variable or metric in tables (the
        family's :attr:`labels`, else ``name (unit)``, unscaled, 5 significant digits)."""
        unit = self.units.get(name, "")
        default = (f"{name} ({unit})" if unit else name, 1.0, ".5g", name)
        got = tuple(self.labels.get(name, ()))
        return got + default[len(got):]

    def __repr__(self) -> str:
        return f"Family({self.name!r})"


FAMILIES: dict = {}
"""Registered families by name."""


def register(family: Family) -> Family:
    """Add ``family`` to :data:`FAMILIES` (by its name; its car type must be new). Returns it."""
    checks.instance("family", family, Family)
    if family.name in FAMILIES and FAMILIES[family.name] != family:
        raise ValueError(f"family: the name {family.name!r} is already another family's")
    for other in FAMILIES.values():
        if other.car_type is family.car_type and other.name != family.name:
            raise ValueError(f"family {family.name!r}: car type {family.car_type.__name__} is already {other.name!r}'s")
    FAMILIES[family.name] = family
    return family


DEFAULT_FAMILY = "quarter_car"
"""The family of a call that names no car: the paper's quarter car."""


def family_of(car) -> Family:
    """The family of ``car`` (an instance of a registered family's car type), of a family name, or for
    ``None`` the default family (:data:`DEFAULT_FAMILY`, the paper's quarter car).

    Raises:
        ValueError: ``car`` is of no registered family.
    """
    if isinstance(car, Family):
        return car
    if car is None:
        car = DEFAULT_FAMILY
    if isinstance(car, str):
        if car not in FAMILIES:
            raise ValueError(f"model must be one of {', '.join(FAMILIES)}, got {car!r}")
        return FAMILIES[car]
    for f in FAMILIES.values():
        if isinstance(car, f.car_type):
            return f
    raise ValueError(f"car must be one of {', '.join(f.car_type.__name__ for f in FAMILIES.values())}, "
                     f"got {type(car).__name__}")


# ---------------------------------------------------------------------------------------------
# The quarter car (+ TMD on the body)
# ---------------------------------------------------------------------------------------------

QUARTER_CAR_VARIABLES = ("k_tmd", "c_tmd", "ks", "cb")
"""Tunable parameters of the quarter car, in canonical order (N/m, N·s/m, N/m, N·s/m)."""


def _names(name: str, value, allowed: Sequence[str]) -> tuple:
    """``value`` (a sequence of names or a comma string) as a tuple of names from ``allowed``."""
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",") if v.strip()]
    if not isinstance(value, (tuple, list)) or not value or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{name} must be names from {', '.join(allowed)}, got {value!r}"[:300])
    bad = [v for v in value if v not in allowed]
    if bad:
        raise ValueError(f"{name}: unknown variable {bad[0]!r} (choose from {', '.join(allowed)})")
    return tuple(value)


def quarter_car_start_points(n: int, car: QuarterCar, m_tmd: float | None, tune: Sequence[str], seed: int = 0,
                             bounds: Mapping | None = None, include_formula: bool = True) -> np.ndarray:
    """(n, len(tune)) starting designs in SI units.

    TMD frequency log-uniform from ¼ of the body mode ``sqrt(K_s/M_b)`` to 1.5× the
    wheel-hop frequency ``sqrt((K_s+K_t)/M_w)`` (0.35–17.7 Hz for the paper's car),
    TMD damping ratio log-uniform in [0.02, 1], ``ks``/``cb`` log-uniform in
    [0.5, 2] × the car's value; scrambled Halton points (``seed`` shifts them).
    Start 0 is the paper's formula design (Eq. 11, δ = 0.2, the car's ks/cb) when
    ``include_formula``. Points are moved 0.1 % inside ``bounds``.
    """
    n = checks.integer("starts", n, 1, MAX_POINTS, "MAX_POINTS")
    seed = checks.integer("seed", seed, 0)
    checks.instance("car", car, QuarterCar)
    car.check()
    tune = _names("tune", tune, QUARTER_CAR_VARIABLES)
    for v in tune:
        if v not in QUARTER_CAR_VARIABLES or (m_tmd is None and v in ("k_tmd", "c_tmd")):
            raise ValueError(f"tune: unknown or unavailable variable {v!r} (choose from {', '.join(QUARTER_CAR_VARIABLES)})")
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


def _quarter_car_apply(car: QuarterCar, tmd: TMD | None, p: Mapping) -> tuple:
    car = car._replace(ks=p.get("ks", float(car.ks)), cb=p.get("cb", float(car.cb)))
    if tmd is None:
        return car, None
    return car, TMD(tmd.m, p.get("k_tmd", tmd.k), p.get("c_tmd", tmd.c))


def _quarter_car_metrics(car, tmd, road, *, speed=None, t_start: float = 0.0, band=None, wk: bool = False) -> dict:
    return metrics_of(car, tmd, road, t_start, wk=wk, band=band)


QUARTER_CAR = register(Family(
    name="quarter_car", car_type=QuarterCar, tmd_type=TMD, example=QuarterCar.paper,
    variables=QUARTER_CAR_VARIABLES, linear=(), default_tune=("k_tmd", "c_tmd"), default_objective="acc", metrics=METRICS,
    units=UNITS, constraints=("sws", "dtl"), passive_metrics=tuple(m for m in METRICS), profile_omits=(), solver={},
    default_mu=0.2, needs_device=False, default_starts=64, plant=lambda n: quarter_car_plant(bool(n)),
    params=lambda car, tmd: {k: float(v) for k, v in
                             (quarter_car_params(car, tmd) if tmd is not None else car._asdict()).items()},
    device_mass=lambda mu, car: float(mu) * float(car.mb),
    formula=lambda mu, car: paper_tmd(float(mu), car),
    default_bounds=quarter_car_default_bounds,
    start_points=lambda n, car, m, tune, seed, bounds: quarter_car_start_points(
        n, car, m, tune, seed, {v: b for v, b in bounds.items() if b is not None}),
    apply=_quarter_car_apply, design_metrics=_quarter_car_metrics,
    companions=lambda car, m: {"rigid_mass": car._replace(mb=float(car.mb) + m)},
    formula_is_start=True, devices=QUARTER_CAR_DEVICES, retunes=QUARTER_CAR_RETUNES, active=QUARTER_CAR_ACTIVE,
    labels={"k_tmd": ("K_TMD (N/m)", 1.0, ".1f"), "c_tmd": ("C_TMD (N*s/m)", 1.0, ".2f"), "ks": ("K_s (N/m)", 1.0, ".1f"),
            "cb": ("C_b (N*s/m)", 1.0, ".1f"), "acc": ("acc RMS (m/s^2)", 1.0, ".4f", "acc"),
            "sws": ("SWS RMS (mm)", 1e3, ".4f", "SWS"), "dtl": ("DTL RMS (N)", 1.0, ".2f", "DTL"),
            "stroke": ("TMD stroke RMS (mm)", 1e3, ".3f"), "wk_acc": ("a_w RMS, ISO 2631 Wk", 1.0, ".4f", "a_w")},
    plotted=(("acc", "body acceleration |acc/x0| (1/s^2)"), ("sws", "SWS |(x_b - x_w)/x0|"), ("dtl", "DTL |F_t/x0| (N/m)")),
    plot_marks=lambda car: {k: v for k, v in invariant_points(car).items() if k in ("acc", "sws")},
    formula_text="Eq. 11 stiffness, C_TMD = 0.2 sqrt(M_TMD K_TMD)",
    sensors={"body_acc": acc("body"), "wheel_acc": acc("wheel"), "sws": rel("body", "wheel")},
))
"""The quarter car: body, wheel, tire; a TMD on the body (the paper's model, with correct physics)."""


# ---------------------------------------------------------------------------------------------
# The half car (+ TMD at a position along the body)
# ---------------------------------------------------------------------------------------------

HALF_CAR_VARIABLES = ("k_tmd", "c_tmd", "s_tmd") + SUSPENSION
"""Tunable half-car parameters in canonical order (N/m, N·s/m, m, N/m, N/m, N·s/m, N·s/m)."""

_HALF_CAR_LINEAR = ("s_tmd",)


def _body_start_points(n: int, car, m_tmd: float | None, tune: Sequence[str], seed: int, bounds, *, variables: tuple,
                       suspension: tuple, positions: tuple, equivalent: Callable, default_bounds: Callable) -> np.ndarray:
    """Start points of a family whose TMD sits at a tuned position on a rigid body (the half and full cars).

    Halton columns: the TMD frequency (¼ heave mode … 1.5× the front wheel hop, log), its damping ratio (0.02–1,
    log), each position (uniform over its bounds), each suspension value (0.5–2× the car's, log; a value of 0,
    e.g. no anti-roll bar, at the geometric mean of its bounds). Row 0: the formula TMD at the CG (on the
    heave-equivalent quarter car ``equivalent(car)``) with the car's suspension."""
    n = checks.integer("starts", n, 1, MAX_POINTS, "MAX_POINTS")
    tune = _names("tune", tune, variables)
    q = equivalent(car)
    if m_tmd is None:
        bad = [v for v in tune if v not in suspension]
        if bad:
            raise ValueError(f"tune: {bad[0]!r} needs a TMD (mu > 0); without one choose from {', '.join(suspension)}")
    else:
        checks.positive("m_tmd", m_tmd, scalar=True)
    own = default_bounds(car, 1.0 if m_tmd is None else m_tmd)
    bounds = own if bounds is None else bounds
    first = 2 + len(positions)
    h = halton(n, first + len(suspension), seed)  # the first columns are the same for any number of columns
    pts, form = {}, {}
    for j, name in enumerate(suspension):
        v = float(getattr(car, name))
        if v <= 0:
            lo, hi = bounds.get(name) or own[name]
            v = math.sqrt(lo * hi)
        pts[name], form[name] = v * 2.0 ** (2 * h[:, first + j] - 1), v
    if m_tmd is not None:
        fb = math.sqrt(q.ks / q.mb) / (2 * math.pi)
        fw = math.sqrt((car.ks_front + car.kt_front) / car.mw_front) / (2 * math.pi)
        f = np.exp(np.log(fb / 4) + h[:, 0] * np.log(1.5 * fw / (fb / 4)))
        z = np.exp(np.log(0.02) + h[:, 1] * np.log(1 / 0.02))
        k = m_tmd * (2 * np.pi * f) ** 2
        pts.update(k_tmd=k, c_tmd=2 * z * np.sqrt(k * m_tmd))
        for j, name in enumerate(positions):
            lo, hi = bounds.get(name) or own[name]
            pts[name] = lo + (hi - lo) * (0.02 + 0.96 * h[:, 2 + j])
            form[name] = min(max(0.0, lo + 1e-3 * (hi - lo)), hi - 1e-3 * (hi - lo))
        t = paper_tmd(m_tmd / float(car.mb), q)
        form.update(k_tmd=float(t.k), c_tmd=float(t.c))
    X = np.stack([pts[v] for v in tune], axis=1) if tune else np.zeros((n, 0))
    X[0] = [form[v] for v in tune]
    for j, v in enumerate(tune):
        if bounds.get(v) is not None and v not in positions:
            a, b = np.log(bounds[v][0]), np.log(bounds[v][1])
            X[:, j] = np.exp(np.clip(np.log(X[:, j]), a + 1e-3 * (b - a), b - 1e-3 * (b - a)))
    return X


def half_car_start_points(n: int, car: HalfCar, m_tmd: float | None, tune: Sequence[str], seed: int = 0,
                          bounds=None) -> np.ndarray:
    """(n, len(tune)) starts, SI: start 0 the formula TMD at the CG with the car's suspension; the
    rest scrambled Halton points (TMD frequency ¼ heave mode … 1.5× wheel hop, damping ratio
    0.02–1, position uniform over its bounds, suspension 0.5–2× the car's, each value spread whatever
    else is tuned). ``m_tmd`` None: no TMD (only the suspension is tuned; start 0 the car's)."""
    return _body_start_points(n, car, m_tmd, tune, seed, bounds, variables=HALF_CAR_VARIABLES, suspension=SUSPENSION,
                              positions=_HALF_CAR_LINEAR, equivalent=heave_equivalent, default_bounds=half_car_default_bounds)


def _half_car_formula(mu: float, car: HalfCar) -> HalfCarTMD:
    t = paper_tmd(float(mu), heave_equivalent(car))
    return HalfCarTMD(float(mu) * float(car.mb), float(t.k), float(t.c), 0.0)


def _half_car_apply(car: HalfCar, tmd: HalfCarTMD | None, p: Mapping) -> tuple:
    car = car._replace(**{k: p[k] for k in SUSPENSION if k in p})
    if tmd is None:
        return car, None
    return car, HalfCarTMD(tmd.m, p.get("k_tmd", tmd.k), p.get("c_tmd", tmd.c), p.get("s_tmd", tmd.s))


def _half_car_metrics(car, tmd, road, *, speed=None, t_start: float = 0.0, band=None, wk: bool = False) -> dict:
    return half_car_metrics(car, road, () if tmd is None else tmd, speed=speed, band=band, wk=wk)


HALF_CAR = register(Family(
    name="half_car", car_type=HalfCar, tmd_type=HalfCarTMD, example=HalfCar.example,
    variables=HALF_CAR_VARIABLES, linear=_HALF_CAR_LINEAR, default_tune=("k_tmd", "c_tmd", "s_tmd"), default_objective="seat_acc",
    metrics=HALF_CAR_METRICS, units=HALF_CAR_UNITS, constraints=("sws_front", "sws_rear", "dtl_front", "dtl_rear"),
    passive_metrics=tuple(m for m in HALF_CAR_METRICS if m != "stroke"), profile_omits=("stroke",),
    # a stiffer first penalty than the quarter car's: with rho0 = 10, at low speed (8 m/s) every start first
    # ran to the rigid-mass corner (k and c on their upper bounds, 3 % over the SWS/DTL bounds), where the
    # bound transform's flat gradient held them
    solver={"rho0": 1e3},
    default_mu=0.1, needs_device=False, default_starts=16, plant=half_car_plant,
    params=lambda car, tmd: {k: float(v) for k, v in half_car_params(car, () if tmd is None else tmd).items()},
    device_mass=lambda mu, car: float(mu) * float(car.mb),
    formula=_half_car_formula, default_bounds=half_car_default_bounds, start_points=half_car_start_points,
    apply=_half_car_apply, design_metrics=_half_car_metrics, companions=lambda car, m: {},
    formula_is_start=False, devices=HALF_CAR_DEVICES, retunes=HALF_CAR_RETUNES, active=HALF_CAR_ACTIVE,
    labels={"k_tmd": ("K_TMD (N/m)", 1.0, ".1f"), "c_tmd": ("C_TMD (N*s/m)", 1.0, ".2f"), "s_tmd": ("s_TMD (m)", 1.0, "+.4f"),
            **{k: (f"K_s {k[3:]} (N/m)", 1.0, ".1f") for k in SUSPENSION[:2]},
            **{k: (f"C_b {k[3:]} (N*s/m)", 1.0, ".1f") for k in SUSPENSION[2:]},
            "seat_acc": ("seat acc RMS (m/s^2)", 1.0, ".4f", "seat acc"), "acc": ("CG acc RMS (m/s^2)", 1.0, ".4f", "CG acc"),
            "pitch_acc": ("pitch acc RMS (rad/s^2)", 1.0, ".4f", "pitch acc"),
            **{k: (f"SWS {k[4:]} RMS (mm)", 1e3, ".4f", f"SWS {k[4:]}") for k in ("sws_front", "sws_rear")},
            **{k: (f"DTL {k[4:]} RMS (N)", 1.0, ".2f", f"DTL {k[4:]}") for k in ("dtl_front", "dtl_rear")},
            "stroke": ("TMD stroke RMS (mm)", 1e3, ".3f"), "wk_acc": ("seat a_w RMS, ISO 2631 Wk", 1.0, ".4f", "a_w")},
    plotted=(("seat_acc", "seat acceleration (m/s²)/m"), ("pitch_acc", "pitch acceleration (rad/s²)/m"),
             ("sws_front", "front SWS m/m"), ("dtl_front", "front DTL N/m")),
    formula_text="Eq. 11 stiffness, C_TMD = 0.2 sqrt(M_TMD K_TMD), on the heave-equivalent quarter car, at the CG",
))
"""The half car: body heave and pitch, two axles, the rear road delayed by the wheelbase; a TMD at a
tuned position along the body."""


# ---------------------------------------------------------------------------------------------
# The full car (+ TMD at a position in the plane of the body)
# ---------------------------------------------------------------------------------------------

FULL_CAR_VARIABLES = ("k_tmd", "c_tmd", "s_tmd", "y_tmd") + FULL_CAR_SUSPENSION
"""Tunable full-car parameters in canonical order (N/m, N·s/m, m, m, then per axle N/m, N/m, N·s/m, N·s/m,
anti-roll bars N/m, N/m)."""

_FULL_CAR_LINEAR = ("s_tmd", "y_tmd")


def _full_car_equivalent(car: FullCar):
    checks.instance("car", car, FullCar)
    return car.heave_equivalent()


def full_car_start_points(n: int, car: FullCar, m_tmd: float | None, tune: Sequence[str], seed: int = 0,
                          bounds=None) -> np.ndarray:
    """(n, len(tune)) starts, SI: start 0 the formula TMD at the CG with the car's suspension; the rest
    scrambled Halton points (TMD frequency ¼ heave mode … 1.5× wheel hop, damping ratio 0.02–1, position
    uniform over its bounds, suspension 0.5–2× the car's). ``m_tmd`` None: no TMD (the suspension alone)."""
    return _body_start_points(n, car, m_tmd, tune, seed, bounds, variables=FULL_CAR_VARIABLES,
                              suspension=FULL_CAR_SUSPENSION, positions=_FULL_CAR_LINEAR,
                              equivalent=_full_car_equivalent, default_bounds=full_car_default_bounds)


def _full_car_formula(mu: float, car: FullCar) -> FullCarTMD:
    t = paper_tmd(float(mu), car.heave_equivalent())
    return FullCarTMD(float(mu) * float(car.mb), float(t.k), float(t.c), 0.0, 0.0)


def _full_car_apply(car: FullCar, tmd: FullCarTMD | None, p: Mapping) -> tuple:
    car = car._replace(**{k: p[k] for k in FULL_CAR_SUSPENSION if k in p})
    if tmd is None:
        return car, None
    return car, FullCarTMD(tmd.m, p.get("k_tmd", tmd.k), p.get("c_tmd", tmd.c), p.get("s_tmd", tmd.s), p.get("y_tmd", tmd.y))


def _full_car_metrics(car, tmd, road, *, speed=None, t_start: float = 0.0, band=None, wk: bool = False) -> dict:
    return full_car_metrics(car, road, () if tmd is None else tmd, speed=speed, band=band, wk=wk)


_CORNER_LABEL = {"front_left": "FL", "front_right": "FR", "rear_left": "RL", "rear_right": "RR"}

FULL_CAR = register(Family(
    name="full_car", car_type=FullCar, tmd_type=FullCarTMD, example=FullCar.example,
    variables=FULL_CAR_VARIABLES, linear=_FULL_CAR_LINEAR, default_tune=("k_tmd", "c_tmd", "s_tmd", "y_tmd"),
    default_objective="seat_acc", metrics=FULL_CAR_METRICS, units=FULL_CAR_UNITS,
    constraints=tuple(f"{m}_{c}" for m in ("sws", "dtl") for c in CORNERS),
    passive_metrics=tuple(m for m in FULL_CAR_METRICS if m != "stroke"), profile_omits=("stroke",),
    solver={"rho0": 1e3},  # as the half car's (the same delayed-road penalty scale)
    default_mu=0.1, needs_device=False, default_starts=16, plant=lambda n: full_car_plant(n),
    params=lambda car, tmd: {k: float(v) for k, v in full_car_params(car, () if tmd is None else tmd).items()},
    device_mass=lambda mu, car: float(mu) * float(car.mb),
    formula=_full_car_formula, default_bounds=full_car_default_bounds, start_points=full_car_start_points,
    apply=_full_car_apply, design_metrics=_full_car_metrics, companions=lambda car, m: {},
    formula_is_start=False, devices=FULL_CAR_DEVICES, retunes=FULL_CAR_RETUNES, active=FULL_CAR_ACTIVE,
    labels={"k_tmd": ("K_TMD (N/m)", 1.0, ".1f"), "c_tmd": ("C_TMD (N*s/m)", 1.0, ".2f"),
            "s_tmd": ("s_TMD (m, forward)", 1.0, "+.4f"), "y_tmd": ("y_TMD (m, left)", 1.0, "+.4f"),
            **{k: (f"K_s {k[3:]} (N/m)", 1.0, ".1f") for k in FULL_CAR_SUSPENSION[:2]},
            **{k: (f"C_b {k[3:]} (N*s/m)", 1.0, ".1f") for k in FULL_CAR_SUSPENSION[2:4]},
            **{k: (f"ARB {k[4:]} (N/m)", 1.0, ".1f") for k in FULL_CAR_SUSPENSION[4:]},
            "seat_acc": ("seat acc RMS (m/s^2)", 1.0, ".4f", "seat acc"), "acc": ("CG acc RMS (m/s^2)", 1.0, ".4f", "CG acc"),
            "pitch_acc": ("pitch acc RMS (rad/s^2)", 1.0, ".4f", "pitch acc"),
            "roll_acc": ("roll acc RMS (rad/s^2)", 1.0, ".4f", "roll acc"),
            **{f"sws_{c}": (f"SWS {s} RMS (mm)", 1e3, ".4f", f"SWS {s}") for c, s in _CORNER_LABEL.items()},
            **{f"dtl_{c}": (f"DTL {s} RMS (N)", 1.0, ".2f", f"DTL {s}") for c, s in _CORNER_LABEL.items()},
            "stroke": ("TMD stroke RMS (mm)", 1e3, ".3f"), "wk_acc": ("seat a_w RMS, ISO 2631 Wk", 1.0, ".4f", "a_w")},
    plotted=(("seat_acc", "seat acceleration (m/s²)/m of the left track"), ("roll_acc", "roll acceleration (rad/s²)/m"),
             ("sws_front_left", "front-left SWS m/m"), ("sws_front_right", "front-right SWS m/m")),
    formula_text="Eq. 11 stiffness, C_TMD = 0.2 sqrt(M_TMD K_TMD), on the heave-equivalent quarter car, at the CG",
    plan=lambda car: (footprint(car), [(float(car.a), 0.5 * float(car.track_front)), (float(car.a), -0.5 * float(car.track_front)),
                                       (-float(car.b), 0.5 * float(car.track_rear)), (-float(car.b), -0.5 * float(car.track_rear))],
                      (float(car.x_seat), float(car.y_seat))),
))
"""The full car: body heave, pitch and roll on four corners, a two-track road with left/right coherence, the
rear tracks delayed by the wheelbase; a TMD at a tuned position in the plane of the body."""
