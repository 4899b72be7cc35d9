"""``python -m tmdopt.optimize``: tune a TMD (and optionally the suspension) and compare
passive | formula | learned | fair baselines, as a table, JSON and a figure."""

from __future__ import annotations

import argparse
import math

from tmdopt.devices.baselines import RETUNE, baselines, design_plant, parse_baselines, share_of_limit, without_stroke
from tmdopt.cli.common import (CliError, add_json_option, add_road_options, add_vehicle_options, check_distinct_outputs,
                               check_writable, emit_json, option, parse_bound, road_from_args, run_with_vehicle,
                               vehicle_input)
from tmdopt.cli.half_car import body as half_car_body
from tmdopt.cli.road import add_profile_options, profile_from_args, profile_json, profile_text
from tmdopt.roads.measured import time_profile
from tmdopt.models.quarter_car import TMD, QuarterCar
from tmdopt.tuning.optimize import optimize
from tmdopt.models.plant import metrics_of
from tmdopt.tuning.problem import profile_step_limit
from tmdopt.models.families import family_of, quarter_car_default_bounds
from tmdopt.tuning.optimize import problem_of
from tmdopt.tuning.starts import MAX_STARTS
from tmdopt.tuning.spec import PASSIVE_CONSTRAINTS, Constraint, canonical_tune, parse_objective, resolve_bounds
from tmdopt.models.plant import METRICS, UNITS
from tmdopt.models.plant import road_transmissibility
from tmdopt.reports.report import (SCHEMA, baseline_json, design_json, device_json, plot_ride_diagram, plot_transmissibility,
                           result_json, table, undetermined_text)
from tmdopt.tuning.solver import SolverOptions
from tmdopt.models.formulas import paper_tmd
from tmdopt.files.vehicles import vehicle_json, vehicle_text
import tmdopt.tuning.problem

__all__ = ["PROG", "TD_MAX_SAMPLES", "main", "parse_objective_names", "parser"]

PROG = "python -m tmdopt.optimize"

TD_MAX_SAMPLES = 200_000
"""Most time steps of the --road-file time-domain tuning (each start simulates them at every evaluation)."""


def parser() -> argparse.ArgumentParser:
    """The command's argument parser."""
    ap = argparse.ArgumentParser(
        prog=PROG,
        description="Gradient-tune a TMD (and optionally the suspension) of a quarter car (default the paper's); "
        "compare passive | formula (Eq. 11, delta = 0.2) | learned.",
    )
    add_vehicle_options(ap)
    ap.add_argument("--mu", type=float, default=0.2, help="TMD mass ratio m_TMD/M_b (default 0.2)")
    ap.add_argument("--model", choices=("quarter_car", "half_car"), default="quarter_car",
                    help="quarter_car (default) or half_car (body pitch, rear road delayed by the wheelbase, the TMD's "
                    "position tuned; tmdopt.HalfCar.example())")
    ap.add_argument("--tune", default=None, help="comma list from k_tmd,c_tmd,ks,cb (default k_tmd,c_tmd); half car: "
                    "from k_tmd,c_tmd,s_tmd,ks_front,ks_rear,cb_front,cb_rear (default k_tmd,c_tmd,s_tmd)")
    ap.add_argument("--objective", default=None, help="metric or weights over passive-normalised RMS (default acc; "
                    "half car seat_acc, the body at the seat: its acc is at the CG), e.g. acc or "
                    "acc=1,sws=0.5 (metrics: acc, sws, dtl, stroke, wk_acc)")
    ap.add_argument("--constraint", action="append", default=None,
                    help="METRIC<=BOUND, repeatable; BOUND a number (SI), 'passive' or 'F*passive'; 'none' for none "
                    "(default: sws<=passive and dtl<=passive)")
    ap.add_argument("--bound", action="append", default=[], help="NAME=LO:HI box bound in SI units, repeatable "
                    "(default: tmdopt.models.families.quarter_car_default_bounds)")
    add_road_options(ap, sine=True)
    add_profile_options(ap, file_option=True)
    ap.add_argument("--td-starts", type=int, default=8, help="--road-file: starts of the time-domain tuning (default 8)")
    ap.add_argument("--td-dt", type=float, default=None, metavar="S",
                    help="--road-file: time step of the time-domain tuning, s (default: the profile's own spacing / speed, or "
                    "finer where the tuning box has faster modes: dt * max|eig| <= 1 over the box)")
    ap.add_argument("--starts", type=int, default=None, help="number of multi-start points (default 64; half car 16)")
    ap.add_argument("--speeds", default=None, metavar="V1,V2,...",
                    help="half car: also re-tune at each of these speeds, m/s (the speed sweep)")
    ap.add_argument("--seed", type=int, default=0, help="seed shifting the start points (default 0)")
    add_json_option(ap)
    ap.add_argument("--plot", default=None, metavar="PATH", help="write a PNG of the transmissibilities |H(f)| road -> "
                    "body acceleration, SWS, DTL of every column, with the quarter car's invariant points marked")
    ap.add_argument("--ride-plot", default=None, metavar="PATH", help="write a PNG ride diagram (acc vs SWS, colour DTL) "
                    "of every column")
    ap.add_argument("--baselines", default=None,
                    help="fair baselines (extra columns and JSON 'baselines'): comma list from rigid (the TMD mass added "
                    "rigidly to the body; free), ks (passive car, K_s retuned alone for the same objective under the same "
                    "constraints; one more compile), ks_cb (K_s and C_b retuned), tmd_retune (TMD and K_s, C_b together), isd "
                    "(parallel inerter suspension), isd_series (inerter and damper in series, parallel to K_s, C_b), tmdi (TMD-inerter), skyhook (ideal skyhook damper), lq (the LQ limit of an "
                    "active suspension; acc objective on a random road; adds the row 'share of the LQ limit's improvement'), "
                    "lq_mass (the LQ limit on the car carrying the TMD mass rigidly), "
                    "'all' (every one: several compiles, ~3 min cold), or 'none' (default rigid). With --model half_car: "
                    "retune, tmd_retune, isd, skyhook, lq, lq_mass, all or none (default none)")
    return ap


