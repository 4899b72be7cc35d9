"""Time-domain objective: tuning on a sampled road through the differentiable simulator."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal

import tmdopt
from reference import qc_relative_ss
from tmdopt.roads.profiles import random_profile

CAR = tmdopt.QuarterCar.paper()

# the solver on a time-domain objective compiles the simulator's adjoint inside the optimizer loop;
# the fast tier keeps the pieces (test_simulate's time-domain gradient, test_optimize's solver)
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def solved():
    prof = random_profile(jax.random.PRNGKey(3), tmdopt.ISO8608("C", 20.0), length=60.0, dt=2e-3)
    return prof, tmdopt.optimize(0.2, CAR, prof, starts=4, seed=0)


def lsim_rms(tmd, prof):
    """RMS of (acc, sws, dtl) by scipy.signal.lsim on the hand-written relative-coordinate model."""
    A, B, C = qc_relative_ss(332.0, 40.0, 25000.0, 1500.0, 200000.0, mt=float(tmd.m), kd=float(tmd.k), cd=float(tmd.c)) \
        if tmd is not None else qc_relative_ss(332.0, 40.0, 25000.0, 1500.0, 200000.0)
    x0 = np.asarray(prof.x0)
    v = np.diff(x0) / prof.dt
    u = np.append(v, v[-1])  # piecewise-constant road velocity = piecewise-linear road
    t = np.arange(len(x0)) * prof.dt
    _, y, _ = scipy.signal.lsim((A, B, C, np.zeros((3, 1))), u, t, interp=False)
    return np.sqrt(np.mean(y**2, axis=0))


def test_time_domain_learned_design_is_feasible_and_beats_formula(solved):
    prof, r = solved
    assert r.converged and r.feasible
    learned = lsim_rms(r.design.tmd, prof)
    formula = lsim_rms(tmdopt.paper_tmd(0.2, CAR), prof)
    passive = lsim_rms(None, prof)
    np.testing.assert_allclose([r.design.metrics[k] for k in ("acc", "sws", "dtl")], learned, rtol=1e-7)
    assert learned[0] < formula[0]
    assert learned[1] <= passive[1] * (1 + 1e-6) and learned[2] <= passive[2] * (1 + 1e-6)


def test_time_domain_optimum_is_locally_best_among_feasible_neighbours(solved):
    prof, r = solved
    k0, c0 = float(r.design.tmd.k), float(r.design.tmd.c)
    s = jnp.exp(jnp.linspace(-0.05, 0.05, 7))
    k = (k0 * s)[:, None]
    c = (c0 * s)[None, :]
    grid = tmdopt.simulate(CAR, tmdopt.TMD(float(r.design.tmd.m), k, c), prof).rms
    p = tmdopt.simulate(CAR, None, prof).rms
    feasible = (np.asarray(grid.sws) <= float(p.sws) * (1 + 1e-6)) & (np.asarray(grid.dtl) <= float(p.dtl) * (1 + 1e-6))
    best = np.min(np.where(feasible, np.asarray(grid.acc), np.inf))
    assert r.design.metrics["acc"] <= best * (1 + 1e-6)
