"""The ``tmdopt`` command: one entry point with a subcommand per job, the same programs as the
``python -m tmdopt.*`` forms."""

import shutil
import subprocess
import sys

import pytest

from tmdopt.cli import main as M


def test_help_lists_every_command(capsys):
    assert M.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in M.COMMANDS:
        assert f"\n  {name} " in out
    assert out.startswith("usage: tmdopt COMMAND")


@pytest.mark.parametrize("argv", [["bogus"], []])
def test_unknown_or_missing_command_is_one_line_exit_2(argv, capsys):
    assert M.main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("tmdopt: error: ") and "Traceback" not in err


def test_subcommand_is_the_same_program(capsys):
    from tmdopt.cli.table import main as table_main

    assert M.main(["table"]) == 0
    via_tmdopt = capsys.readouterr().out
    assert table_main([]) == 0
    assert capsys.readouterr().out == via_tmdopt and "Eq. 11" in via_tmdopt
    assert M.main(["table", "--speed", "-1"]) == 2  # the subcommand's own checks, its own exit code
    assert "--speed" in capsys.readouterr().err


def test_python_dash_m_tmdopt_defaults_to_the_table(capsys):
    assert M.main([], default="table") == 0
    assert "Eq. 11" in capsys.readouterr().out


@pytest.mark.slow
def test_console_script_is_installed():
    """``pip install -e .`` puts a ``tmdopt`` command beside the interpreter."""
    exe = shutil.which("tmdopt") or shutil.which("tmdopt", path=str(__import__("pathlib").Path(sys.executable).parent))
    assert exe is not None, "no tmdopt console script beside the interpreter: install with pip install -e ."
    p = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "optimize" in p.stdout and "reproduce" in p.stdout
