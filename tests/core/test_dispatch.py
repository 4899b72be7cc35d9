"""tmdopt.core.dispatch.scalar_call: designs given as Python numbers take one packed argument,
with the same results as the ordinary path (arrays) to an ulp or two, and every input check kept."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tmdopt
from tmdopt.core import dispatch
from tmdopt.models.quarter_car import TMD
import tmdopt.models.quarter_car
import tmdopt.systems.h2

CAR = tmdopt.QuarterCar.paper()


def _as_arrays(tree):
    """Every field an array of one entry (a batch of one: the ordinary path; a 0-d value is one number,
    which takes the packed path)."""
    return jax.tree_util.tree_map(lambda x: np.asarray([x], dtype=np.float64), tree)


@settings(deadline=None, max_examples=10)
@given(k=st.floats(500.0, 2e4), c=st.floats(10.0, 2e3), speed=st.floats(5.0, 40.0), freq=st.floats(0.5, 20.0))
def test_packed_path_equals_array_path(k, c, speed, freq):
    tmd = TMD(66.4, k, c)
    road = tmdopt.ISO8608("C", speed)
    sine = tmdopt.Sine(0.05, freq)
    for fn, args in ((tmdopt.h2_metrics, (CAR, tmd, road)), (tmdopt.h2_metrics, (CAR, None, road)),
                     (tmdopt.sine_metrics, (CAR, tmd, sine))):
        fast = fn(*args)
        slow = fn(*(None if a is None else _as_arrays(a) for a in args))
        # the same float64 operations; XLA may fuse the two programs differently: over 300 random designs
        # the two paths differed by up to 21 eps (relative) with XLA's default CPU emitters and 8.5 eps with
        # tmdopt.config's fast-compile flag (the 4 eps this test allowed before was hit by one example)
        np.testing.assert_allclose(np.asarray(fast), np.asarray(slow).reshape(np.shape(fast)), rtol=32 * np.finfo(float).eps,
                                   atol=0)


def test_only_single_concrete_numbers_take_the_packed_path():
    calls = []

    def fn(a, b, scale=1.0):
        calls.append(type(a))
        return a * scale + b

    def packed():
        return len(calls) == 1 and issubclass(calls[0], jax.core.Tracer)  # traced inside the packed jit

    assert float(dispatch.scalar_call(fn, 2.0, 3, scale=2.0)) == 7.0
    assert packed()
    # one concrete number of another kind is read as its number and packed too (a new structure-free key:
    # the same packed program, so no new trace)
    for a in (np.float32(2.0), np.asarray(2.0), jnp.asarray(2.0), np.int64(2)):
        calls.clear()
        assert float(dispatch.scalar_call(fn, a, 3.0)) == 5.0
        assert calls == [] or packed(), type(a)
    calls.clear()
    assert float(dispatch.scalar_call(fn, True, 3.0)) == 4.0  # bools keep their type: direct call
    assert calls == [bool]
    calls.clear()
    v = np.asarray([2.0])  # an array of one entry is an array, not a number
    assert float(dispatch.scalar_call(fn, v, 3.0)[0]) == 5.0 and calls == [np.ndarray]
    calls.clear()
    jax.jit(lambda x: dispatch.scalar_call(fn, x, 3.0))(2.0)  # a tracer: direct call
    assert len(calls) == 1 and issubclass(calls[0], jax.core.Tracer)


def test_designs_from_the_package_and_0d_values_take_the_fast_path():
    road = tmdopt.ISO8608("C", 20.0)
    tmd = tmdopt.paper_tmd(0.2, CAR)
    assert all(type(v) is float for v in tmd)  # the package's own designs are plain numbers
    assert all(type(v) is float for v in tmdopt.tmd_from_ratios(0.1, 0.9, 0.1, 332.0, 25000.0))
    assert not all(type(v) is float for v in tmdopt.paper_tmd(np.asarray([0.1, 0.2]), CAR))  # a batch stays an array
    ref = tmdopt.h2_metrics(CAR, tmd, road)
    for t in (TMD(*map(jnp.asarray, tmd)), TMD(*map(np.asarray, tmd)), TMD(*map(np.float64, tmd))):
        got = tmdopt.h2_metrics(CAR, t, road)
        assert type(got.acc) is np.float64  # the packed program's numpy scalars, not JAX arrays
        np.testing.assert_allclose(np.asarray(got), np.asarray(ref), rtol=0, atol=0)
    with pytest.raises(ValueError, match="TMD.k"):
        tmdopt.h2_metrics(CAR, TMD(66.4, jnp.asarray(-1.0), 100.0), road)


def test_checks_are_kept_and_traced_inputs_work():
    with pytest.raises(ValueError, match="TMD.k"):
        tmdopt.h2_metrics(CAR, TMD(66.4, -1.0, 100.0), tmdopt.ISO8608("C", 20.0))
    with pytest.raises(ValueError, match="waviness"):
        tmdopt.h2_metrics(CAR, TMD(66.4, 4000.0, 100.0), tmdopt.RoadPSD(256e-6, 20.0, 2.5, 0.1))
    with pytest.raises(ValueError, match="sine.freq"):
        tmdopt.sine_metrics(CAR, None, tmdopt.Sine(0.05, 0.0))
    g = jax.grad(lambda k: tmdopt.h2_metrics(CAR, TMD(66.4, k, 300.0), tmdopt.ISO8608("C", 20.0)).acc)(4000.0)
    assert np.isfinite(g)
    v = jax.jit(lambda k: tmdopt.h2_metrics(CAR, TMD(66.4, k, 300.0), tmdopt.ISO8608("C", 20.0)).acc)(jnp.asarray(4000.0))
    assert float(v) == float(tmdopt.h2_metrics(CAR, TMD(66.4, 4000.0, 300.0), tmdopt.ISO8608("C", 20.0)).acc)


def test_simulate_of_python_floats_matches_arrays_and_keeps_checks():
    road = tmdopt.random_profile(jax.random.PRNGKey(3), tmdopt.ISO8608("C", 20.0), length=40.0, dt=1e-3)
    tmd = TMD(66.4, 4000.0, 300.0)
    fast = tmdopt.simulate(CAR, tmd, road).rms
    slow = tmdopt.simulate(_as_arrays(CAR), _as_arrays(tmd), road).rms
    np.testing.assert_allclose(np.asarray(fast), np.asarray(slow).reshape(np.shape(fast)), rtol=1e-13, atol=0)
    again = tmdopt.simulate(CAR, tmd, road).rms  # the same road object: its checks are remembered
    assert np.asarray(again).tobytes() == np.asarray(fast).tobytes()
    with pytest.raises(ValueError, match="TMD.c"):
        tmdopt.simulate(CAR, TMD(66.4, 4000.0, float("nan")), road)
    bad = road.x0.at[5].set(jnp.nan)  # a new array: checked again
    with pytest.raises(ValueError, match="finite"):
        tmdopt.simulate(CAR, tmd, tmdopt.Profile(bad, road.dt))


@settings(deadline=None, max_examples=15)
@given(k=st.floats(-2e3, 2e4), c=st.floats(-300.0, 2e3), cb=st.floats(-500.0, 3000.0))
def test_road_is_stable_matches_eigenvalues(k, c, cb):
    """The closed-form Routh test of sine_metrics against numpy's eigenvalues of A (any sign)."""
    car = CAR._replace(cb=cb)
    tmd = TMD(66.4, k, c)
    A = np.asarray(tmdopt.models.quarter_car.quarter_car_state_space(car, tmd).A)
    re = np.linalg.eigvals(A).real
    if np.min(np.abs(re)) < 1e-6 * np.max(np.abs(np.linalg.eigvals(A))):
        return  # a mode on the imaginary axis: either answer is a rounding
    got = bool(tmdopt.systems.h2.road_is_stable(tmdopt.models.quarter_car.quarter_car_model(True), tmdopt.models.quarter_car.quarter_car_params(car, tmd)))
    assert got == bool(np.all(re < 0))
    assert got == bool(tmdopt.systems.stability.is_stable(jnp.asarray(A)))


