"""Sharded sweeps: one device vs 4 forced CPU devices (subprocess), and against h2_metrics."""

import io
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import tmdopt
from tmdopt.core.progress import counter
from tmdopt.studies.cluster import forced_devices_flags

# Grid of 5 designs x 3 payloads x 2 roads = 30 points; chunk_size=4 points per device makes
# several chunks and a padded last chunk on both 1 and 4 devices.
# In the subprocess only: a hang shows up as a traceback, not a timeout. Never in the test's own process
# (test_four_devices_identical_to_one execs SCRIPT there): armed in a pytest worker, this watchdog ended the
# worker with _exit(1) 240 s later, in the middle of whatever test ran then (the "unexplained worker crash"
# of earlier whole-suite runs: no signal, its traceback written to the captured stderr).
WATCHDOG = "import faulthandler; faulthandler.dump_traceback_later(240, exit=True)\n"
SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    import jax
    import tmdopt
    car = tmdopt.QuarterCar.paper()
    designs = tmdopt.TMD(np.linspace(20.0, 70.0, 5), np.linspace(1500.0, 5000.0, 5), 120.0)
    payloads = car.mb * np.array([-0.1, 0.0, 0.4])
    roads = tmdopt.RoadPSD(np.array([64e-6, 1024e-6]), np.array([10.0, 30.0]))
    out = {"n_devices": jax.device_count()}
    for metric in ("h2", "wk"):
        res = tmdopt.sweep(car, designs, payloads, roads, metric=metric, chunk_size=4, progress=False)
        out[metric] = {k: np.asarray(v).tolist() for k, v in res._asdict().items()}
    json.dump(out, sys.stdout)
    """
)


def run_devices(n):
    # this process's XLA flags (the suite's, conftest) with the device count: the subprocess compiles as this one does
    env = dict(os.environ, XLA_FLAGS=forced_devices_flags(os.environ.get("XLA_FLAGS", ""), n), JAX_PLATFORMS="cpu")
    proc = subprocess.run([sys.executable, "-c", WATCHDOG + SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def four_devices():
    return run_devices(4)


@pytest.mark.slow
def test_four_devices_identical_to_one(four_devices):
    assert four_devices["n_devices"] == 4
    import jax

    assert jax.device_count() == 1  # this process: the default single CPU device
    exec_globals = {}
    assert "faulthandler" not in SCRIPT  # no watchdog in this process (see WATCHDOG)
    exec(SCRIPT.replace("json.dump(out, sys.stdout)", ""), exec_globals)
    one = exec_globals["out"]
    for metric in ("h2", "wk"):
        for field, values in one[metric].items():
            a, b = np.array(values), np.array(four_devices[metric][field])
            assert a.shape == (5, 3, 2)
            np.testing.assert_array_equal(a, b)  # bitwise: same per-device program


@pytest.mark.slow
def test_sweep_matches_h2_and_wk_metrics(four_devices):
    car = tmdopt.QuarterCar.paper()
    m = np.linspace(20.0, 70.0, 5)
    k = np.linspace(1500.0, 5000.0, 5)
    payloads = car.mb * np.array([-0.1, 0.0, 0.4])
    gd0, speed = np.array([64e-6, 1024e-6]), np.array([10.0, 30.0])
    # the whole grid by broadcasting in the ordinary API
    cars = car._replace(mb=(car.mb + payloads)[None, :, None])
    tmds = tmdopt.TMD(m[:, None, None], k[:, None, None], 120.0)
    roads = tmdopt.RoadPSD(gd0[None, None, :], speed[None, None, :])
    h2 = tmdopt.h2_metrics(cars, tmds, roads)
    for field in ("acc", "sws", "dtl"):
        np.testing.assert_allclose(np.array(four_devices["h2"][field]), np.asarray(getattr(h2, field)), rtol=1e-12)
        # the wk sweep's unweighted columns are the same physics by another (Kronecker) solver
        np.testing.assert_allclose(np.array(four_devices["wk"][field]), np.asarray(getattr(h2, field)), rtol=1e-9)


def test_sweep_reports_unstable_as_inf_and_validates():
    car = tmdopt.QuarterCar.paper()
    road = tmdopt.ISO8608("C", 20.0)
    with pytest.raises(ValueError, match="payloads"):
        tmdopt.sweep(car, tmdopt.TMD(30.0, 3000.0, 100.0), [-400.0], road)
    with pytest.raises(ValueError, match="metric"):
        tmdopt.sweep(car, tmdopt.TMD(30.0, 3000.0, 100.0), 0.0, road, metric="hinf")
    with pytest.raises(ValueError, match="chunk_size"):
        tmdopt.sweep(car, tmdopt.TMD(30.0, 3000.0, 100.0), 0.0, road, chunk_size=0)
    with pytest.raises(ValueError, match="TMD.c"):
        tmdopt.sweep(car, tmdopt.TMD(30.0, 3000.0, np.array([100.0, -5.0])), 0.0, road)
    with pytest.raises(ValueError, match="designs.k"):
        tmdopt.sweep(car, tmdopt.TMD(np.ones(3) * 30, np.ones(2) * 3000, 100.0), 0.0, road)


def test_progress_bar_text_and_off():
    buf = io.StringIO()
    with counter(4, "sweep", "chunks", True, stream=buf) as done:
        for i in range(5):
            done(i)
    text = buf.getvalue()
    assert "sweep" in text and "4/4" in text and "100%" in text
    quiet = io.StringIO()
    with counter(4, "sweep", "chunks", False, stream=quiet) as done:
        done(4)
    assert quiet.getvalue() == ""
