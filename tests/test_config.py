"""tmdopt.config: float64 and the fast-compile XLA flag (rules, fresh processes, same results)."""

import json
import os
import subprocess
import sys

import jax
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tmdopt.config import FAST_COMPILE_ENV, FAST_COMPILE_FLAG, fast_compile_wanted, without_fast_compile

pytestmark = pytest.mark.xdist_group("config")


def _fresh(code: str, env: dict) -> str:
    """stdout of ``python -c code`` in ``env`` (the last line)."""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    return p.stdout.strip().splitlines()[-1]


def _clean_env(**extra) -> dict:
    """This environment without the flag this test process's import may have added, and without the switch."""
    env = without_fast_compile(os.environ)
    env.pop(FAST_COMPILE_ENV, None)
    # and without the suite's own optimisation level (conftest), so a fresh process starts as a user's does
    flags = " ".join(f for f in env.get("XLA_FLAGS", "").split() if not f.startswith("--xla_backend_optimization_level"))
    env.pop("XLA_FLAGS", None)
    if flags:
        env["XLA_FLAGS"] = flags
    env["TMDOPT_CACHE"] = "0"
    env.update(extra)
    return env


def test_float64_on():
    assert jax.config.jax_enable_x64
    assert jax.numpy.ones(2).dtype == np.float64


@given(switch=st.sampled_from([None, "", "1", "on", "yes", "true", "0", "off", "OFF", "false", "no", " No "]),
       flags=st.sampled_from(["", "--xla_force_host_platform_device_count=4", "--xla_cpu_use_fusion_emitters=true",
                              "--xla_cpu_use_fusion_emitters=false --xla_force_host_platform_device_count=2"]),
       major=st.integers(0, 2), minor=st.integers(0, 20), patch=st.integers(0, 9))
def test_fast_compile_rules(switch, flags, major, minor, patch):
    env = {} if switch is None else {FAST_COMPILE_ENV: switch}
    if flags:
        env["XLA_FLAGS"] = flags
    off = switch is not None and switch.strip().lower() in ("0", "off", "false", "no")
    user_set = "fusion_emitters" in flags
    known = (0, 6) <= (major, minor) < (0, 11)  # the releases whose binary was checked for the flag
    assert fast_compile_wanted(env, f"{major}.{minor}.{patch}") == (not off and not user_set and known)


@pytest.mark.parametrize("version", ["", "garbage", "0.5.3", "0.11.0", "1.0.0"])
def test_unknown_jaxlib_left_alone(version):
    assert not fast_compile_wanted({}, version)


def test_without_fast_compile_removes_only_the_flag():
    env = without_fast_compile({"XLA_FLAGS": f"--a=1 {FAST_COMPILE_FLAG} --b=2", "X": "y"})
    assert env == {"XLA_FLAGS": "--a=1 --b=2", "X": "y", FAST_COMPILE_ENV: "0"}
    assert "XLA_FLAGS" not in without_fast_compile({"XLA_FLAGS": FAST_COMPILE_FLAG})


_SHOW = "import os, tmdopt; from tmdopt import config; print(repr(os.environ.get('XLA_FLAGS')), config.fast_compile_applied())"


def test_fresh_process_gets_the_flag_unless_switched_off_or_set():
    applies = fast_compile_wanted({}, __import__("jaxlib").__version__)
    assert _fresh(_SHOW, _clean_env()) == (f"'{FAST_COMPILE_FLAG}' True" if applies else "None False")
    assert _fresh(_SHOW, _clean_env(**{FAST_COMPILE_ENV: "0"})) == "None False"
    mine = "--xla_cpu_use_fusion_emitters=true"
    assert _fresh(_SHOW, _clean_env(XLA_FLAGS=mine)) == f"'{mine}' False"
    other = "--xla_force_host_platform_device_count=2"
    want = f"'{other} {FAST_COMPILE_FLAG}' True" if applies else f"'{other}' False"
    assert _fresh(_SHOW, _clean_env(XLA_FLAGS=other)) == want


def test_not_applied_after_the_backend_started():
    code = "import jax; jax.numpy.ones(1).block_until_ready(); " + _SHOW
    assert _fresh(code, _clean_env()) == "None False"


_VALUES = """
import json, numpy as np, jax, jax.numpy as jnp, tmdopt
car = tmdopt.QuarterCar.paper()
rng = np.random.default_rng(3)
tmd = tmdopt.TMD(66.4, rng.uniform(1e3, 6e3, 64), rng.uniform(20.0, 400.0, 64))
m = tmdopt.h2_metrics(car, tmd, tmdopt.ISO8608('C', 20.0))
p = tmdopt.random_profile(jax.random.PRNGKey(1), tmdopt.ISO8608('C', 20.0), length=60.0, dt=1e-3)
r = tmdopt.simulate(car, tmdopt.TMD(66.4, tmd.k[:8], tmd.c[:8]), p).rms
g = jax.grad(lambda th: tmdopt.simulate(car, tmdopt.TMD(66.4, th[0], th[1]), p).rms.acc)(jnp.asarray([4000.0, 300.0]))
print(json.dumps([np.asarray(x).tolist() for x in (*m, *r, g)]))
"""


@pytest.mark.slow
def test_same_results_with_and_without_the_flag():
    if not fast_compile_wanted({}, __import__("jaxlib").__version__):
        pytest.skip("this jaxlib is outside the flag's checked range: the flag is never set")
    fast = json.loads(_fresh(_VALUES, _clean_env()))
    default = json.loads(_fresh(_VALUES, _clean_env(**{FAST_COMPILE_ENV: "0"})))
    assert len(fast) == len(default) == 7
    for a, b in zip(fast, default):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-10, atol=0.0)


def test_in_effect_also_when_inherited():
    """fast_compile_in_effect says whether the flag is in XLA_FLAGS, whoever put it there: this import
    (applied), a parent process (inherited: not applied here), or nobody."""
    if not fast_compile_wanted({}, __import__("jaxlib").__version__):
        pytest.skip("this jaxlib is outside the flag's checked range: the flag is never set")
    code = "from tmdopt import config; print(config.fast_compile_applied(), config.fast_compile_in_effect())"
    assert _fresh(code, _clean_env()) == "True True"
    assert _fresh(code, _clean_env(XLA_FLAGS=FAST_COMPILE_FLAG)) == "False True"
    assert _fresh(code, _clean_env(**{FAST_COMPILE_ENV: "0"})) == "False False"


def test_an_environment_asking_for_float32_is_overridden_with_a_warning():
    import subprocess
    import sys

    env = dict(os.environ, JAX_ENABLE_X64="0")
    p = subprocess.run([sys.executable, "-c", "import tmdopt, jax; print(jax.config.jax_enable_x64)"], env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and p.stdout.strip() == "True", p.stderr[-2000:]
    assert "RuntimeWarning" in p.stderr and "JAX_ENABLE_X64='0' is overridden" in p.stderr
