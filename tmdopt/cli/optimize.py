"""``python -m tmdopt.optimize`` (``tmdopt optimize``): tune a TMD (and optionally the suspension) of any vehicle
family (``--model``) and compare passive | formula | learned | fair baselines, as a table, JSON and figures.
Every family goes through the same options and code: the family says what is its own
(:mod:`tmdopt.models.families`)."""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from tmdopt.cli.common import (CliError, add_json_option, add_road_options, add_vehicle_options, check_distinct_outputs,
                               check_writable, emit_json, option, parse_bound, road_from_args, run_with_vehicle,
                               vehicle_input)
from tmdopt.cli.road import add_profile_options, profile_from_args, profile_json, profile_text
from tmdopt.core.progress import steps
from tmdopt.devices.baselines import baseline_names, baselines, check_baseline_road, parse_baselines, share_of_limit, \
    without_stroke
from tmdopt.files.vehicles import car_text, vehicle_car, vehicle_json, vehicle_text
from tmdopt.models.families import DEFAULT_FAMILY, FAMILIES, family_of
from tmdopt.models.plant import road_transmissibility
from tmdopt.reports.report import (SCHEMA, baselines_json, design_json, fmt, plot_plan_view, plot_ride_diagram,
                                   plot_transmissibility, result_json, table, tmd_ratios, undetermined_text)
from tmdopt.roads.measured import time_profile
from tmdopt.roads.psd import RoadPSD
from tmdopt.tuning.optimize import optimize, plant_of, problem_of
from tmdopt.tuning.problem import profile_step_limit
from tmdopt.tuning.solver import SolverOptions
from tmdopt.tuning.spec import Constraint, canonical_tune, parse_objective, resolve_bounds
from tmdopt.tuning.starts import MAX_STARTS

__all__ = ["MAX_SPEEDS", "PROG", "TD_MAX_SAMPLES", "main", "parse_objective_names", "parser"]

PROG = "python -m tmdopt.optimize"

TD_MAX_SAMPLES = 200_000
"""Most time steps of the --road-file time-domain tuning (each start simulates them at every evaluation)."""

MAX_SPEEDS = 40
"""Most speeds of one ``--speeds`` sweep (each re-tunes)."""