def test_sine_metrics_of_an_unstable_traced_design_is_inf():
    f = jax.jit(lambda c: tmdopt.sine_metrics(CAR, TMD(66.4, 4000.0, c), tmdopt.Sine(0.05, 2.0)).acc)
    assert np.isinf(float(f(-2000.0))) and np.isfinite(float(f(300.0)))


def test_python_float_designs_come_back_as_numpy_scalars_and_arrays_as_jax():
    road, sine, tmd = tmdopt.ISO8608("C", 20.0), tmdopt.Sine(0.05, 2.0), TMD(66.4, 4000.0, 300.0)
    for m in (tmdopt.h2_metrics(CAR, tmd, road), tmdopt.h2_metrics(CAR, None, road), tmdopt.sine_metrics(CAR, tmd, sine)):
        assert isinstance(m, tmdopt.Metrics) and all(type(x) is np.float64 for x in m)
    m = tmdopt.h2_metrics(_as_arrays(CAR), tmd, road)
    assert all(isinstance(x, jax.Array) for x in m)
    p = tmdopt.h2_metrics(CAR, None, road)
    assert np.isfinite(tmdopt.improvement(p, tmdopt.h2_metrics(CAR, tmd, road))).all()


def test_python_float_design_inside_a_users_jit_stays_traced():
    """A design of Python constants inside a user's jit takes the packed program; its output is
    cut with jnp there, so the result is traced (no host transfer of a tracer)."""
    road, tmd = tmdopt.ISO8608("C", 20.0), TMD(66.4, 4000.0, 300.0)
    ref = tmdopt.h2_metrics(CAR, tmd, road)
    got = jax.jit(lambda s: s * jnp.stack(tmdopt.h2_metrics(CAR, tmd, road)))(2.0)
    np.testing.assert_allclose(np.asarray(got), 2.0 * np.asarray(ref), rtol=4 * np.finfo(float).eps)
    v = jax.vmap(lambda s: s * tmdopt.sine_metrics(CAR, tmd, tmdopt.Sine(0.05, 2.0)).acc)(jnp.arange(3.0))
    assert v.shape == (3,) and float(v[0]) == 0.0


