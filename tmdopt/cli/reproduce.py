"""``tmdopt reproduce`` (``python -m tmdopt.reproduce``): recompute the paper's tables and figures with
correct physics and write results/ (:mod:`tmdopt.reproduce.paper`, :mod:`tmdopt.reproduce.position`,
:mod:`tmdopt.reproduce.identification`)."""

from __future__ import annotations

import argparse

from tmdopt.cli.common import check_output_folder, run
from tmdopt.reproduce.identification import compute_coverage, write_coverage_report
from tmdopt.reproduce.position import POSITION_SPEEDS, compute_position, write_position_report
from tmdopt.reproduce.paper import compute
from tmdopt.reproduce.report import write_outputs

__all__ = ["PROG", "main"]

DESCRIPTION = "Every table and figure of the paper, recomputed with correct physics (and the half car's report)."

PROG = "python -m tmdopt.reproduce"


def main(argv=None) -> int:
    """CLI entry point: ``python -m tmdopt.reproduce [--out DIR] [--quick]``. Returns the exit code."""
    ap = argparse.ArgumentParser(prog=PROG, description=DESCRIPTION)
    ap.add_argument("--out", default="results", help="output folder (default results/)")
    ap.add_argument("--quick", action="store_true", help="fewer seeds and starts, no figures (used by the tests)")
    ap.add_argument("--half-car", action="store_true", help="write only the half-car report (HALF_CAR.md, half_car.json, "
                    "its CSV and figures: the TMD position tuned, a speed sweep)")
    ap.add_argument("--identification", action="store_true", help="write only the identification's coverage study "
                    "(IDENTIFICATION.md, identification_coverage.json: 50 synthetic logs, how often each interval holds "
                    "the truth)")
    return run(PROG, ap, _main_body, argv)


def _main_body(args) -> int:
    check_output_folder("--out", args.out)
    if args.half_car and args.identification:
        raise ValueError("--half-car and --identification: give one (each writes its own report)")
    if args.identification:
        d = compute_coverage(logs=4, duration=40.0) if args.quick else compute_coverage()
        files = write_coverage_report(args.out, d)
        print(f"wrote {len(files)} files to {args.out}/: " + ", ".join(files))
        return 0
    if args.half_car:
        d = compute_position(speeds=(10.0, 20.0) if args.quick else POSITION_SPEEDS, starts=4 if args.quick else 16,
                             baselines=("retune",) if args.quick else "all")
        files = write_position_report(args.out, d, figures=not args.quick)
        print(f"wrote {len(files)} files to {args.out}/: " + ", ".join(files))
        return 0
    d = compute(quick=args.quick)
    files = write_outputs(d, args.out, figures=not args.quick)
    print(f"wrote {len(files)} files to {args.out}/: " + ", ".join(files))
    return 0