def parser() -> argparse.ArgumentParser:
    """The command's argument parser."""
    ap = argparse.ArgumentParser(
        prog=PROG,
        description="Gradient-tune a TMD (and optionally the suspension) of a vehicle (default the paper's quarter car); "
        "compare passive | formula (Eq. 11, delta = 0.2) | learned.",
    )
    add_vehicle_options(ap)
    ap.add_argument("--mu", type=float, default=None, help="TMD mass ratio m_TMD/M_b (default the vehicle's [tmd] mu: "
                    "0.2 for the paper's car, used with any --model; else the family's)")
    ap.add_argument("--model", choices=tuple(FAMILIES), default=DEFAULT_FAMILY,
                    help="vehicle family: quarter_car (default) or half_car (body pitch, rear road delayed by the "
                    "wheelbase, the TMD's position tuned; the vehicle's [half_car], else tmdopt.HalfCar.example())")
    ap.add_argument("--tune", default=None, help="comma list of the family's variables (quarter car: from "
                    "k_tmd,c_tmd,ks,cb, default k_tmd,c_tmd; half car: from k_tmd,c_tmd,s_tmd,ks_front,ks_rear,cb_front,"
                    "cb_rear, default k_tmd,c_tmd,s_tmd)")
    ap.add_argument("--objective", default=None, help="metric or weights over passive-normalised RMS (default the "
                    "family's: acc; half car seat_acc, the body at the seat: its acc is at the CG), e.g. acc or "
                    "acc=1,sws=0.5 (quarter-car metrics: acc, sws, dtl, stroke, wk_acc)")
    ap.add_argument("--constraint", action="append", default=None,
                    help="METRIC<=BOUND, repeatable; BOUND a number (SI), 'passive' or 'F*passive'; 'none' for none "
                    "(default the family's: sws<=passive and dtl<=passive; half car front and rear)")
    ap.add_argument("--bound", action="append", default=[], help="NAME=LO:HI box bound in SI units, repeatable "
                    "(default: the family's, e.g. tmdopt.models.quarter_car.quarter_car_default_bounds)")
    add_road_options(ap, sine=True)
    add_profile_options(ap, file_option=True)
    ap.add_argument("--td-starts", type=int, default=8, help="--road-file: starts of the time-domain tuning (default 8)")
    ap.add_argument("--td-dt", type=float, default=None, metavar="S",
                    help="--road-file: time step of the time-domain tuning, s (default: the profile's own spacing / speed, or "
                    "finer where the tuning box has faster modes: dt * max|eig| <= 1 over the box)")
    ap.add_argument("--starts", type=int, default=None, help="number of multi-start points (default the family's: 64; "
                    "half car 16)")
    ap.add_argument("--speeds", default=None, metavar="V1,V2,...",
                    help="also re-tune at each of these speeds, m/s (the speed sweep; a random road)")
    ap.add_argument("--seed", type=int, default=0, help="seed shifting the start points (default 0)")
    add_json_option(ap)
    ap.add_argument("--plot", default=None, metavar="PATH", help="write a PNG of the transmissibilities |H(f)| road -> "
                    "the family's outputs (quarter car: body acceleration, SWS, DTL, with its invariant points marked) "
                    "of every column")
    ap.add_argument("--ride-plot", default=None, metavar="PATH", help="write a PNG ride diagram of every column: the "
                    "family's objective against its first constraint, colour its last (quarter car: acc vs SWS, colour DTL)")
    ap.add_argument("--plan-plot", default=None, metavar="PATH", help="write a PNG top view of the body with the seat and "
                    "the formula's and the learned TMD's positions (a family with a plan: the full car)")
    ap.add_argument("--baselines", default=None,
                    help="fair baselines (extra columns and JSON 'baselines'), a comma list of the family's: rigid (the "
                    "TMD mass added rigidly to the body; free; quarter car), ks, ks_cb (quarter car: the passive car "
                    "with K_s, or K_s and C_b, retuned for the same objective under the same constraints) or retune "
                    "(half car: the four suspension values), tmd_retune (TMD and every variable together), isd "
                    "(parallel inerter suspension), isd_series (inerter and damper in series), tmdi (TMD-inerter), "
                    "skyhook (ideal skyhook damper), lq (the LQ limit of an active suspension; the family's LQ "
                    "objective on a random road; adds the row 'share of the LQ limit's improvement'), lq_mass (the LQ "
                    "limit on the car carrying the TMD mass rigidly); 'all' (every one: several compiles) or 'none' "
                    "(default rigid where the family has it, else none)")
    return ap


def main(argv=None) -> int:
    """CLI entry point; returns the exit code (2 with one line on a user error)."""
    return run_with_vehicle(PROG, parser(), _body, argv)


def _car(args, fam):
    """The vehicle's car of the family, or the family's example for the default vehicle."""
    car = vehicle_car(args.vehicle, fam.car_type)
    if car is not None:
        return car
    if args.vehicle.source != "package:paper_car" or args.vehicle.overrides:
        raise CliError(f"--model {fam.name}: the vehicle {args.vehicle.source} has no [{fam.name}] section (without --car "
                       f"the {fam.name.replace('_', ' ')} is the family's example)")
    return fam.example()


def _constraints(args, fam) -> tuple:
    cons_txt = args.constraint if args.constraint is not None else [f"{m}<=passive" for m in fam.constraints]
    if any(c.strip().lower() == "none" for c in cons_txt):
        if len(cons_txt) > 1:
            raise CliError(f"--constraint: 'none' cannot be combined with others, got {cons_txt!r}")
        cons_txt = []
    return tuple(option("--constraint", Constraint.parse, c, fam.metrics) for c in cons_txt)


def _speeds(text) -> list:
    if text is None:
        return []
    try:
        speeds = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CliError(f"--speeds: expected comma-separated speeds in m/s, got {text!r}") from None
    if not speeds or len(speeds) > MAX_SPEEDS or not all(math.isfinite(v) and v > 0 for v in speeds):
        raise CliError(f"--speeds: 1 to {MAX_SPEEDS} finite speeds > 0 (m/s), got {text!r}")
    return speeds


