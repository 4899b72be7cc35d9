"""Shared command-line layer of the ``python -m tmdopt.*`` commands (see :mod:`tmdopt.cli.common`)."""

from tmdopt.cli.common import (
    CliError,
    add_json_option,
    add_road_options,
    check_output_folder,
    check_writable,
    emit_json,
    option,
    road_from_args,
    run,
)

__all__ = [
    "CliError",
    "add_json_option",
    "add_road_options",
    "check_output_folder",
    "check_writable",
    "emit_json",
    "option",
    "road_from_args",
    "run",
]
