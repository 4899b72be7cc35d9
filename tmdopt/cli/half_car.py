"""``python -m tmdopt.optimize --model half_car``: tune a TMD's stiffness, damping and position on
the half car (pitch + wheelbase delay), print passive | formula at the CG | learned, and optionally a
speed sweep of the best design (``--speeds``)."""

from __future__ import annotations

import math

import numpy as np

from tmdopt.cli.common import (CliError, check_distinct_outputs, check_writable, emit_json, option, parse_bound,
                               road_from_args, vehicle_input)
from tmdopt.models.half_car import HALF_CAR_METRICS, HALF_CAR_UNITS, HalfCar
from tmdopt.devices.half_car import half_car_baselines, half_car_baselines_json, parse_half_car_baselines
from tmdopt.models.families import HALF_CAR, HALF_CAR_VARIABLES, half_car_default_bounds
from tmdopt.tuning.optimize import feasible_against, optimize
from tmdopt.tuning.spec import passive_constraints
from tmdopt.tuning.spec import Constraint, canonical_tune, parse_objective
from tmdopt.devices.baselines import share_of_limit
from tmdopt.reports.report import SCHEMA, fmt, undetermined_text
from tmdopt.files.vehicles import vehicle_json

__all__ = ["DEFAULT_TUNE", "MAX_SPEEDS", "baselines_text", "body", "sweep_json", "text"]

DEFAULT_TUNE = ("k_tmd", "c_tmd", "s_tmd")
"""What ``--model half_car`` tunes unless ``--tune`` says otherwise."""

MAX_SPEEDS = 40
"""Most speeds of one ``--speeds`` sweep (each re-tunes)."""


def _checked(args) -> dict:
    if args.vehicle.half_car is None and (args.vehicle.source != "package:paper_car" or args.vehicle.overrides):
        raise CliError(f"--model half_car: the vehicle {args.vehicle.source} has no [half_car] section (without --car the "
                       "half car is tmdopt.HalfCar.example())")
    if not (math.isfinite(args.mu) and 0 < args.mu < 10):
        raise CliError(f"--mu: must be > 0 and < 10, got {args.mu!r}")
    if args.starts < 1:
        raise CliError(f"--starts: must be >= 1, got {args.starts!r}")
    if args.input == "sine":
        raise CliError("--model half_car: --input sine is not supported (the wheelbase delay needs a road PSD here)")
    if args.road_file is not None:
        raise CliError("--model half_car: --road-file is not supported yet (quarter car only)")
    tune = option("--tune", canonical_tune, args.tune or ",".join(DEFAULT_TUNE), True, HALF_CAR_VARIABLES)
    option("--objective", parse_objective, args.objective, HALF_CAR_METRICS)
    cons_txt = args.constraint if args.constraint is not None else [str(c) for c in passive_constraints(HALF_CAR)]
    if any(c.strip().lower() == "none" for c in cons_txt):
        if len(cons_txt) > 1:
            raise CliError(f"--constraint: 'none' cannot be combined with others, got {cons_txt!r}")
        cons_txt = []
    constraints = tuple(option("--constraint", Constraint.parse, c, HALF_CAR_METRICS) for c in cons_txt)
    bounds = dict(option("--bound", parse_bound, b) for b in args.bound)
    extra = [k for k in bounds if k not in tune]
    if extra:
        raise CliError(f"--bound: {extra[0]!r} is not tuned (--tune {','.join(tune)})")
    road, road_txt = road_from_args(args)
    speeds = []
    if args.speeds:
        try:
            speeds = [float(v) for v in args.speeds.split(",") if v.strip()]
        except ValueError:
            raise CliError(f"--speeds: expected comma-separated speeds in m/s, got {args.speeds!r}") from None
        if not speeds or len(speeds) > MAX_SPEEDS or not all(math.isfinite(v) and v > 0 for v in speeds):
            raise CliError(f"--speeds: 1 to {MAX_SPEEDS} finite speeds > 0 (m/s), got {args.speeds!r}")
    which = option("--baselines", parse_half_car_baselines, "none" if args.baselines is None else args.baselines)
    if which and (args.input != "random" or args.waviness != 2.0):
        raise CliError(f"--baselines: the half-car baselines need a random road of waviness 2, got --input {args.input} "
                       f"--waviness {args.waviness:g}")
    if which and parse_objective(args.objective, HALF_CAR_METRICS)[HALF_CAR_METRICS.index("stroke")] > 0:
        raise CliError(f"--baselines: the objective cannot weight the TMD stroke (the baselines have none), got {args.objective!r}")
    for name in ("json", "plot"):
        path = getattr(args, name)
        if path not in (None, "-"):
            check_writable(f"--{name}", path)
    check_distinct_outputs([("--json", args.json), ("--plot", args.plot)], vehicle_input(args))
    return dict(tune=tune, constraints=constraints, bounds=bounds, road=road, road_txt=road_txt, speeds=speeds, which=which)