def _checked_args(args, fam) -> dict:
    """Every option checked before any computation."""
    if not (math.isfinite(args.mu) and 0 < args.mu < 10):
        raise CliError(f"--mu: must be > 0 and < 10, got {args.mu!r}")
    if not 1 <= args.starts <= MAX_STARTS:
        raise CliError(f"--starts: must be in [1, {MAX_STARTS}] (MAX_STARTS), got {args.starts!r}")
    if args.seed < 0:
        raise CliError(f"--seed: must be >= 0, got {args.seed!r}")
    car = _car(args, fam)
    wheelbase = bool(fam.plant(0).wheelbase)
    if wheelbase and args.input == "sine":
        raise CliError(f"--model {fam.name}: --input sine is not supported (the wheelbase delay needs a road PSD here)")
    if wheelbase and args.road_file is not None:
        raise CliError(f"--model {fam.name}: --road-file is not supported for a car with a wheelbase yet")
    if args.road_file is not None and not {"acc", "sws", "dtl"} <= set(fam.metrics):
        raise CliError(f"--model {fam.name}: --road-file compares acc, sws and dtl on the profile; this family's "
                       f"metrics are {', '.join(fam.metrics)}")
    speeds = _speeds(args.speeds)
    if speeds and args.input != "random":
        raise CliError("--speeds: the speed sweep re-tunes on a random road (not --input sine)")
    tune = option("--tune", canonical_tune, args.tune or ",".join(fam.default_tune), True, fam.variables)
    option("--objective", parse_objective, args.objective, fam.metrics)
    constraints = _constraints(args, fam)
    bounds = dict(option("--bound", parse_bound, b) for b in args.bound)
    extra = [k for k in bounds if k not in tune]
    if extra:
        raise CliError(f"--bound: {extra[0]!r} is not tuned (--tune {','.join(tune)})")
    option("--bound", resolve_bounds, bounds, tune, fam.default_bounds(car, fam.device_mass(args.mu, car)), fam.linear)
    road, road_txt = road_from_args(args)
    if args.plan_plot is not None and fam.plan is None:
        raise CliError(f"--plan-plot: the {fam.name} has no plan view (its device has no position in the plane)")
    outputs = [("--json", args.json), ("--plot", args.plot), ("--ride-plot", args.ride_plot), ("--plan-plot", args.plan_plot)]
    for opt, path in outputs:
        if path not in (None, "-"):
            check_writable(opt, path)
    check_distinct_outputs(outputs,
                           vehicle_input(args) + [("--road-file", args.road_file)])
    default = "rigid" if "rigid" in baseline_names(fam) else "none"
    which = option("--baselines", parse_baselines, default if args.baselines is None else args.baselines, fam)
    if which and args.road_file is None:
        option("--baselines", check_baseline_road, car, road)
    out = dict(car=car, tune=tune, constraints=constraints, bounds=bounds, road=road, road_txt=road_txt, which=which,
               measured=None, speeds=speeds)
    if args.road_file is not None:
        out.update(_checked_road_file(args, fam, car, constraints))
    return out


def _check_passive(args, car, m: dict) -> None:
    """The passive car's RMS (``m``, from the first solve, before any baseline) must be finite: values out of
    any sane range (``ks = 1e300``, ``mb = 1e-300``) overflow, and no tuning can be judged against an
    infinite reference."""
    bad = {k: v for k, v in m.items() if not math.isfinite(v)}
    if bad:
        src = f"--car {args.car}" if args.car else "the vehicle"
        raise CliError(f"{src}{' --set ' + ', '.join(args.vehicle.overrides) if args.vehicle.overrides else ''}: the "
                       f"passive car's RMS is not finite ({', '.join(f'{k} {v:g}' for k, v in bad.items())}) on this road: "
                       f"its values ({car_text(car)}) are out of a numerically sane range")