def main(argv=None) -> int:
    """CLI entry point; returns the exit code (2 with one line on a user error)."""
    return run_with_vehicle(PROG, parser(), _body, argv)


def _checked_args(args) -> dict:
    """Every option checked before any computation."""
    if not (math.isfinite(args.mu) and 0 < args.mu < 10):
        raise CliError(f"--mu: must be > 0 and < 10, got {args.mu!r}")
    if not 1 <= args.starts <= MAX_STARTS:
        raise CliError(f"--starts: must be in [1, {MAX_STARTS}] (MAX_STARTS), got {args.starts!r}")
    if args.seed < 0:
        raise CliError(f"--seed: must be >= 0, got {args.seed!r}")
    if args.speeds is not None:
        raise CliError("--speeds: only with --model half_car")
    tune = option("--tune", canonical_tune, args.tune or "k_tmd,c_tmd", True)
    option("--objective", parse_objective, args.objective)
    cons_txt = args.constraint if args.constraint is not None else [str(c) for c in PASSIVE_CONSTRAINTS]
    if any(c.strip().lower() == "none" for c in cons_txt):
        if len(cons_txt) > 1:
            raise CliError(f"--constraint: 'none' cannot be combined with others, got {cons_txt!r}")
        cons_txt = []
    constraints = tuple(option("--constraint", Constraint.parse, c) for c in cons_txt)
    bounds = dict(option("--bound", parse_bound, b) for b in args.bound)
    extra = [k for k in bounds if k not in tune]
    if extra:
        raise CliError(f"--bound: {extra[0]!r} is not tuned (--tune {','.join(tune)})")
    car = QuarterCar.paper()
    option("--bound", resolve_bounds, bounds, tune, quarter_car_default_bounds(car, args.mu * float(car.mb)))
    road, road_txt = road_from_args(args)
    if args.json not in (None, "-"):
        check_writable("--json", args.json)
    if args.plot is not None:
        check_writable("--plot", args.plot)
    if args.ride_plot is not None:
        check_writable("--ride-plot", args.ride_plot)
    check_distinct_outputs([("--json", args.json), ("--plot", args.plot), ("--ride-plot", args.ride_plot)],
                           vehicle_input(args) + [("--road-file", args.road_file)])
    which = option("--baselines", parse_baselines, "rigid" if args.baselines is None else args.baselines)
    out = dict(tune=tune, constraints=constraints, bounds=bounds, road=road, road_txt=road_txt, which=which, measured=None)
    if args.road_file is not None:
        out.update(_checked_road_file(args, constraints))
    return out