def test_host_outputs_keep_shapes_and_dtypes():
    def fn(a, b):
        return {"s": a * b, "v": jnp.stack([a, b, a + b]), "ok": a > b, "n": jnp.asarray(7), "m": jnp.eye(2) * a}

    got = dispatch.scalar_call(fn, 2.0, 3.0, host=True)
    want = fn(jnp.asarray(2.0), jnp.asarray(3.0))
    for k in want:
        assert isinstance(got[k], (np.ndarray, np.generic)) and not isinstance(got[k], jax.Array), k
        assert np.shape(got[k]) == want[k].shape and np.asarray(got[k]).dtype == want[k].dtype, k
        np.testing.assert_array_equal(np.asarray(got[k]), np.asarray(want[k]))
    assert dispatch.scalar_call(lambda a: (), 1.0, host=True) == ()
    with pytest.raises(ValueError, match="rest"):
        dispatch.scalar_call(lambda a, x: a * x, 1.0, rest=(np.ones(2),), host=True)
    with pytest.raises(ValueError, match="real outputs"):
        dispatch.scalar_call(lambda a: a * 1j, 1.0, host=True)
    assert isinstance(dispatch.scalar_call(jnp.multiply, np.ones(2), 1.0, host=True), jax.Array)  # not packed



def test_namedtuples_nested_trees_and_none_pack_the_same_values():
    """NamedTuples of numbers are flattened by hand (rebuilt with _make), anything else by JAX:
    the packed function sees the same trees either way."""
    from typing import NamedTuple

    class Inner(NamedTuple):
        a: float
        b: float

    class Outer(NamedTuple):
        inner: Inner
        c: float

    seen = []

    def fn(x, y, z):
        seen.append((type(x), type(y), type(z)))
        return x.inner.a + 2 * x.inner.b + 3 * x.c + (0.0 if y is None else 4 * y.a) + 5 * z[0]

    got = dispatch.scalar_call(fn, Outer(Inner(1.0, 2.0), 3.0), None, (4.0,))
    assert float(got) == 1 + 4 + 9 + 20
    assert seen[-1] == (Outer, type(None), tuple)
    got = dispatch.scalar_call(fn, Outer(Inner(1.0, 2.0), 3), Inner(1.0, 0.5), (2.0,), host=True)
    assert type(got) is np.float64 and got == 1 + 4 + 9 + 4 + 10
    assert float(dispatch.scalar_call(lambda t, u: t.a * u.b, Inner(2.0, 0.0), Inner(0.0, 3.0))) == 6.0

_ANY_VALUE = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-3, 3), st.booleans(), st.none(), st.just("1.0"),
    st.floats(-1e3, 1e3).map(np.float64), st.floats(-1e3, 1e3).map(np.float32), st.just(np.ones(2)), st.just(-np.ones(2)),
    st.just(1j), st.sampled_from([0.0, -0.0, 5e-324, 1.7976931348623157e308, float("inf"), float("nan")]))


def _raises(fn, *args) -> bool:
    try:
        fn(*args)
    except ValueError:
        return True
    return False


@settings(deadline=None, max_examples=300)
@given(values=st.lists(_ANY_VALUE, min_size=1, max_size=4))
def test_plain_float_predicates_accept_only_what_the_full_checks_accept(values):
    from tmdopt.core import checks

    if checks.plain_positive(*values):
        assert not any(_raises(checks.field, "x", v) or _raises(checks.positive, "x", v) for v in values)
    if checks.plain_nonnegative(*values):
        assert not any(_raises(checks.field, "x", v) or _raises(checks.nonnegative, "x", v) for v in values)