def _checked_road_file(args, fam, car, constraints) -> dict:
    """--road-file: the profile read and fitted, its time-domain input built and tried, before any tuning."""
    if args.input != "random":
        raise CliError("--road-file: cannot be combined with --input sine")
    used = set(option("--objective", parse_objective_names, args.objective, fam.metrics)) | {c.metric for c in constraints}
    if used & {"stroke", "wk_acc"}:
        raise CliError(f"--road-file: the time-domain tuning has no {'/'.join(sorted(used & {'stroke', 'wk_acc'}))} "
                       "(objective and constraints: acc, sws, dtl)")
    if args.td_starts < 1:
        raise CliError(f"--td-starts: must be >= 1, got {args.td_starts!r}")
    m = profile_from_args(args.road_file, args)
    road = m["fit"].road(args.speed)
    td_dt = args.td_dt
    if td_dt is None:  # the profile's own spacing, or finer where the tuning box needs it
        td_dt = min(float(m["profile"].dx) / args.speed, 0.99 * _td_step_limit(args, car, constraints, road))
        td_dt = None if td_dt == float(m["profile"].dx) / args.speed else td_dt
    prof = option("--td-dt", time_profile, m["profile"], args.speed, td_dt)
    if prof.n_samples > TD_MAX_SAMPLES:
        raise CliError(f"--road-file: the time-domain tuning takes at most {TD_MAX_SAMPLES} samples, this profile at "
                       f"{args.speed:g} m/s gives {prof.n_samples}; pass a larger --td-dt or a shorter record")
    fam.design_metrics(car, None, prof)  # dt too coarse for the car: exit 2 now
    fit = m["fit"]
    how = ("exact H2 RMS" if fit.waviness == 2.0 else
           f"band-limited RMS over {fit.band[0]:g}-{fit.band[1]:g} cycles/m by quadrature")
    txt = (f"(a) tuned on the PSD fitted to {args.road_file}: Gd(n0) = {fit.gd0 * 1e6:.4g}e-6 m^3, w = {fit.waviness:.3f} (class "
           f"{fit.road_class}) at {args.speed:g} m/s; {how}")
    return dict(road=road, road_txt=txt, measured=m, profile=prof)


def _td_step_limit(args, car, constraints, road) -> float:
    """The largest time step the time-domain tuning's box allows (:func:`tmdopt.tuning.problem.profile_step_limit`)."""
    fam = family_of(car)
    tune = canonical_tune(args.tune or ",".join(fam.default_tune), True, fam.variables)
    problem, _ = problem_of(args.mu, car, road, tune=tune, constraints=constraints,
                            bounds=dict(parse_bound(b) for b in args.bound) or None, starts=args.td_starts, seed=args.seed)
    params = {k: float(v) for k, v in problem.data["params"].items()}
    return profile_step_limit(problem.structure.plant, params, problem.tune, problem.bounds, problem.x0)[0]


def parse_objective_names(text, metrics=None) -> list:
    """Metric names with a positive weight in an objective text (of the vocabulary ``metrics``, default the
    quarter car's)."""
    metrics = family_of(None).metrics if metrics is None else metrics
    w = parse_objective(text, metrics)
    return [m for m, v in zip(metrics, w) if v > 0]


def _solve_all(args, a: dict, fam) -> dict:
    """The learned design, the device-only / suspension-only split, the speed sweep, the time-domain tuning
    and the fair baselines, each step shown on stderr (:mod:`tmdopt.core.progress`)."""
    car = a["car"]
    tune, bnd, constraints = a["tune"], a["bounds"], a["constraints"]
    common = dict(car=car, road=a["road"], objective=args.objective, constraints=constraints, starts=args.starts,
                  seed=args.seed, tmd=_fixed_tmd(args, fam, car))
    fixed = fam.params(car, None)
    susp = tuple(v for v in tune if v in fixed)
    split = bool(susp) and len(susp) < len(tune)
    with steps(1 + 2 * split + len(a["speeds"]) + (a["measured"] is not None), "tuning") as step:
        step(f"learned ({args.starts} starts)")
        out = _tune(args, a, fam, common, susp, split, step)
    # each retune or device is one more compiled problem: opt-in
    out["baselines"] = baselines(args.mu, car, a["road"], which=a["which"], objective=args.objective,
                                 constraints=constraints, starts=min(args.starts, 16), seed=args.seed, result=out["r"],
                                 retuned=out["retuned"])
    return out