def _checked_road_file(args, constraints) -> dict:
    """--road-file: the profile read and fitted, its time-domain input built and tried, before any tuning."""
    if args.input != "random":
        raise CliError("--road-file: cannot be combined with --input sine")
    used = set(option("--objective", parse_objective_names, args.objective)) | {c.metric for c in constraints}
    if used & {"stroke", "wk_acc"}:
        raise CliError(f"--road-file: the time-domain tuning has no {'/'.join(sorted(used & {'stroke', 'wk_acc'}))} "
                       "(objective and constraints: acc, sws, dtl)")
    if args.td_starts < 1:
        raise CliError(f"--td-starts: must be >= 1, got {args.td_starts!r}")
    m = profile_from_args(args.road_file, args)
    road = m["fit"].road(args.speed)
    td_dt = args.td_dt
    if td_dt is None:  # the profile's own spacing, or finer where the tuning box needs it
        td_dt = min(float(m["profile"].dx) / args.speed, 0.99 * _td_step_limit(args, constraints, road))
        td_dt = None if td_dt == float(m["profile"].dx) / args.speed else td_dt
    prof = option("--td-dt", time_profile, m["profile"], args.speed, td_dt)
    if prof.n_samples > TD_MAX_SAMPLES:
        raise CliError(f"--road-file: the time-domain tuning takes at most {TD_MAX_SAMPLES} samples, this profile at "
                       f"{args.speed:g} m/s gives {prof.n_samples}; pass a larger --td-dt or a shorter record")
    metrics_of(args.vehicle.car, None, prof)  # dt too coarse for the car: exit 2 now
    fit = m["fit"]
    how = ("exact H2 RMS" if fit.waviness == 2.0 else
           f"band-limited RMS over {fit.band[0]:g}-{fit.band[1]:g} cycles/m by quadrature")
    txt = (f"(a) tuned on the PSD fitted to {args.road_file}: Gd(n0) = {fit.gd0 * 1e6:.4g}e-6 m^3, w = {fit.waviness:.3f} (class "
           f"{fit.road_class}) at {args.speed:g} m/s; {how}")
    return dict(road=road, road_txt=txt, measured=m, profile=prof)


def _td_step_limit(args, constraints, road) -> float:
    """The largest time step the time-domain tuning's box allows (:func:`tmdopt.tuning.problem.profile_step_limit`)."""
    tune = canonical_tune(args.tune or "k_tmd,c_tmd", True)
    problem, _ = problem_of(args.mu, args.vehicle.car, road, tune=tune, constraints=constraints,
                                     bounds=dict(parse_bound(b) for b in args.bound) or None, starts=args.td_starts,
                                     seed=args.seed)
    params = {k: float(v) for k, v in problem.data["params"].items()}
    return profile_step_limit(problem.structure.plant, params, problem.tune, problem.bounds, problem.x0)[0]


def parse_objective_names(text) -> list:
    """Metric names with a positive weight in an objective text."""
    w = parse_objective(text)
    return [m for m, v in zip(METRICS, w) if v > 0]


def _solve_all(args, a: dict) -> dict:
    """The learned design, the TMD-only / suspension-only split, and the fair baselines."""
    car = args.vehicle.car
    tune, bnd, constraints = a["tune"], a["bounds"], a["constraints"]
    common = dict(car=car, road=a["road"], objective=args.objective, constraints=constraints, starts=args.starts,
                  seed=args.seed, tmd=_fixed_tmd(args))
    r = optimize(args.mu, tune=tune, bounds=bnd or None, **common)
    susp = tuple(v for v in tune if v in ("ks", "cb"))
    out = {"car": car, "r": r, "designs": [r.passive, r.formula, r.design], "names": ["passive", "formula", "learned"],
           "extra_json": {}, "retuned": {}}
    if susp and any(v in tune for v in ("k_tmd", "c_tmd")):
        r_tmd = optimize(args.mu, tune=tuple(v for v in tune if v not in susp),
                         bounds={k: v for k, v in bnd.items() if k not in susp} or None, **common)
        r_sus = optimize(0.0, tune=susp, bounds={k: v for k, v in bnd.items() if k in susp} or None,
                         **dict(common, objective=without_stroke(args.objective),
                                constraints=tuple(c for c in constraints if c.metric != "stroke")))
        out["designs"] = [r.passive, r.formula, r_tmd.design, r_sus.design, r.design]
        out["names"] = ["passive", "formula", "TMD only", "susp. only", "learned"]
        out["extra_json"] = {"learned_tmd_only": result_json(r_tmd), "learned_suspension_only": result_json(r_sus)}
        out["retuned"] = {b: r_sus for b in ("ks", "ks_cb") if tuple(RETUNE[b]) == susp}
    # each passive retune is one more compiled problem (~5-10 s cold on 2 cores): opt-in
    out["baselines"] = baselines(args.mu, car, a["road"], which=a["which"], objective=args.objective,
                                 constraints=constraints, starts=min(args.starts, 16), seed=args.seed, result=r,
                                 retuned=out["retuned"])
    if a["measured"] is not None:
        out["td"] = optimize(args.mu, tune=tune, bounds=bnd or None, **dict(common, road=a["profile"],
                             starts=args.td_starts))
    return out