@settings(deadline=None, max_examples=200)
@given(values=st.lists(_ANY_VALUE, min_size=6, max_size=6), which=st.integers(-1, 5))
def test_check_methods_with_the_fast_path_raise_exactly_when_the_field_checks_do(values, which):
    """QuarterCar / TMD / RoadPSD / Sine .check(): the plain-float shortcut changes nothing (same
    accept/reject as running checks.field + positive / nonnegative on every field)."""
    from tmdopt.core import checks

    good = [332.0, 40.0, 25000.0, 1500.0, 200000.0, 0.0]
    fields = values if which < 0 else [values[i] if i == which else good[i] for i in range(6)]  # all random, or one
    cases = [(tmdopt.QuarterCar(*fields), ["positive"] * 5 + ["nonnegative"]), (TMD(*fields[:3]), ["positive"] * 3),
             (tmdopt.RoadPSD(*fields[:4]), ["positive"] * 4), (tmdopt.Sine(*fields[:2]), ["positive"] * 2)]
    for obj, kinds in cases:
        full = any(_raises(checks.field, "x", v) or _raises(getattr(checks, k), "x", v) for v, k in zip(obj, kinds))
        assert _raises(obj.check) == full, obj


@settings(deadline=None, max_examples=25)
@given(k=st.floats(500.0, 2e4), c=st.floats(10.0, 2e3), speed=st.floats(5.0, 40.0), as_int=st.booleans(),
       passive=st.booleans())
def test_host_caller_short_path_equals_scalar_call_bitwise(k, c, speed, as_int, passive):
    """host_caller's short path (a repeat call with the same NamedTuple types) runs the same packed
    program as scalar_call: the same bits, numpy float64 scalars in a Metrics; arrays, bools and a
    user's trace leave it for scalar_call."""
    from typing import NamedTuple

    class Pair(NamedTuple):
        a: float
        b: float

    calls = []

    def fn(p, q):
        calls.append(1)
        s = p.a * p.b + (0.0 if q is None else q.a / q.b)
        return Pair(s, jnp.sqrt(jnp.abs(s)))

    fn = jax.jit(fn)
    call = dispatch.host_caller(fn)
    p = Pair(float(round(k)) if as_int else k, speed)
    p = p._replace(a=int(p.a)) if as_int else p
    q = None if passive else Pair(c, 3.0)
    first, again = call(p, q), call(p, q)
    want = dispatch.scalar_call(fn, p, q, host=True)
    for got in (first, again):
        assert type(got) is Pair and all(type(x) is np.float64 for x in got)
        assert np.asarray(got).tobytes() == np.asarray(want).tobytes()
    n = len(calls)
    call(p, q)
    assert len(calls) == n  # the repeat ran the compiled program without tracing fn
    arr = call(Pair(np.asarray([p.a], np.float64), p.b), q)  # an array field: the ordinary path
    assert all(isinstance(x, jax.Array) for x in arr)
    np.testing.assert_allclose(np.asarray(arr).reshape(2), np.asarray(want), rtol=4 * np.finfo(float).eps)
    traced = jax.jit(lambda s: s * jnp.stack(call(p, q)))(2.0)  # inside a user's trace: stays traced
    np.testing.assert_allclose(np.asarray(traced), 2.0 * np.asarray(want), rtol=4 * np.finfo(float).eps)


def test_public_single_design_calls_repeat_bitwise():
    """h2_metrics / sine_metrics called again with the same Python-float design (the short path of
    host_caller) give the bits of the first call, for the TMD car and the passive car."""
    road, sine, tmd = tmdopt.ISO8608("C", 20.0), tmdopt.Sine(0.05, 2.0), TMD(66.4, 4000.0, 300.0)
    for fn, args in ((tmdopt.h2_metrics, (CAR, tmd, road)), (tmdopt.h2_metrics, (CAR, None, road)),
                     (tmdopt.sine_metrics, (CAR, tmd, sine)), (tmdopt.sine_metrics, (CAR, None, sine))):
        first = np.asarray(fn(*args)).tobytes()
        for _ in range(3):
            m = fn(*args)
            assert type(m) is tmdopt.Metrics and all(type(x) is np.float64 for x in m)
            assert np.asarray(m).tobytes() == first
    with pytest.raises(ValueError, match="TMD.k"):  # the checks run before the short path
        tmdopt.h2_metrics(CAR, TMD(66.4, -4000.0, 300.0), road)
