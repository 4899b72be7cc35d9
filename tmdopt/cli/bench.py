"""``tmdopt bench`` (``python -m tmdopt.bench``): time tmdopt against scipy / python-control and write
results/benchmarks.json and benchmarks.md (:mod:`tmdopt.bench.suite`)."""

from __future__ import annotations

import argparse
import os

from tmdopt.bench.markdown import clean_results, to_markdown
from tmdopt.bench.suite import QUICK_SECTIONS, SECTIONS, run
from tmdopt.cli.common import CliError, check_output_folder, emit_json
from tmdopt.cli.common import run as run_cli
from tmdopt.core.fileio import write_text

__all__ = ["PROG", "main"]

DESCRIPTION = "Side-by-side benchmark of tmdopt against scipy and python-control."

PROG = "python -m tmdopt.bench"


def main(argv=None) -> int:
    """CLI: ``python -m tmdopt.bench [--quick] [--out DIR] [--sections h2,time_domain,optimize]``."""
    ap = argparse.ArgumentParser(prog=PROG, description=DESCRIPTION)
    ap.add_argument("--quick", action="store_true", help="small sizes, under a minute")
    ap.add_argument("--out", default="results", help="output directory (default: results)")
    ap.add_argument("--sections", default=None, help=f"comma list from {','.join(SECTIONS)} (default: all; "
                    f"with --quick {','.join(QUICK_SECTIONS)})")
    return run_cli(PROG, ap, _main_body, argv, compile_cache=False)  # its compile timings must be real compiles


def _main_body(args) -> int:
    if args.sections is None:
        sections = QUICK_SECTIONS if args.quick else SECTIONS
    else:
        sections = tuple(s.strip() for s in args.sections.split(",") if s.strip())
    bad = [s for s in sections if s not in SECTIONS]
    if bad or not sections:
        raise CliError(f"--sections: unknown section {bad[0] if bad else args.sections!r}; "
                       f"choose from {','.join(SECTIONS)}")
    check_output_folder("--out", args.out)
    res = clean_results(run(quick=args.quick, sections=sections, log=lambda s: print(s, flush=True)))
    os.makedirs(args.out, exist_ok=True)
    emit_json(os.path.join(args.out, "benchmarks.json"), res)
    write_text(os.path.join(args.out, "benchmarks.md"), to_markdown(res))
    print(f"wrote {os.path.join(args.out, 'benchmarks.json')} and benchmarks.md ({res['total_s']:.1f} s)")
    return 0