def _fixed_tmd(args):
    """The vehicle file's fixed TMD stiffness / damping (for what is not tuned), else None (the formula's)."""
    t = args.vehicle.tmd
    if "k" not in t and "c" not in t:
        return None
    car = args.vehicle.car
    f = paper_tmd(args.mu, car)
    return TMD(args.mu * float(car.mb), t.get("k", float(f.k)), t.get("c", float(f.c)))


def _difference(args, a: dict, s: dict) -> dict:
    """Both learned designs evaluated on both inputs: the fitted PSD and the measured profile."""
    prof, road = a["profile"], a["road"]
    out = {}
    for name, r in (("fitted_psd", s["r"]), ("time_domain", s["td"])):
        d = r.design
        on_psd = metrics_of(d.car, d.tmd, road)
        on_prof = metrics_of(d.car, d.tmd, prof)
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


def _json(args, a: dict, s: dict) -> dict:
    r, car, tune, bnd = s["r"], s["car"], a["tune"], a["bounds"]
    config = {
        "mu": args.mu, "tune": list(tune), "objective": args.objective, "constraints": [str(c) for c in a["constraints"]],
        "bounds": {v: list(quarter_car_default_bounds(car, args.mu * float(car.mb))[v]) if v not in bnd else list(bnd[v]) for v in tune},
        "input": args.input, "road_class": args.road_class.upper(), "speed": args.speed, "sine_amp": args.sine_amp,
        "sine_freq": args.sine_freq, "starts": args.starts, "seed": args.seed, "car": {k: float(v) for k, v in car._asdict().items()},
        "gd0": args.gd0, "waviness": args.waviness, "road_file": args.road_file, "vehicle": vehicle_json(args.vehicle),
        "formula": "Eq. 11 stiffness, C_TMD = 0.2 sqrt(M_TMD K_TMD)", "baselines": list(a["which"]),
    }
    out = {"schema": SCHEMA, "config": config, "passive": design_json(r.passive), "formula": design_json(r.formula),
           "learned": result_json(r)}
    out.update(s["extra_json"])
    base = {}
    keys = {"ks": "passive_retuned", "ks_cb": "passive_retuned_ks_cb", "tmd_retune": "tmd_retuned", "lq": "lq_limit",
            "lq_mass": "lq_limit_with_tmd_mass"}
    for name, b in s["baselines"].items():
        if b.result is None:
            base["rigid_mass"] = baseline_json(b.design, r.constraints, b.description)
        elif name in RETUNE or name == "tmd_retune":
            j = result_json(b.result)
            j["description"] = b.description
            base[keys[name]] = j
        else:
            base[keys.get(name, name)] = device_json(b, r.constraints)
    if base:
        out["baselines"] = base
    shares = _shares(s)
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


def _shares(s: dict) -> dict:
    """``{column: share of the LQ limit's acc improvement}`` when the LQ limit was computed."""
    lq = s["baselines"].get("lq")
    if lq is None:
        return {}
    p = s["r"].passive.metrics["acc"]
    cols = dict(zip(s["names"], s["designs"]))
    cols.update({b.label: b.design for b in s["baselines"].values()})
    return {n: share_of_limit(p, d.metrics["acc"], lq.design.metrics["acc"]) for n, d in cols.items() if d is not None}


