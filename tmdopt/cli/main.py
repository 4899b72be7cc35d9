"""The ``tmdopt`` command: one entry point, one subcommand per job.

``tmdopt optimize`` (also ``python -m tmdopt.optimize``), ``tmdopt road``, ``tmdopt identify``, ``tmdopt validate``,
``tmdopt reproduce``, ``tmdopt bench`` and ``tmdopt table`` (the paper's Table 3 with its ride
metrics; also ``python -m tmdopt`` without a command). Each subcommand but ``identify`` has a ``python -m`` form,
the same program with the same options, output and exit codes (0 done, 2 a user error in one line, never a
traceback).
"""

from __future__ import annotations

import importlib
import sys

__all__ = ["COMMANDS", "main"]

COMMANDS = {
    "optimize": ("tmdopt.cli.optimize", "tune a TMD (and the suspension) of a quarter or half car; compare baselines"),
    "road": ("tmdopt.cli.road", "read a measured road profile: PSD, ISO 8608 fit, class"),
    "identify": ("tmdopt.cli.identify", "identify the vehicle and the road from a test-drive log, with intervals"),
    "validate": ("tmdopt.cli.validate", "recover Warburton's H2 and Den Hartog's TMD rules with the optimizer"),
    "reproduce": ("tmdopt.cli.reproduce", "recompute the paper's tables and figures with correct physics (results/)"),
    "bench": ("tmdopt.cli.bench", "time tmdopt against scipy / python-control (results/benchmarks.md)"),
    "table": ("tmdopt.cli.table", "the paper's Eq. 11 TMDs and their H2 ride metrics, passive vs TMD"),
}
"""Subcommand -> (module with ``main(argv)``, one-line summary)."""


def usage() -> str:
    """The text of ``tmdopt --help``."""
    width = max(map(len, COMMANDS))
    lines = ["usage: tmdopt COMMAND [options]   (tmdopt COMMAND --help for a command's options)", "",
             "tmdopt: tuned mass dampers and other suspension devices on vehicle models, exact H2 ride metrics,",
             "time-domain simulation and gradient tuning.", "", "commands:"]
    lines += [f"  {name:<{width}}  {summary}" for name, (_, summary) in COMMANDS.items()]
    lines += ["", "python -m tmdopt.optimize, .road, .validate, .reproduce and .bench are the same commands."]
    return "\n".join(lines)


def main(argv=None, default: str | None = None) -> int:
    """Run ``tmdopt COMMAND [options]``; returns the exit code.

    Args:
        argv: the arguments (default ``sys.argv[1:]``).
        default: the command to run when ``argv`` names none (``python -m tmdopt`` runs ``table``);
            ``None``: print the usage and exit 2.
    """
    own = argv is None  # the process's own command line
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    if argv and argv[0] in COMMANDS:
        name, rest = argv[0], argv[1:]
    elif default is not None and (not argv or argv[0].startswith("-")):
        name, rest = default, argv
    else:
        what = f"unknown command {argv[0]!r}" if argv else "no command given"
        print(f"tmdopt: error: {what}; choose from {', '.join(COMMANDS)} (tmdopt --help)", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    if own:
        from tmdopt.cli.common import process_command

        process_command()  # Ctrl-C may end the process at once (tmdopt.cli.common.run)
    return module.main(rest)
