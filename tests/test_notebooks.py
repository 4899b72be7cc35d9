"""The notebooks in notebooks/ are committed executed (``python notebooks/execute.py``), and every one of them
runs top to bottom without errors, on a copy, in a temporary folder: nothing is written into the checkout."""

import glob
import hashlib
import os
import shutil
import subprocess
import sys

import nbformat
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOK_DIR = os.path.join(ROOT, "notebooks")
NOTEBOOKS = sorted(glob.glob(os.path.join(NOTEBOOK_DIR, "*.ipynb")))
EXECUTE = os.path.join(NOTEBOOK_DIR, "execute.py")
MAX_FIGURE_BYTES = 300_000  # as notebooks/execute.py
MAX_NOTEBOOK_BYTES = 1_000_000


def test_notebooks_exist():
    names = [os.path.basename(p) for p in NOTEBOOKS]
    for want in ("01_reproduce_paper.ipynb", "02_learned_vs_formula.ipynb", "03_closed_form_validation.ipynb"):
        assert want in names


def _errors(nb) -> list:
    return [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]


def _largest_image(nb) -> int:
    import base64

    return max((len(base64.b64decode(v)) for c in nb.cells for o in c.get("outputs", [])
                for m, v in o.get("data", {}).items() if m.startswith("image/") and m != "image/svg+xml"), default=0)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=os.path.basename)
def test_committed_executed(path):
    """Committed with outputs from one run top to bottom (so a code host shows them), small, without
    the metadata that changes from run to run (timings, Python version)."""
    assert os.path.getsize(path) < MAX_NOTEBOOK_BYTES
    nb = nbformat.read(path, as_version=4)
    counts = [c.execution_count for c in nb.cells if c.cell_type == "code"]
    assert counts == list(range(1, len(counts) + 1)), "run python notebooks/execute.py and commit its output"
    assert not _errors(nb)
    assert _largest_image(nb) < MAX_FIGURE_BYTES
    assert all("execution" not in c.metadata for c in nb.cells)
    assert "version" not in nb.metadata.get("language_info", {})
    assert nb.metadata["kernelspec"]["name"] == "python3"


# 07 runs in the worker of tests/devices/test_baselines_devices.py's `--baselines all` command (same baselines, same
# settings): its kernel then reads those compiled programs from the session's cache (see conftest).
GROUPS = {"07_is_the_tmd_worth_it.ipynb": "quarter-car-baselines"}
PARAMS = [pytest.param(p, id=os.path.basename(p), marks=[pytest.mark.xdist_group(GROUPS[os.path.basename(p)])]
                       if os.path.basename(p) in GROUPS else []) for p in NOTEBOOKS]


def _digest(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


@pytest.mark.slow
@pytest.mark.parametrize("path", PARAMS)
def test_notebook_runs(path, tmp_path):
    # A copy is executed, by the regeneration command itself (notebooks/execute.py --out), in a fresh process (not
    # in this long-lived worker: first done against a worker crash that turned out to be another test's
    # watchdog, README, Compilation cache; kept: the worker stays lean). Its kernel works in a temporary folder
    # of its own, and inherits the session's compile cache (conftest).
    name = os.path.basename(path)
    before, listing = _digest(path), sorted(os.listdir(NOTEBOOK_DIR))
    (tmp_path / "in").mkdir()
    copy = tmp_path / "in" / name
    shutil.copyfile(path, copy)
    p = subprocess.run([sys.executable, EXECUTE, "--timeout", "300", "--out", str(tmp_path / "out"), str(copy)],
                       cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    nb = nbformat.read(str(tmp_path / "out" / name), as_version=4)
    assert not _errors(nb)
    assert all(c.execution_count for c in nb.cells if c.cell_type == "code")
    assert _largest_image(nb) < MAX_FIGURE_BYTES
    # the committed notebook is not rewritten and nothing is added next to it
    assert _digest(path) == before and sorted(os.listdir(NOTEBOOK_DIR)) == listing
