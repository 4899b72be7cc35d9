"""Test configuration: float64 (as tmdopt itself sets on import), hypothesis profile, test tiers
and fixtures shared across test files.

Tiers: ``python -m pytest -q -m "not slow" -n 2`` is the everyday run; the whole suite
(``python -m pytest -q -n 2``, what CI runs) adds the tests marked ``slow`` (subprocesses, notebooks,
reproduce, bench, forced multi-device runs and the long repetitions).
"""

import os

import jax
import pytest
from hypothesis import HealthCheck, settings

jax.config.update("jax_enable_x64", True)

settings.register_profile(
    "ci",
    max_examples=int(os.environ.get("TMDOPT_HYPOTHESIS_EXAMPLES", "25")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
settings.load_profile("ci")

# JAX compiles once per process, and pytest-xdist (``--dist loadgroup``, set in pyproject.toml)
# otherwise spreads one file's tests over both workers, which then both compile the same programs.
# The tests that are not slow therefore run file by file in one worker; files that compile the
# same solver share a group. Slow tests are spread one by one (they are long and compile their own).
SHARED_GROUPS = {"test_optimize_cli": "test_optimize", "test_problem": "test_optimize"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.get_closest_marker("slow") is None and item.get_closest_marker("xdist_group") is None:
            stem = item.path.stem
            item.add_marker(pytest.mark.xdist_group(SHARED_GROUPS.get(stem, stem)))


@pytest.fixture(scope="session")
def paper_optimum():
    """``tmdopt.optimize(0.2, starts=8)``: the default problem (paper car, class C at 20 m/s, acc
    subject to SWS and DTL no worse than passive), shared by test_optimize and test_problem."""
    import tmdopt

    return tmdopt.optimize(0.2, starts=8)
