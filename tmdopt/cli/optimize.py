"""``python -m tmdopt.optimize``: tune a TMD (and optionally the suspension) and compare
passive | formula | learned | fair baselines, as a table, JSON and a figure."""

from __future__ import annotations

import argparse
import math

from tmdopt.baselines import RETUNE, baselines, parse_baselines, without_stroke
from tmdopt.cli.common import CliError, add_json_option, add_road_options, check_writable, emit_json, option, road_from_args, run
from tmdopt.models import QuarterCar
from tmdopt.optimize import optimize
from tmdopt.problem import (
    MAX_STARTS, PASSIVE_CONSTRAINTS, UNITS, Constraint, canonical_tune, default_bounds, parse_objective, resolve_bounds,
)
from tmdopt.report import SCHEMA, baseline_json, design_json, plot_designs, result_json, table
from tmdopt.solver import SolverOptions

__all__ = ["PROG", "main", "parser"]

PROG = "python -m tmdopt.optimize"


def parser() -> argparse.ArgumentParser:
    """The command's argument parser."""
    ap = argparse.ArgumentParser(
        prog=PROG,
        description="Gradient-tune a TMD (and optionally the suspension) of the paper's quarter car; "
        "compare passive | formula (Eq. 11, delta = 0.2) | learned.",
    )
    ap.add_argument("--mu", type=float, default=0.2, help="TMD mass ratio m_TMD/M_b (default 0.2)")
    ap.add_argument("--tune", default="k_tmd,c_tmd", help="comma list from k_tmd,c_tmd,ks,cb (default k_tmd,c_tmd)")
    ap.add_argument("--objective", default="acc", help="metric or weights over passive-normalised RMS, e.g. acc or "
                    "acc=1,sws=0.5 (metrics: acc, sws, dtl, stroke, wk_acc)")
    ap.add_argument("--constraint", action="append", default=None,
                    help="METRIC<=BOUND, repeatable; BOUND a number (SI), 'passive' or 'F*passive'; 'none' for none "
                    "(default: sws<=passive and dtl<=passive)")
    ap.add_argument("--bound", action="append", default=[], help="NAME=LO:HI box bound in SI units, repeatable "
                    "(default: tmdopt.default_bounds)")
    add_road_options(ap, sine=True)
    ap.add_argument("--starts", type=int, default=64, help="number of multi-start points (default 64)")
    ap.add_argument("--seed", type=int, default=0, help="seed shifting the start points (default 0)")
    add_json_option(ap)
    ap.add_argument("--plot", default=None, metavar="PATH", help="write a small PNG of the frequency responses")
    ap.add_argument("--baselines", default="rigid",
                    help="fair baselines (extra columns and JSON 'baselines'): comma list from rigid (the TMD mass added "
                    "rigidly to the body; free), ks (passive car, K_s retuned alone for the same objective under the same "
                    "constraints; one more compile), ks_cb (K_s and C_b retuned), 'all', or 'none' (default rigid)")
    return ap


def main(argv=None) -> int:
    """CLI entry point; returns the exit code (2 with one line on a user error)."""
    return run(PROG, parser(), _body, argv)


def parse_bound(text: str):
    """``"k_tmd=100:1e6"`` -> ``("k_tmd", (100.0, 1e6))``."""
    try:
        name, rng = text.split("=", 1)
        lo, hi = rng.split(":", 1)
        return name.strip(), (float(lo), float(hi))
    except ValueError:
        raise ValueError(f"expected NAME=LO:HI (e.g. k_tmd=100:1e6), got {text!r}") from None


def _checked_args(args) -> dict:
    """Every option checked before any computation."""
    if not (math.isfinite(args.mu) and 0 < args.mu < 10):
        raise CliError(f"--mu: must be > 0 and < 10, got {args.mu!r}")
    if not 1 <= args.starts <= MAX_STARTS:
        raise CliError(f"--starts: must be in [1, {MAX_STARTS}] (MAX_STARTS), got {args.starts!r}")
    if args.seed < 0:
        raise CliError(f"--seed: must be >= 0, got {args.seed!r}")
    tune = option("--tune", canonical_tune, args.tune, True)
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
    option("--bound", resolve_bounds, bounds, tune, default_bounds(car, args.mu * float(car.mb)))
    road, road_txt = road_from_args(args)
    if args.json not in (None, "-"):
        check_writable("--json", args.json)
    if args.plot is not None:
        check_writable("--plot", args.plot)
    which = option("--baselines", parse_baselines, args.baselines)
    return dict(tune=tune, constraints=constraints, bounds=bounds, road=road, road_txt=road_txt, which=which)


