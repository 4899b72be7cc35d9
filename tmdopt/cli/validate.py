"""``tmdopt validate`` (``python -m tmdopt.validate``): recover Warburton's H2 and Den Hartog's
H-infinity TMD rules with tmdopt's optimizer (:mod:`tmdopt.reproduce.validate`)."""

from __future__ import annotations

import argparse

from tmdopt.cli.common import add_json_option, check_writable, emit_json
from tmdopt.cli.common import run as run_cli
from tmdopt.reproduce.validate import report, run

__all__ = ["PROG", "main"]

PROG = "python -m tmdopt.validate"


def main(argv=None) -> int:
    """CLI entry point: ``python -m tmdopt.validate [--json PATH|-]``. Returns the exit code."""
    ap = argparse.ArgumentParser(prog=PROG, description="Recover Warburton's H2 and Den Hartog's H-infinity TMD rules with tmdopt's optimizer.")
    add_json_option(ap, help="write the cases as JSON ('-' for stdout)")
    return run_cli(PROG, ap, _body, argv)


def _body(args) -> int:
    check_writable("--json", args.json)
    res = run()
    emit_json(args.json, res, report(res))
    return 0