def _tune(args, a: dict, fam, common: dict, susp: tuple, split: bool, step) -> dict:
    """The learned design, the device-only / suspension-only split, the speed sweep and the time-domain tuning."""
    car, tune, bnd, constraints = a["car"], a["tune"], a["bounds"], a["constraints"]
    r = option("--bound", optimize, args.mu, tune=tune, bounds=bnd or None, **common)
    _check_passive(args, car, r.passive.metrics)
    out = {"car": car, "r": r, "designs": [r.passive, r.formula, r.design], "names": ["passive", "formula", "learned"],
           "extra_json": {}, "retuned": {}}
    if split:
        step("TMD only")
        r_tmd = optimize(args.mu, tune=tuple(v for v in tune if v not in susp),
                         bounds={k: v for k, v in bnd.items() if k not in susp} or None, **common)
        step("suspension only")
        r_sus = optimize(0.0, tune=susp, bounds={k: v for k, v in bnd.items() if k in susp} or None,
                         **dict(common, objective=without_stroke(args.objective, fam), tmd=None,
                                constraints=tuple(c for c in constraints if c.metric != "stroke")))
        out["designs"] = [r.passive, r.formula, r_tmd.design, r_sus.design, r.design]
        out["names"] = ["passive", "formula", "TMD only", "susp. only", "learned"]
        out["extra_json"] = {"learned_tmd_only": result_json(r_tmd), "learned_suspension_only": result_json(r_sus)}
        out["retuned"] = {b: r_sus for b, rt in fam.retunes.items() if tuple(rt.tune) == susp}
    out["sweep"] = []
    for v in a["speeds"]:
        step(f"speed {v:g} m/s")
        out["sweep"].append(optimize(args.mu, tune=tune, bounds=bnd or None, **dict(common, road=a["road"]._replace(speed=v))))
    if a["measured"] is not None:
        step(f"time-domain tuning on the profile ({args.td_starts} starts)")
        out["td"] = optimize(args.mu, tune=tune, bounds=bnd or None, **dict(common, road=a["profile"],
                             starts=args.td_starts))
    return out


def _fixed_tmd(args, fam, car):
    """The vehicle file's fixed TMD stiffness / damping (for what is not tuned), else None (the formula's)."""
    t = args.vehicle.tmd
    if "k" not in t and "c" not in t:
        return None
    f = fam.formula(args.mu, car)
    return f._replace(k=t.get("k", float(f.k)), c=t.get("c", float(f.c)))


def _difference(args, a: dict, s: dict, fam) -> dict:
    """Both learned designs evaluated on both inputs: the fitted PSD and the measured profile."""
    prof, road = a["profile"], a["road"]
    out = {}
    for name, r in (("fitted_psd", s["r"]), ("time_domain", s["td"])):
        d = r.design
        on_psd = fam.design_metrics(d.car, d.tmd, road)
        on_prof = fam.design_metrics(d.car, d.tmd, prof)
        out[f"learned_on_{name}"] = {
            "params": dict(r.params),
            "on_fitted_psd": {"acc_improvement_pct": 100 * (1 - on_psd["acc"] / s["r"].passive.metrics["acc"]),
                              "metrics": {f"{k}_rms": v for k, v in on_psd.items()}},
            "on_profile": {"acc_improvement_pct": 100 * (1 - on_prof["acc"] / s["td"].passive.metrics["acc"]),
                           "sws_over_passive": on_prof["sws"] / s["td"].passive.metrics["sws"],
                           "dtl_over_passive": on_prof["dtl"] / s["td"].passive.metrics["dtl"],
                           "metrics": {f"{k}_rms": v for k, v in on_prof.items() if k != "stroke"}},
        }
    return out


def _sweep_json(results) -> list:
    """Speed-sweep rows: speed, delay and the tuned values with the metrics."""
    return [{"speed": r.speed, "delay_s": r.delay, "status": r.status, "params": r.params,
             "tmd_freq_hz": tmd_ratios(r.design.tmd)[0], "learned": design_json(r.design)["metrics"],
             "passive": design_json(r.passive)["metrics"]} for r in results]


