"""Every notebook in notebooks/ runs top to bottom (nbclient), without errors."""

import glob
import os
import subprocess
import sys

import nbformat
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOKS = sorted(glob.glob(os.path.join(ROOT, "notebooks", "*.ipynb")))


def test_notebooks_exist():
    names = [os.path.basename(p) for p in NOTEBOOKS]
    for want in ("01_reproduce_paper.ipynb", "02_learned_vs_formula.ipynb", "03_closed_form_validation.ipynb"):
        assert want in names


# 07 runs in the worker of tests/test_baselines_devices.py's `--baselines all` command (same baselines, same
# settings): its kernel then reads those compiled programs from the session's cache (see conftest).
GROUPS = {"07_is_the_tmd_worth_it.ipynb": "quarter-car-baselines"}
PARAMS = [pytest.param(p, id=os.path.basename(p), marks=[pytest.mark.xdist_group(GROUPS[os.path.basename(p)])]
                       if os.path.basename(p) in GROUPS else []) for p in NOTEBOOKS]


_EXECUTE = """
import sys, nbformat
from nbclient import NotebookClient
nb = nbformat.read(sys.argv[1], as_version=4)
NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": sys.argv[2]}}).execute()
nbformat.write(nb, sys.argv[3])
"""


@pytest.mark.slow
@pytest.mark.parametrize("path", PARAMS)
def test_notebook_runs(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    # committed without outputs
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "strip outputs before committing"
    # executed from a fresh process, not from this long-lived worker (first done against a worker crash that
    # turned out to be another test's watchdog, README, Compilation cache; kept: the worker stays lean); the
    # kernel inherits the session's compile cache (conftest)
    out = tmp_path / "executed.ipynb"
    p = subprocess.run([sys.executable, "-c", _EXECUTE, path, str(tmp_path), str(out)], capture_output=True, text=True,
                       timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    nb = nbformat.read(str(out), as_version=4)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
