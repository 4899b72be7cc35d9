"""``tmdopt table`` (also ``python -m tmdopt`` with no command): the paper's TMD tuning (Table 3) and its H2 ride metrics.

For the paper's quarter car on an ISO 8608 class C road (geometric-mean
Gd(n0) = 256e-6 m³, waviness 2) at 20 m/s, prints the TMD of Eq. 11 with
C_TMD = 0.2 sqrt(M K) for mu = 2/5/10/20 % and the analytic RMS of body
acceleration, suspension working space and dynamic tire load, passive vs TMD.
"""

from __future__ import annotations

import argparse

import tmdopt
from tmdopt.cli.common import CliError, add_road_options, add_vehicle_options, road_from_args, run_with_vehicle
from tmdopt.files.vehicles import vehicle_text
from tmdopt.reports.report import fmt

PROG = "python -m tmdopt"


def table(road_class: str = "C", speed: float = 20.0, mus=(0.02, 0.05, 0.10, 0.20), car=None, road=None,
          title: str | None = None) -> str:
    """The table: Eq. 11 TMDs of mass ratios ``mus`` on ``car`` (default the paper's) and ``road``
    (default ISO 8608 ``road_class`` at ``speed``; any waviness: band-limited RMS)."""
    car = tmdopt.QuarterCar.paper() if car is None else car
    road = tmdopt.ISO8608(road_class, speed=speed) if road is None else road
    passive = tmdopt.metrics_of(car, None, road)
    bad = {k: v for k, v in passive.items() if k in ("acc", "sws", "dtl") and not v < float("inf")}
    if bad:
        raise ValueError(f"car: the passive car's RMS is not finite ({', '.join(f'{k} {v:g}' for k, v in bad.items())}): "
                         "its values are out of a numerically sane range")
    lines = [
        title or (f"Quarter car (paper Table 1) + TMD on the body, ISO 8608 class {road_class} "
                  f"(Gd(n0) = {road.gd0 * 1e6:g}e-6 m^3, w = 2) at {speed:g} m/s; analytic H2 RMS."),
        "TMD: Eq. 11 stiffness, C_TMD = 0.2*sqrt(M_TMD*K_TMD) (damping ratio 0.1).",
        "",
        f"{'mu':>5} {'M_TMD kg':>9} {'K_TMD N/m':>10} {'C_TMD Ns/m':>11} {'f_TMD Hz':>9} "
        f"{'acc m/s2':>9} {'(%)':>6} {'SWS mm':>8} {'(%)':>6} {'DTL N':>8} {'(%)':>6}",
        f"{'0':>5} {'-':>9} {'-':>10} {'-':>11} {'-':>9} {fmt(passive['acc'], '.4f'):>9} {'':>6} "
        f"{fmt(1e3 * passive['sws'], '.3f'):>8} {'':>6} {fmt(passive['dtl'], '.1f'):>8} {'':>6}",
    ]
    for mu in mus:
        tmd = tmdopt.paper_tmd(mu, car)
        m = tmdopt.metrics_of(car, tmd, road)
        imp = {k: 100.0 * (1.0 - m[k] / passive[k]) for k in ("acc", "sws", "dtl")}
        lines.append(  # fmt: fixed digits, %g from 1e9 on (never hundreds of digits)
            f"{mu:5.2f} {fmt(float(tmd.m), '.2f'):>9} {fmt(float(tmd.k), '.1f'):>10} {fmt(float(tmd.c), '.2f'):>11} "
            f"{fmt(float(tmd.freq_hz), '.3f'):>9} {fmt(m['acc'], '.4f'):>9} {imp['acc']:6.2f} "
            f"{fmt(1e3 * m['sws'], '.3f'):>8} {imp['sws']:6.2f} {fmt(m['dtl'], '.1f'):>8} {imp['dtl']:6.2f}"
        )
    lines.append("")
    lines.append("(%) = RMS reduction against the passive car (positive = better).")
    return "\n".join(lines)


def main(argv=None) -> int:
    """CLI entry point: ``python -m tmdopt [--car NAME|PATH] [--set K=V] [--road-class C] [--speed 20]``."""
    ap = argparse.ArgumentParser(prog=PROG, description="The paper's TMD tuning (Table 3) and its H2 ride metrics, passive vs TMD.")
    add_vehicle_options(ap)
    add_road_options(ap)
    return run_with_vehicle(PROG, ap, _body, argv)


def _body(args) -> int:
    road, road_txt = road_from_args(args)  # validates the road options (CliError naming the option)
    v = args.vehicle
    if v.name == "paper_car" and not v.overrides and road_txt.endswith("exact H2 RMS"):
        print(table(args.road_class, args.speed, road=road))
        return 0
    title = f"Quarter car {vehicle_text(v)}\n+ TMD on the body, {road_txt}."
    print(table(args.road_class, args.speed, car=v.car, road=road, title=title))
    return 0