def _json(args, a: dict, s: dict, fam) -> dict:
    r, car, tune, bnd = s["r"], s["car"], a["tune"], a["bounds"]
    defaults = fam.default_bounds(car, fam.device_mass(args.mu, car))
    config = {
        "model": fam.name, "mu": args.mu, "tune": list(tune), "objective": args.objective,
        "constraints": [str(c) for c in a["constraints"]],
        "bounds": {v: (list(bnd[v]) if v in bnd else list(defaults[v]) if defaults.get(v) is not None else None) for v in tune},
        "input": args.input, "road_class": args.road_class.upper(), "road": a["road_txt"], "speed": args.speed,
        "sine_amp": args.sine_amp, "sine_freq": args.sine_freq, "starts": args.starts, "seed": args.seed,
        "car": {k: float(v) for k, v in car._asdict().items()}, "gd0": args.gd0, "waviness": args.waviness,
        "road_file": args.road_file, "vehicle": vehicle_json(args.vehicle),
        "formula": fam.formula_text, "baselines": list(a["which"]),
    }
    learned = result_json(r)
    if r.delay is not None:
        learned["delay_s"] = r.delay
    out = {"schema": SCHEMA, "config": config, "passive": design_json(r.passive), "formula": design_json(r.formula),
           "learned": learned}
    out.update(s["extra_json"])
    if s["sweep"]:
        out["speed_sweep"] = _sweep_json(s["sweep"])
    if s["baselines"]:
        out["baselines"] = baselines_json(s["baselines"], r.constraints)
    shares = _shares(s, fam)
    if shares:
        out["share_of_lq_improvement"] = shares
    if a["measured"] is not None:
        td = s["td"]
        out["road_file"] = profile_json(a["measured"], args.speed)
        out["time_domain"] = {"dt_s": float(a["profile"].dt), "samples": int(a["profile"].n_samples),
                              "starts": args.td_starts, "passive": design_json(td.passive, with_stroke=False),
                              "formula": design_json(td.formula, with_stroke=False), "learned": result_json(td)}
        out["difference"] = s["difference"]
    return out


def _shares(s: dict, fam) -> dict:
    """``{column: share of the LQ limit's improvement}`` when the LQ limit was computed."""
    lq = s["baselines"].get("lq")
    if lq is None:
        return {}
    key = fam.active.objective
    p = s["r"].passive.metrics[key]
    cols = dict(zip(s["names"], s["designs"]))
    cols.update({b.label: b.design for b in s["baselines"].values()})
    return {n: share_of_limit(p, d.metrics[key], lq.metrics[key]) for n, d in cols.items() if d is not None}


def _short(fam, names) -> str:
    """``K_s`` for ``ks``: the table label without its unit."""
    return ", ".join(fam.label(v)[0].split(" (")[0] for v in names)


