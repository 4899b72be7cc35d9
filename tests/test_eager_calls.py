"""A public numerical function called from Python (no jit of the user's) compiles once per shape.

A kernel with a ``lax.while_loop`` / ``fori_loop`` / ``scan`` whose body is a fresh closure is
traced and compiled again on every eager call (``solve_care`` took ~2 s per call that way, in a
notebook loop). The check counts XLA backend compilations (``jax.monitoring``), not time: the
second call, with other values of the same shapes, must compile nothing; and its result must
equal the same function under ``jax.jit`` (the eager wrapper is the jitted program).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import monitoring

import tmdopt
import tmdopt.models.plant
import tmdopt.systems.discretization
import tmdopt.systems.h2
import tmdopt.systems.lyapunov
import tmdopt.systems.stability
import tmdopt.systems.riccati

_COMPILES = [0]


def _on_event(event, duration, **kwargs):
    if event == "/jax/core/compile/backend_compile_duration":
        _COMPILES[0] += 1


monitoring.register_event_duration_secs_listener(_on_event)


def _system(seed, n=4, m=1):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) - 3.0 * np.eye(n)  # Hurwitz for these draws (diagonally shifted)
    B = rng.normal(size=(n, m))
    Q = np.eye(n) + 0.1 * np.diag(rng.uniform(size=n))
    R = np.eye(m) * rng.uniform(0.5, 2.0)
    return A, B, Q, R


def _care_x(seed):
    A, B, Q, R = _system(seed)
    return np.asarray(tmdopt.systems.riccati.solve_care(A, B, Q, R))


CASES = {
    "solve_care": lambda s: tmdopt.systems.riccati.solve_care(*_system(s)),
    "lq_gain": lambda s: tmdopt.systems.riccati.lq_gain(*_system(s)),
    "matrix_sign": lambda s: tmdopt.systems.riccati.matrix_sign(_system(s)[0]),
    "care_residual": lambda s: tmdopt.systems.riccati.care_residual(_care_x(s), *_system(s)),
    "solve_lyapunov": lambda s: tmdopt.systems.lyapunov.solve_lyapunov(_system(s)[0], _system(s)[2]),
    "solve_lyapunov_many": lambda s: tmdopt.systems.lyapunov.solve_lyapunov_many(_system(s)[0], _system(s)[2][None]),
    "solve_lyapunov_doubling": lambda s: tmdopt.systems.lyapunov.solve_lyapunov_doubling(_system(s)[0], _system(s)[2][None]),
    "gauss_solve": lambda s: tmdopt.systems.h2.gauss_solve(_system(s)[0], np.ones(4)),
    "expm": lambda s: tmdopt.systems.discretization.expm(0.01 * _system(s)[0]),
    "is_stable": lambda s: tmdopt.systems.stability.is_stable(_system(s)[0]),
    "delayed_profile": lambda s: tmdopt.models.plant.delayed_profile(np.sin(np.arange(40.0) + s), 0.01, 0.013 + 0.01 * s),
    "h2_metrics": lambda s: tmdopt.h2_metrics(tmdopt.QuarterCar.paper(), tmdopt.paper_tmd(0.05 + 0.01 * s),
                                              tmdopt.ISO8608("C", 20.0)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_second_eager_call_compiles_nothing(name):
    call = CASES[name]
    jax.block_until_ready(call(1))  # first call: compiles (or finds the program already compiled)
    before = _COMPILES[0]
    out = jax.block_until_ready(call(2))  # other values, same shapes
    assert _COMPILES[0] == before, f"{name}: {_COMPILES[0] - before} compilations on the second call"
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree_util.tree_leaves(out))


def test_eager_equals_jitted_and_traced_callers_inline():
    """The eager result is the jitted one; under a user's jit the kernels are inlined (no nested call)."""
    A, B, Q, R = _system(3)
    X = np.asarray(tmdopt.systems.riccati.solve_care(A, B, Q, R))
    Xj = np.asarray(jax.jit(tmdopt.systems.riccati.solve_care)(A, B, Q, R))
    np.testing.assert_allclose(X, Xj, rtol=1e-12, atol=1e-12)
    jaxpr = jax.make_jaxpr(lambda a: tmdopt.systems.h2.gauss_solve(a, jnp.ones(4)) + tmdopt.systems.discretization.expm(0.01 * a)[0])(A)
    assert not [e for e in jaxpr.jaxpr.eqns if e.params.get("name") in ("gauss_solve", "expm")]
    assert [e for e in jax.make_jaxpr(jax.jit(tmdopt.systems.discretization.expm))(A).jaxpr.eqns if e.params.get("name") == "expm"]  # the check can fail


def test_a_new_length_is_one_program_not_one_per_operation():
    """An eager ``delayed_profile`` of a length not seen before compiles one program (op by op, each of
    its ~20 operations would compile for the new shape)."""
    x = np.sin(np.arange(57.0))
    before = _COMPILES[0]
    jax.block_until_ready(tmdopt.models.plant.delayed_profile(x, 0.01, 0.0137))
    assert _COMPILES[0] - before == 1