def _solve_all(args, a: dict) -> dict:
    """The learned design, the TMD-only / suspension-only split, and the fair baselines."""
    car = QuarterCar.paper()
    tune, bnd, constraints = a["tune"], a["bounds"], a["constraints"]
    common = dict(car=car, road=a["road"], objective=args.objective, constraints=constraints, starts=args.starts,
                  seed=args.seed)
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
    return out


def _json(args, a: dict, s: dict) -> dict:
    r, car, tune, bnd = s["r"], s["car"], a["tune"], a["bounds"]
    config = {
        "mu": args.mu, "tune": list(tune), "objective": args.objective, "constraints": [str(c) for c in a["constraints"]],
        "bounds": {v: list(default_bounds(car, args.mu * float(car.mb))[v]) if v not in bnd else list(bnd[v]) for v in tune},
        "input": args.input, "road_class": args.road_class.upper(), "speed": args.speed, "sine_amp": args.sine_amp,
        "sine_freq": args.sine_freq, "starts": args.starts, "seed": args.seed, "car": {k: float(v) for k, v in car._asdict().items()},
        "formula": "Eq. 11 stiffness, C_TMD = 0.2 sqrt(M_TMD K_TMD)", "baselines": list(a["which"]),
    }
    out = {"schema": SCHEMA, "config": config, "passive": design_json(r.passive), "formula": design_json(r.formula),
           "learned": result_json(r)}
    out.update(s["extra_json"])
    base = {}
    for name, b in s["baselines"].items():
        if b.result is None:
            base["rigid_mass"] = baseline_json(b.design, r.constraints, b.description)
        else:
            j = result_json(b.result)
            j["description"] = b.description
            base[{"ks": "passive_retuned", "ks_cb": "passive_retuned_ks_cb"}[name]] = j
    if base:
        out["baselines"] = base
    return out


def _text(args, a: dict, s: dict, out: dict) -> tuple:
    r, car, tune = s["r"], s["car"], a["tune"]
    designs, names = list(s["designs"]), list(s["names"])
    for b in s["baselines"].values():
        designs.append(b.design)
        names.append(b.label)
    opts = SolverOptions()
    lines = [
        f"tmdopt.optimize: paper quarter car + TMD, mu = {args.mu:g} (m_TMD = {args.mu * float(car.mb):.2f} kg); {a['road_txt']}",
        f"objective: {args.objective} (RMS / passive); constraints: "
        + (", ".join(f"{c} ({b:.6g} {UNITS[c.metric]})" for c, b in r.constraints) or "none"),
        f"tuned: {', '.join(tune)}; {args.starts} starts (seed {args.seed}); augmented Lagrangian + L-BFGS, "
        f"KKT tol {opts.ctol:g}, feasibility tol {opts.feas_tol:g}",
        "",
        table(designs, names, r.constraints),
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
    retunes = {n: b for n, b in s["baselines"].items() if b.result is not None}
    for n, b in retunes.items():
        lines.append(f"baseline {'+'.join(RETUNE[n])} retuned (no TMD): {b.result.status}; objective "
                     f"{b.result.objective:.10f} vs learned TMD {r.objective:.10f}")
    susp = any(v in tune for v in ("ks", "cb"))
    if not retunes and not susp:
        lines.append("fair baseline not shown: the passive car with K_s (and C_b) retuned alone under the same "
                     "constraints; add it with --baselines all (one more compile)")
    return "\n".join(lines), designs, names


def _body(args) -> int:
    a = _checked_args(args)
    s = _solve_all(args, a)
    out = _json(args, a, s)
    text, designs, names = _text(args, a, s, out)
    emit_json(args.json, out, text)
    if args.plot:
        plot_designs(args.plot, designs, names)
    return 0