def _text(args, a: dict, s: dict, out: dict, fam) -> tuple:
    r, car, tune = s["r"], s["car"], a["tune"]
    designs, names = list(s["designs"]), list(s["names"])
    for b in s["baselines"].values():
        designs.append(b.design)
        names.append(b.label)
    opts = SolverOptions(**fam.solver)
    shares = out.get("share_of_lq_improvement")
    extra = [("share of LQ limit (%)", [100.0 * shares[n] if n in shares else None for n in names], ".1f")] if shares else []
    m_tmd = fam.device_mass(args.mu, car)
    delay = f"; rear road delayed {1e3 * r.delay:.1f} ms" if r.delay else ""
    lines = [
        f"tmdopt.optimize: {args.vehicle.name} {fam.name.replace('_', ' ')} + TMD, mu = {args.mu:g} (m_TMD = {m_tmd:.2f} kg); "
        f"{a['road_txt']}{delay}",
        f"vehicle: {vehicle_text(args.vehicle, car)}",
        f"objective: {args.objective} (RMS / passive); constraints: "
        + (", ".join(f"{c} ({b:.6g} {fam.units[c.metric]})" for c, b in r.constraints) or "none"),
        f"tuned: {', '.join(tune)}; {args.starts} starts (seed {args.seed}); augmented Lagrangian + L-BFGS, "
        f"KKT tol {opts.ctol:g}, feasibility tol {opts.feas_tol:g}",
        "",
        table(designs, names, r.constraints, extra),
        "",
        f"learned: {r.status}; {r.iterations} outer / {r.inner_iterations} L-BFGS iterations; objective {r.objective:.10f}; "
        f"active constraints: {', '.join(k for k, v in out['learned']['constraints'].items() if v['active']) or 'none'}"
        + (f"; ON BOUND: {', '.join(r.at_bound)}" if r.at_bound else ""),
    ]
    st = out["learned"]["starts"]
    lines.append(f"starts: {st['converged']}/{args.starts} converged, {st['feasible']}/{args.starts} feasible; "
                 "distinct end points (best first):")
    for d in st["optima"][:8]:
        desc = ", ".join(f"{k}={v:.6g}" for k, v in d["params"].items())
        ft = f"f_TMD {fmt(d['tmd_freq_hz'], '.3f')} Hz zeta {fmt(d['tmd_zeta'], '.3f')}; " if "tmd_freq_hz" in d else ""
        lines.append(f"  {d['count']:3d} x objective {d['objective']:.8f}  {ft}{desc}  "
                     f"{'feasible' if d['feasible'] else 'INFEASIBLE'}{'' if d['converged'] else ', not converged'}")
    if len(st["optima"]) > 8:
        lines.append(f"  ... {len(st['optima']) - 8} more (see --json)")
    if s["sweep"]:
        lines += _sweep_text(s["sweep"], fam)
    bases = s["baselines"]
    for n, b in bases.items():
        if n in fam.retunes:
            lines.append(f"baseline {'+'.join(fam.retunes[n].tune)} retuned (no TMD): {b.result.status}; objective "
                         f"{b.result.objective:.10f} vs learned TMD {r.objective:.10f}")
    if "tmd_retune" in bases:
        b = bases["tmd_retune"]
        lines.append(f"baseline TMD+retune: {b.result.status}; objective {b.result.objective:.10f}")
    for n, b in bases.items():
        if b.params and n not in fam.retunes and n != "tmd_retune":
            lines.append(f"baseline {b.label}: " + ", ".join(f"{k}={v:.6g}" for k, v in b.params.items())
                         + ("" if b.feasible else " (INFEASIBLE)"))
    at = [f"{b.label}: {', '.join(b.result.at_bound)}" for b in bases.values() if b.result is not None and b.result.at_bound]
    if at:
        lines.append("at a bound: " + "; ".join(at))
    und = undetermined_text({b.label: b.result for b in bases.values()})
    if und:
        lines.append(und)
    if "lq" in bases and fam.active.body_constraints:
        lines.append(f"LQ rows: also {', '.join(fam.active.body_constraints)} <= passive (without them the optimum "
                     "pivots the body about the seat); a column that exceeds passive there lies outside their feasible set.")
    if "lq" in a["which"] and "lq" not in bases:
        lines.append(f"LQ limit not shown: it is computed for the {fam.active.objective} objective on a random (waviness 2) "
                     "road only")
    if not any(n in fam.retunes for n in bases) and not any(v in fam.params(car, None) for v in tune) and fam.retunes:
        first, *rest = fam.retunes.values()
        more = [v for rt in rest for v in rt.tune if v not in first.tune]
        what = _short(fam, first.tune) + (f" (and {_short(fam, dict.fromkeys(more))})" if more else "")
        lines.append(f"fair baseline not shown: the passive car with {what} retuned alone under the same "
                     f"constraints; add it with --baselines {first.name} (one more compile; all: every alternative)")
    if a["measured"] is not None:
        lines += ["", _td_text(args, a, s)]
    return "\n".join(lines), designs, names


def _sweep_text(sweep, fam) -> list:
    key = fam.default_objective
    lines = ["speed sweep (re-tuned at each speed):",
             f"{'V m/s':>7}{'delay ms':>10}{'f_tmd Hz':>10}{'zeta':>8}{key + '/pass.':>16}  tuned values; status"]
    for q in sweep:
        f, z = tmd_ratios(q.design.tmd)
        delay = "-" if q.delay is None else f"{q.delay * 1e3:.1f}"
        lines.append(f"{q.speed:>7g}{delay:>10}{f:>10.3f}{z:>8.3f}{q.design.metrics[key] / q.passive.metrics[key]:>16.4f}  "
                     + ", ".join(f"{k}={v:.6g}" for k, v in q.params.items()) + f"; {q.status}")
    return lines