def _metrics_json(m: dict) -> dict:
    return {f"{k}_rms": float(v) for k, v in m.items()}


def sweep_json(results) -> list:
    """Speed-sweep rows: speed, delay and the tuned k, c, s with the metrics."""
    return [{"speed": r.speed, "delay_s": r.delay, "status": r.status, "params": r.params,
             "tmd_freq_hz": math.sqrt(r.design.tmd.k / r.design.tmd.m) / (2 * math.pi),
             "learned": _metrics_json(r.design.metrics), "passive": _metrics_json(r.passive.metrics)} for r in results]


def text(r, road_txt: str, sweep=()) -> str:
    """The table a person reads: passive | formula at the CG | learned, and where the TMD went."""
    car, t = r.design.car, r.design.tmd
    lines = [f"half car (mb {car.mb:g} kg, iy {car.iy:.4g} kg m^2, a {car.a:g} m, b {car.b:g} m, seat at "
             f"{car.x_seat:+g} m), TMD {t.m:.4g} kg; {road_txt}; rear road delayed {r.delay * 1e3:.1f} ms",
             f"status: {r.status}; objective {r.objective:.6f} (1 = passive)",
             f"{'metric':<12}{'unit':<9}{'passive':>12}{'formula@CG':>12}{'learned':>12}{'learned/passive':>17}"]
    for k in HALF_CAR_METRICS:
        if k not in r.design.metrics:
            continue
        p = r.passive.metrics.get(k)
        lines.append(f"{k:<12}{HALF_CAR_UNITS[k]:<9}{fmt(p, '.5g'):>12}"
                     f"{fmt(r.formula.metrics[k], '.5g'):>12}{fmt(r.design.metrics[k], '.5g'):>12}"
                     f"{(f'{r.design.metrics[k] / p:.4f}' if p else '-'):>17}")
    f = math.sqrt(t.k / t.m) / (2 * math.pi)
    zeta = t.c / (2 * math.sqrt(t.k * t.m))
    where = "front axle" if abs(t.s - car.a) < 1e-6 * car.a else "rear axle" if abs(t.s + car.b) < 1e-6 * car.b else \
        f"{'ahead of' if t.s > 0 else 'behind'} the CG"
    lines.append(f"learned TMD: k = {t.k:.6g} N/m, c = {t.c:.6g} N s/m ({f:.3f} Hz, zeta {zeta:.3f}), "
                 f"at s = {t.s:+.4f} m ({where})")
    if sweep:
        lines.append("speed sweep (re-tuned at each speed):")
        lines.append(f"{'V m/s':>7}{'delay ms':>10}{'f_tmd Hz':>10}{'zeta':>8}{'s m':>9}{'seat_acc/pass.':>14}  status")
        for q in sweep:
            tq = q.design.tmd
            lines.append(f"{q.speed:>7g}{q.delay * 1e3:>10.1f}{math.sqrt(tq.k / tq.m) / (2 * math.pi):>10.3f}"
                         f"{tq.c / (2 * math.sqrt(tq.k * tq.m)):>8.3f}{tq.s:>+9.3f}"
                         f"{q.design.metrics['seat_acc'] / q.passive.metrics['seat_acc']:>14.4f}  {q.status}")
    return "\n".join(lines)