def _text(args, a: dict, s: dict, out: dict) -> tuple:
    r, car, tune = s["r"], s["car"], a["tune"]
    designs, names = list(s["designs"]), list(s["names"])
    for b in s["baselines"].values():
        designs.append(b.design)
        names.append(b.label)
    opts = SolverOptions()
    shares = out.get("share_of_lq_improvement")
    extra = [("share of LQ limit (%)", [100.0 * shares[n] if n in shares else None for n in names], ".1f")] if shares else []
    lines = [
        f"tmdopt.optimize: {args.vehicle.name} quarter car + TMD, mu = {args.mu:g} (m_TMD = {args.mu * float(car.mb):.2f} kg); "
        f"{a['road_txt']}",
        f"vehicle: {vehicle_text(args.vehicle)}",
        f"objective: {args.objective} (RMS / passive); constraints: "
        + (", ".join(f"{c} ({b:.6g} {UNITS[c.metric]})" for c, b in r.constraints) or "none"),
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
        ft = f"f_TMD {d['tmd_freq_hz']:.3f} Hz zeta {d['tmd_zeta']:.3f}; " if "tmd_freq_hz" in d else ""
        lines.append(f"  {d['count']:3d} x objective {d['objective']:.8f}  {ft}{desc}  "
                     f"{'feasible' if d['feasible'] else 'INFEASIBLE'}{'' if d['converged'] else ', not converged'}")
    if len(st["optima"]) > 8:
        lines.append(f"  ... {len(st['optima']) - 8} more (see --json)")
    retunes = {n: b for n, b in s["baselines"].items() if n in RETUNE}
    for n, b in retunes.items():
        lines.append(f"baseline {'+'.join(RETUNE[n])} retuned (no TMD): {b.result.status}; objective "
                     f"{b.result.objective:.10f} vs learned TMD {r.objective:.10f}")
    if "tmd_retune" in s["baselines"]:
        b = s["baselines"]["tmd_retune"]
        lines.append(f"baseline TMD+retune: {b.result.status}; objective {b.result.objective:.10f}")
    for n, b in s["baselines"].items():
        if b.params and n not in retunes and n != "tmd_retune":
            lines.append(f"baseline {b.label}: " + ", ".join(f"{k}={v:.6g}" for k, v in b.params.items())
                         + ("" if b.feasible else " (INFEASIBLE)"))
    und = undetermined_text({b.label: b.result for b in s["baselines"].values()})
    if und:
        lines.append(und)
    if "lq" in a["which"] and "lq" not in s["baselines"]:
        lines.append("LQ limit not shown: it is computed for the acc objective on a random (waviness 2) road only")
    susp = any(v in tune for v in ("ks", "cb"))
    if not retunes and not susp:
        lines.append("fair baseline not shown: the passive car with K_s (and C_b) retuned alone under the same "
                     "constraints; add it with --baselines all (one more compile)")
    if a["measured"] is not None:
        lines += ["", _td_text(args, a, s)]
    return "\n".join(lines), designs, names


def _td_text(args, a: dict, s: dict) -> str:
    """(b) the time-domain tuning on the measured profile, and the difference between (a) and (b)."""
    td, prof = s["td"], a["profile"]
    lines = [
        profile_text(a["measured"], args.speed), "",
        f"(b) tuned on the measured profile itself, time domain: {prof.n_samples} samples at dt = {float(prof.dt):.4g} s "
        f"(exact ZOH on the road velocity), {args.td_starts} starts; learned: {td.status}; objective {td.objective:.10f}",
        "    (the TMD stroke is not simulated in the time domain: shown as 0)",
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
    if args.starts is None:
        args.starts = 16 if args.model == "half_car" else 64
    if args.objective is None:
        args.objective = family_of(args.model).default_objective
    if args.model == "half_car":
        return half_car_body(args)
    a = _checked_args(args)
    s = _solve_all(args, a)
    if a["measured"] is not None:
        s["difference"] = _difference(args, a, s)
    out = _json(args, a, s)
    text, designs, names = _text(args, a, s, out)
    emit_json(args.json, out, text)
    if args.plot:
        _plot(args.plot, s, designs, names)
    if args.ride_plot:
        plot_ride_diagram(args.ride_plot, [(n, d.metrics) for d, n in zip(designs, names)], s["r"].passive.metrics)
    return 0


def _plot(path: str, s: dict, designs: list, names: list) -> None:
    import numpy as np

    f = np.logspace(np.log10(0.3), np.log10(40.0), 400)
    plants = {b.label: (b.plant, b.plant_params) for b in s["baselines"].values()}
    curves = []
    for d, n in zip(designs, names):
        plant, params = plants.get(n) or design_plant(d)
        curves.append((n, road_transmissibility(plant, params, f)))
    plot_transmissibility(path, curves, s["car"], f)
