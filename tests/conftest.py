"""Test configuration: float64 (as tmdopt itself sets on import), hypothesis profile, test tiers
and fixtures shared across test files.

Tiers: ``python -m pytest -q -m "not slow" -n 2`` is the everyday run; the whole suite
(``python -m pytest -q -n 2``, what CI runs) adds the tests marked ``slow`` (subprocesses, notebooks,
reproduce, bench, forced multi-device runs and the long repetitions).
"""

import atexit
import os
import shutil
import tempfile

import jax
import pytest
from hypothesis import HealthCheck, settings

jax.config.update("jax_enable_x64", True)

# The CLIs turn tmdopt's persistent compile cache on (TMDOPT_CACHE_DIR, else ~/.cache/tmdopt). Tests run
# them in-process, where it would then stay on for every later test of that worker (hundreds of programs
# in one long-lived process, beside the other worker): the suite keeps it off in its own processes
# (TMDOPT_CACHE=0 unless the caller set TMDOPT_CACHE). (Two workers crashed in CI inside long-lived
# processes where a CLI test had switched the cache on mid-life; it was never reproduced, see README,
# Compilation cache.) Fresh processes a test starts (commands, notebook kernels) run as a user's do, with
# the cache on from their start (``fresh_process_env``). TMDOPT_CACHE_DIR points at a fresh folder for the
# whole session (made by the first process, inherited by the xdist workers, removed at its exit), so the
# suite never reads or fills the user's cache, and one fresh process reads back what another compiled. The
# cache's own tests and the bench set their own folders (tests/test_cache.py, tmdopt.bench).
_CALLER_CACHE = os.environ.get("TMDOPT_CACHE")
os.environ.setdefault("TMDOPT_CACHE", "0")
if not os.environ.get("TMDOPT_CACHE_DIR"):
    _CACHE = tempfile.mkdtemp(prefix="tmdopt-test-cache-")
    os.environ["TMDOPT_CACHE_DIR"] = _CACHE
    atexit.register(shutil.rmtree, _CACHE, True)


@pytest.fixture(scope="session")
def fresh_process_env():
    """The environment for a fresh process started by a test (a command, a notebook kernel): tmdopt's
    compile cache on (unless the caller set TMDOPT_CACHE), as for a user's command, in the session's folder."""
    return dict(os.environ, TMDOPT_CACHE=_CALLER_CACHE or "1")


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
SHARED_GROUPS = {
    "test_optimize_cli": "test_optimize", "test_problem": "test_optimize",  # the default problem's solver
    **dict.fromkeys(("test_h2_fast", "test_analysis", "test_tuning", "test_builder", "test_presets", "test_roads"), "test_h2"),
    **dict.fromkeys(("test_nonlinear", "test_comfort", "test_profiles"), "test_simulate"),
}

# The fast tier (a -m expression with "not slow") runs each hypothesis test on a quarter of its
# examples (at least 2): the same properties, fewer random draws. The whole suite runs them all, and
# TMDOPT_HYPOTHESIS_EXAMPLES, when set, is used as is in both tiers.
FAST_TIER_EXAMPLE_DIVISOR = 4


def fast_tier(config) -> bool:
    return "not slow" in (config.getoption("markexpr") or "")


def _shares_a_module_fixture(item) -> bool:
    """Whether the test uses a module- or package-scoped fixture (a long computation shared by the module's
    tests). pytest has no public accessor for a collected item's fixture definitions: this reads
    ``item._fixtureinfo`` and says False where a pytest version lacks it."""
    defs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {}) or {}
    return any(getattr(d[-1], "scope", None) in ("module", "package") for d in defs.values() if d)


def pytest_collection_modifyitems(config, items):
    fewer = fast_tier(config) and "TMDOPT_HYPOTHESIS_EXAMPLES" not in os.environ
    reduced = set()
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            stem = item.path.stem
            if item.get_closest_marker("slow") is None:
                item.add_marker(pytest.mark.xdist_group(SHARED_GROUPS.get(stem, stem)))
            elif _shares_a_module_fixture(item):  # computed once in one worker, not once in each
                item.add_marker(pytest.mark.xdist_group(f"{stem}-module-fixtures"))
        test = getattr(item, "obj", None)
        # the settings hypothesis's @given reads when the test runs (an explicit @settings or the profile)
        current = getattr(test, "_hypothesis_internal_use_settings", None)
        if fewer and current is not None and id(test) not in reduced:
            reduced.add(id(test))
            test._hypothesis_internal_use_settings = settings(
                current, max_examples=max(2, current.max_examples // FAST_TIER_EXAMPLE_DIVISOR))


@pytest.fixture(scope="session")
def paper_optimum():
    """``tmdopt.optimize(0.2, starts=8)``: the default problem (paper car, class C at 20 m/s, acc
    subject to SWS and DTL no worse than passive), shared by test_optimize and test_problem."""
    import tmdopt

    return tmdopt.optimize(0.2, starts=8)
