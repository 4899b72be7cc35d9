"""Test configuration: float64 (as tmdopt itself sets on import), hypothesis profile, test tiers
and fixtures shared across test files.

Tiers: ``python -m pytest -q -m "not slow" -n 2`` is the everyday run; the whole suite
(``python -m pytest -q -n 2``, what CI runs) adds the tests marked ``slow`` (subprocesses, notebooks,
reproduce, bench, forced multi-device runs and the long repetitions).
"""

import atexit
import faulthandler
import os
import shutil
import tempfile

import jax
import pytest
from hypothesis import HealthCheck, settings

jax.config.update("jax_enable_x64", True)

# Most of the suite's time is XLA compiling programs, many of them the same in both xdist workers, in the
# commands and in the notebook kernels. The suite therefore runs with tmdopt's persistent compile cache on
# (TMDOPT_CACHE=1, unless the caller set TMDOPT_CACHE) in a fresh folder for the whole session (unless the
# caller set TMDOPT_CACHE_DIR): made by the first test process before the workers start (they, and every
# process a test starts, inherit both variables), removed at its exit. Nothing is read from or written to
# the user's ~/.cache/tmdopt, and every session starts empty. tests/core/test_cache.py and the bench set their own.
os.environ.setdefault("TMDOPT_CACHE", "1")
if not os.environ.get("TMDOPT_CACHE_DIR"):
    _CACHE = tempfile.mkdtemp(prefix="tmdopt-test-cache-")
    os.environ["TMDOPT_CACHE_DIR"] = _CACHE
    atexit.register(shutil.rmtree, _CACHE, True)

# The suite compiles well over a thousand programs and runs most of them once, on small inputs: LLVM's optimisation
# of the generated code would cost more than it saves. The suite (and every process it starts) therefore compiles
# with XLA's backend optimisation level 0 (about a quarter less time), unless the caller's XLA_FLAGS chose a level.
# Results agree with the default level to rounding (the last digit or two: XLA keeps strict floating point, and only
# the generated code's vectorisation differs). The commands and the library keep XLA's default level;
# `python -m tmdopt.bench` measures them as shipped.
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0").strip()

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


# A worker that dies in the middle of a test fails that test with "worker crashed" (pytest-xdist), and
# the run fails: a crash is never rerun into a pass. So that a native crash leaves its traceback in the CI
# log instead of nothing, every xdist worker writes Python's fault handler output (the stack of every thread
# at a fatal signal) to its own file in a folder made here for the session (inherited by the workers,
# removed at exit); the summary prints the file of each worker that died.
_CRASHED = []


@pytest.fixture(autouse=True)
def _no_watchdog_outlives_its_test():
    """A ``faulthandler.dump_traceback_later`` armed in a test's own process ends that process when it
    fires, whatever test runs then: cancel any such watchdog when the test ends. (The crash above was
    one: tests/studies/test_sweep.py exec'd a script with a 240-s watchdog in the worker.)"""
    yield
    faulthandler.cancel_dump_traceback_later()


if not os.environ.get("TMDOPT_TEST_FAULTS"):
    _FAULTS = tempfile.mkdtemp(prefix="tmdopt-test-faults-")
    os.environ["TMDOPT_TEST_FAULTS"] = _FAULTS
    atexit.register(shutil.rmtree, _FAULTS, True)
_FAULT_FILE = []  # the open file of this worker (kept open until the process ends)


@pytest.hookimpl(trylast=True)  # after pytest's faulthandler plugin, which points it at stderr
def pytest_configure(config):
    worker = getattr(config, "workerinput", None)
    if worker is not None and os.path.isdir(os.environ.get("TMDOPT_TEST_FAULTS", "")):
        path = os.path.join(os.environ["TMDOPT_TEST_FAULTS"], f"{worker['workerid']}-{os.getpid()}.txt")
        _FAULT_FILE.append(open(path, "w"))
        faulthandler.enable(file=_FAULT_FILE[0], all_threads=True)


def _fault_reports() -> list:
    """Lines of every non-empty fault-handler file of this session's workers (at most 150 per file)."""
    folder = os.environ.get("TMDOPT_TEST_FAULTS", "")
    out = []
    for name in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
        with open(os.path.join(folder, name), errors="replace") as f:
            text = f.read().strip()
        if text:
            lines = text.splitlines()
            out += [f"fault handler of worker {name[:-4]}:"] + lines[:150] + (["..."] if len(lines) > 150 else [])
    return out


@pytest.hookimpl(optionalhook=True)
def pytest_handlecrashitem(crashitem, report, sched):  # pytest-xdist, in the controller
    _CRASHED.append(crashitem)


def pytest_terminal_summary(terminalreporter):
    if _CRASHED:
        for line in _fault_reports():
            terminalreporter.write_line(line)
    for nodeid in _CRASHED:
        terminalreporter.write_line(f"worker crash: {nodeid} crashed its worker (the run fails)")
