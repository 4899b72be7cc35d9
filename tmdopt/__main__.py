"""``python -m tmdopt``: the paper's TMD tuning (Table 3) and its H2 ride metrics.

For the paper's quarter car on an ISO 8608 class C road (geometric-mean
Gd(n0) = 256e-6 m³, waviness 2) at 20 m/s, prints the TMD of Eq. 11 with
C_TMD = 0.2 sqrt(M K) for mu = 2/5/10/20 % and the analytic RMS of body
acceleration, suspension working space and dynamic tire load, passive vs TMD.
"""

from __future__ import annotations

import argparse
import sys

import tmdopt
from tmdopt.cli import add_road_options, road_from_args, run

PROG = "python -m tmdopt"


def table(road_class: str = "C", speed: float = 20.0, mus=(0.02, 0.05, 0.10, 0.20)) -> str:
    car = tmdopt.QuarterCar.paper()
    road = tmdopt.ISO8608(road_class, speed=speed)
    passive = tmdopt.h2_metrics(car, None, road)
    lines = [
        f"Quarter car (paper Table 1) + TMD on the body, ISO 8608 class {road_class} "
        f"(Gd(n0) = {road.gd0 * 1e6:g}e-6 m^3, w = 2) at {speed:g} m/s; analytic H2 RMS.",
        "TMD: Eq. 11 stiffness, C_TMD = 0.2*sqrt(M_TMD*K_TMD) (damping ratio 0.1).",
        "",
        f"{'mu':>5} {'M_TMD kg':>9} {'K_TMD N/m':>10} {'C_TMD Ns/m':>11} {'f_TMD Hz':>9} "
        f"{'acc m/s2':>9} {'(%)':>6} {'SWS mm':>8} {'(%)':>6} {'DTL N':>8} {'(%)':>6}",
        f"{'0':>5} {'-':>9} {'-':>10} {'-':>11} {'-':>9} {float(passive.acc):9.4f} {'':>6} "
        f"{1e3 * float(passive.sws):8.3f} {'':>6} {float(passive.dtl):8.1f} {'':>6}",
    ]
    for mu in mus:
        tmd = tmdopt.paper_tmd(mu, car)
        m = tmdopt.h2_metrics(car, tmd, road)
        imp = tmdopt.improvement(passive, m)
        lines.append(
            f"{mu:5.2f} {float(tmd.m):9.2f} {float(tmd.k):10.1f} {float(tmd.c):11.2f} {float(tmd.freq_hz):9.3f} "
            f"{float(m.acc):9.4f} {float(imp.acc):6.2f} {1e3 * float(m.sws):8.3f} {float(imp.sws):6.2f} "
            f"{float(m.dtl):8.1f} {float(imp.dtl):6.2f}"
        )
    lines.append("")
    lines.append("(%) = RMS reduction against the passive car (positive = better).")
    return "\n".join(lines)


def main(argv=None) -> int:
    """CLI entry point: ``python -m tmdopt [--road-class C] [--speed 20]``. Returns the exit code."""
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    add_road_options(ap)
    return run(PROG, ap, _body, argv)


def _body(args) -> int:
    road_from_args(args)  # validates --road-class / --speed (CliError naming the option)
    print(table(args.road_class, args.speed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