def _td_text(args, a: dict, s: dict) -> str:
    """(b) the time-domain tuning on the measured profile, and the difference between (a) and (b)."""
    td, prof = s["td"], a["profile"]
    lines = [
        profile_text(a["measured"], args.speed), "",
        f"(b) tuned on the measured profile itself, time domain: {prof.n_samples} samples at dt = {float(prof.dt):.4g} s "
        f"(exact ZOH on the road velocity), {args.td_starts} starts; learned: {td.status}; objective {td.objective:.10f}",
        "    (the TMD stroke is not simulated in the time domain: shown as nan)",
        table([td.passive, td.formula, td.design], ["passive", "formula", "learned"], td.constraints), "",
        "difference between (a) tuned on the fitted PSD and (b) tuned on the profile (acc improvement over passive, %):",
        f"{'':<26}{'on fitted PSD':>15}{'on profile':>12}{'SWS/passive':>13}{'DTL/passive':>13}   params",
    ]
    for key, label in (("learned_on_fitted_psd", "(a) learned on fitted PSD"), ("learned_on_time_domain", "(b) learned on profile")):
        d = s["difference"][key]
        p = d["on_profile"]
        lines.append(f"{label:<26}{d['on_fitted_psd']['acc_improvement_pct']:>15.2f}{p['acc_improvement_pct']:>12.2f}"
                     f"{p['sws_over_passive']:>13.4f}{p['dtl_over_passive']:>13.4f}   "
                     + ", ".join(f"{k}={v:.6g}" for k, v in d["params"].items()))
    lines.append("(SWS/DTL over passive: on the profile; above 1 breaks the default constraints there)")
    return "\n".join(lines)


def _body(args) -> int:
    fam = family_of(args.model)
    args.mu = fam.default_mu if args.mu is None else args.mu
    args.starts = fam.default_starts if args.starts is None else args.starts
    args.objective = fam.default_objective if args.objective is None else args.objective
    a = _checked_args(args, fam)
    s = _solve_all(args, a, fam)
    if a["measured"] is not None:
        s["difference"] = _difference(args, a, s, fam)
    out = _json(args, a, s, fam)
    text, designs, names = _text(args, a, s, out, fam)
    emit_json(args.json, out, text)
    if not math.isfinite(s["r"].objective):
        print(f"{PROG}: no finite result: the learned design's objective is {s['r'].objective} (see the table)",
              file=sys.stderr)
        return 1
    if args.plot:
        _plot(args.plot, s, designs, names, a["road"])
    if args.ride_plot:
        x, y, c = fam.constraints[0], fam.default_objective, fam.constraints[-1]
        labels = tuple(fam.label(m)[3] for m in (x, y, c))
        plot_ride_diagram(args.ride_plot, [(n, d.metrics) for d, n in zip(designs, names)], s["r"].passive.metrics,
                          x, y, c, labels)
    if args.plan_plot:
        outline, wheels, seat = fam.plan(s["car"])
        marks = {"seat": seat}
        for d, n in zip(designs, names):
            if d.tmd is not None and hasattr(d.tmd, "y"):
                marks[f"{n} TMD"] = (float(d.tmd.s), float(d.tmd.y))
        plot_plan_view(args.plan_plot, outline, wheels, marks, title=f"{fam.name.replace('_', ' ')}, top view")
    return 0


def _plot(path: str, s: dict, designs: list, names: list, road) -> None:
    f = np.logspace(np.log10(0.3), np.log10(40.0), 400)
    plants = {b.label: (b.plant, b.plant_params) for b in s["baselines"].values()}
    curves = []
    speed = float(road.speed) if isinstance(road, RoadPSD) else None
    for d, n in zip(designs, names):
        plant, params = plants.get(n) or plant_of(d)
        curves.append((n, plant, road_transmissibility(plant, params, f, speed if plant.wheelbase else None)))
    plot_transmissibility(path, curves, s["car"], f, speed if s["r"].delay else None)
