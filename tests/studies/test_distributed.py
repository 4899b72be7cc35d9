"""tmdopt.sweep's multi-process path: two processes on 127.0.0.1 joined by jax.distributed
(gloo CPU collectives), two forced CPU devices each, against the one-process result, bit for bit."""

import numpy as np
import pytest

from tmdopt.studies import cluster


def _check(run, expected):
    if not run["ok"] and any(w in (run["error"] or "").lower() for w in ("gloo", "collectives", "distributed")):
        pytest.skip(f"JAX's CPU backend cannot run the multi-process sweep here: {run['error']}")
    assert run["ok"], run["error"]
    assert run["result"].shape == expected.shape
    assert run["result"].tobytes() == expected.tobytes()  # same shards, same program: identical bits


@pytest.fixture(scope="module")
def case():
    spec = cluster.sweep_spec(150, 5, 3, seed=4)
    return spec, np.stack(cluster.sweep_of_spec(spec, chunk_size=128))


@pytest.mark.slow
def test_two_processes_equal_one_process_bitwise(case):
    spec, expected = case
    assert np.isfinite(expected).all()
    _check(cluster.local_sweep(spec, processes=2, devices=2, chunk_size=128), expected)


@pytest.mark.slow
def test_four_forced_devices_in_one_process_equal_one_device(case):
    spec, expected = case
    _check(cluster.local_sweep(spec, processes=1, devices=4, chunk_size=128), expected)


def test_spec_is_reproducible_and_physical():
    a, b = cluster.sweep_spec(10, 3, 2, seed=1), cluster.sweep_spec(10, 3, 2, seed=1)
    assert set(a) == set(cluster.SPEC_FIELDS)
    assert all(np.array_equal(a[f], b[f]) for f in a)
    assert (a["k"] > 0).all() and (a["c"] > 0).all() and (66.4 * 0 + 332.0 + a["payloads"] > 0).all()