def baselines_text(r, bases: dict) -> str:
    """The baselines table: passive | formula | learned | each baseline, metric rows, status and share rows."""
    cols = [("passive", r.passive.metrics, None), ("formula@CG", r.formula.metrics, None),
            ("learned", r.design.metrics, None)] + [(b.label, b.metrics, b) for b in bases.values()]
    w = max(13, max(len(c[0]) for c in cols) + 2)
    lines = ["baselines (the same objective and SWS/DTL constraints; every RMS exact with the wheelbase delay):",
             f"{'metric':<12}{'unit':<9}" + "".join(f"{c[0]:>{w}}" for c in cols)]
    for k in HALF_CAR_METRICS[:7]:
        lines.append(f"{k:<12}{HALF_CAR_UNITS[k]:<9}" + "".join(f"{fmt(c[1].get(k), '.5g'):>{w}}" for c in cols))
    p = r.passive.metrics["seat_acc"]
    lines.append(f"{'seat_acc change':<21}" + "".join(f"{100 * (c[1]['seat_acc'] / p - 1):>{w - 1}.2f}%" for c in cols))
    feas = [r.feasible if c[0] == "learned" else feasible_against(c[1], r.constraints)[0] if c[2] is None
            else c[2].feasible for c in cols]
    lines.append(f"{'feasible':<21}" + "".join(f"{'yes' if f else 'NO':>{w}}" for f in feas))
    lq = bases.get("lq")
    if lq is not None:
        lim = lq.metrics["seat_acc"]
        shares = [share_of_limit(p, c[1]["seat_acc"], lim) for c in cols]
        lines.append(f"{'share of LQ (%)':<21}" + "".join(f"{100 * s:>{w}.1f}" for s in shares))
        lines.append("LQ rows: also acc (at the CG) and pitch_acc <= passive (without them the optimum pivots the body about "
                     "the seat); a column whose heave/pitch exceed passive lies outside their feasible set.")
    at = [f"{b.label}: {', '.join(b.result.at_bound)}" for b in bases.values() if getattr(b.result, "at_bound", ())]
    if at:
        lines.append("at a bound: " + "; ".join(at))
    und = undetermined_text({b.label: b.result for b in bases.values()})
    if und:
        lines.append(und)
    return "\n".join(lines)


def body(args) -> int:
    """``--model half_car``: checked options, the tuning, the optional sweep, text/JSON/plot."""
    a = _checked(args)
    car = args.vehicle.half_car if args.vehicle.half_car is not None else HalfCar.example()
    kw = dict(tune=a["tune"], objective=args.objective, constraints=a["constraints"], bounds=a["bounds"] or None,
              starts=args.starts, seed=args.seed)
    r = option("--bound", optimize, args.mu, car, a["road"], **kw)
    sweep = []
    for v in a["speeds"]:
        sweep.append(optimize(args.mu, car, a["road"]._replace(speed=v), **kw))
    bases = half_car_baselines(args.mu, car, a["road"], which=a["which"], objective=args.objective,
                               constraints=a["constraints"], starts=args.starts, seed=args.seed, result=r) if a["which"] else {}
    m_tmd = args.mu * car.mb
    out = {"schema": SCHEMA, "config": {
        "model": "half_car", "mu": args.mu, "tune": list(a["tune"]), "objective": args.objective,
        "constraints": [str(c) for c in a["constraints"]], "starts": args.starts, "seed": args.seed,
        "bounds": {v: list(a["bounds"].get(v, half_car_default_bounds(car, m_tmd)[v])) for v in a["tune"]},
        "road": a["road_txt"], "speed": float(a["road"].speed), "baselines": list(a["which"]), "car": {k: float(v) for k, v in car._asdict().items()},
        "vehicle": vehicle_json(args.vehicle)},
        "passive": _metrics_json(r.passive.metrics),
        "formula": {"tmd": r.formula.tmd._asdict(), "metrics": _metrics_json(r.formula.metrics)},
        "learned": {"status": r.status, "objective": r.objective, "params": r.params, "tmd": r.design.tmd._asdict(),
                    "metrics": _metrics_json(r.design.metrics), "delay_s": r.delay}}
    if sweep:
        out["speed_sweep"] = sweep_json(sweep)
    if bases:
        out["baselines"] = half_car_baselines_json(bases)
    txt = text(r, a["road_txt"], sweep) + ("\n\n" + baselines_text(r, bases) if bases else "")
    emit_json(args.json, out, txt)
    if args.plot:
        from tmdopt.reports.half_car_plots import plot_transmissibility
        plot_transmissibility(args.plot, [("passive", car, ()), ("formula at CG", car, (r.formula.tmd,)),
                                          ("learned", r.design.car, (r.design.tmd,))], float(a["road"].speed))
    return 0
