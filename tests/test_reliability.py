"""Reliability (issue 15): traced/concrete mixes under jit/vmap/grad, silent garbage, non-physical
traced values, unbounded work, empty batches, CLI outputs checked before work.

Bad-argument coverage of every public function lives in ``test_bad_input.py``.
"""

import math
import os
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tmdopt
from tmdopt import TMD, ISO8608, QuarterCar, RoadPSD, Sine
import tmdopt.models.comfort
import tmdopt.models.formulas
import tmdopt.models.plant
import tmdopt.models.presets
import tmdopt.models.quarter_car
import tmdopt.studies.pareto
import tmdopt.systems.discretization
import tmdopt.models.families
import tmdopt.tuning.problem

CAR = QuarterCar.paper()
T = TMD(66.4, 3819.4, 100.7)
ROAD = ISO8608("C", 20.0)
N = 600
X = 0.01 * np.sin(2 * np.pi * 1.3 * np.arange(N) * 1e-3) + 0.002 * np.sin(2 * np.pi * 9.0 * np.arange(N) * 1e-3)
BAD_VALUES = (np.nan, 0.0, -1.0, np.inf, -np.inf)


# ------------------------------------------------------------------ 1. jit / grad around the simulators
CAR_FIELDS = ("ks", "cb", "kt")
TMD_FIELDS = ("k", "c")


def _sim_acc(which, sim, car_vals, tmd_vals, x0):
    car = CAR._replace(**dict(zip(CAR_FIELDS, car_vals)))
    tmd = T._replace(**dict(zip(TMD_FIELDS, tmd_vals)))
    return sim(car, tmd, x0, dt=1e-3).rms.acc


@pytest.mark.slow
@settings(max_examples=6)
@given(trace=st.tuples(st.booleans(), st.booleans(), st.booleans()), nonlinear=st.booleans())
def test_jit_with_any_mix_of_traced_car_tmd_road_equals_eager(trace, nonlinear):
    sim = tmdopt.simulate_nonlinear if nonlinear else tmdopt.simulate
    args = ([float(getattr(CAR, f)) for f in CAR_FIELDS], [float(getattr(T, f)) for f in TMD_FIELDS], jnp.asarray(X))
    eager = float(_sim_acc(None, sim, *args))
    traced = [a for a, t in zip(args, trace) if t]

    def f(*tr):
        it = iter(tr)
        full = [next(it) if t else a for a, t in zip(args, trace)]
        return _sim_acc(None, sim, *full)

    got = float(jax.jit(f)(*traced))
    assert got == pytest.approx(eager, rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("sim", [tmdopt.simulate, tmdopt.simulate_nonlinear])
def test_grad_wrt_road_under_jit_matches_finite_difference(sim):
    f = lambda x: sim(CAR, T, x, dt=1e-3).rms.acc  # noqa: E731
    g = np.asarray(jax.jit(jax.grad(f))(jnp.asarray(X)))
    d = np.random.default_rng(0).standard_normal(N) * 1e-3
    h = 1e-4
    fd = (float(f(jnp.asarray(X + h * d))) - float(f(jnp.asarray(X - h * d)))) / (2 * h)
    assert g @ d == pytest.approx(fd, rel=1e-5)


def test_jit_around_simulate_with_a_traced_road_matches_lsim():
    """The issue's example (fast tier: one compilation), against scipy's lsim on the hand-written model."""
    import scipy.signal
    from reference import qc_relative_ss

    rms = jax.jit(lambda x: tmdopt.simulate(CAR, T, x, dt=1e-3, method="scan").rms)(jnp.asarray(X))
    A, B, C = qc_relative_ss(332.0, 40.0, 25000.0, 1500.0, 200000.0, mt=66.4, kd=3819.4, cd=100.7)
    v = np.diff(X) / 1e-3
    _, y, _ = scipy.signal.lsim((A, B, C, np.zeros((3, 1))), np.append(v, v[-1]), np.arange(N) * 1e-3, interp=False)
    np.testing.assert_allclose(np.asarray(rms), np.sqrt(np.mean(y**2, axis=0)), rtol=1e-7)


@pytest.mark.slow
def test_vmap_over_roads_equals_the_batched_call():
    xs = jnp.stack([jnp.asarray(X), 0.5 * jnp.asarray(X)])
    got = jax.vmap(lambda x: tmdopt.simulate(CAR, T, x, dt=1e-3).rms.acc)(xs)
    np.testing.assert_allclose(got, tmdopt.simulate(CAR, T, xs, dt=1e-3).rms.acc, rtol=1e-10)


def test_concrete_design_traced_road_still_checks_dt():
    with pytest.raises(ValueError, match="dt"):
        jax.jit(lambda x: tmdopt.simulate(CAR, T, x, dt=0.05).rms.acc)(jnp.asarray(X))


# ------------------------------------------------------------------ 2. the dt limit in Profile problems
def test_profile_problem_rejects_bounds_that_reach_a_dt_violation_before_solving():
    prof = tmdopt.sampled_profile(X, 0.01)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"dt=0.01 s is too large.*dt <="):
        tmdopt.optimize(0.2, CAR, prof, bounds={"k_tmd": (1e6, 2e6)}, starts=2)
    assert time.perf_counter() - t0 < 20.0  # refused up front, no solve


@settings(max_examples=8)
@given(lk=st.floats(2.0, 7.0), span=st.floats(0.1, 2.0), dt=st.sampled_from([1e-3, 3e-3, 1e-2]))
def test_profile_step_check_passes_only_when_every_box_design_simulates(lk, span, dt):
    """Property: when the up-front check accepts the box, simulate accepts its corners too."""
    plant = tmdopt.models.plant.quarter_car_plant(True)
    params = dict(tmdopt.models.quarter_car.quarter_car_params(CAR, T))
    b = {"k_tmd": (10**lk, 10 ** (lk + span)), "c_tmd": (50.0, 500.0)}
    try:
        tmdopt.tuning.problem.check_profile_step(plant, params, ("k_tmd", "c_tmd"), b, np.array([[10 ** (lk + span / 2), 100.0]]), dt)
    except ValueError:
        return
    for k in b["k_tmd"]:
        for c in b["c_tmd"]:
            tmdopt.systems.discretization.check_dt(tmdopt.models.quarter_car.quarter_car_state_matrix, (CAR, TMD(66.4, k, c)), dt)


@pytest.mark.slow
def test_profile_stroke_is_unavailable_not_zero():
    m = tmdopt.metrics_of(CAR, T, tmdopt.sampled_profile(X, 1e-3))
    assert math.isnan(m["stroke"]) and np.isfinite(m["acc"])
    assert tmdopt.metrics_of(CAR, None, tmdopt.sampled_profile(X, 1e-3))["stroke"] == 0.0  # passive: no TMD


# ------------------------------------------------------------------ 4. silent garbage: pytrees that are not roads
NOT_ROADS = [ROAD, T, CAR, tmdopt.Metrics(1.0, 2.0, 3.0), {"x0": X}, None, "road", 3.0, tmdopt.models.comfort.WK]


@pytest.mark.parametrize("bad", NOT_ROADS, ids=lambda b: type(b).__name__)
@pytest.mark.parametrize("sim", [tmdopt.simulate, tmdopt.simulate_nonlinear])
def test_anything_but_a_road_is_refused_by_the_simulators(sim, bad):
    with pytest.raises(ValueError, match="road"):
        sim(CAR, T, bad)


@pytest.mark.parametrize("fn", [tmdopt.h2_metrics, tmdopt.wk_metrics, tmdopt.sine_metrics])
@pytest.mark.parametrize("bad", NOT_ROADS + [X], ids=lambda b: type(b).__name__)
def test_analytic_metrics_refuse_the_wrong_excitation(fn, bad):
    if fn is tmdopt.sine_metrics and isinstance(bad, Sine):
        return
    if fn is not tmdopt.sine_metrics and isinstance(bad, RoadPSD):
        return
    with pytest.raises(ValueError, match="road|sine"):
        fn(CAR, T, bad)


# ------------------------------------------------------------------ 5. traced non-physical values -> inf
@settings(max_examples=8)
@given(field=st.sampled_from(RoadPSD._fields), bad=st.sampled_from(BAD_VALUES), vmap=st.booleans())
def test_traced_nonphysical_road_gives_inf(field, bad, vmap):
    f = lambda v: tmdopt.h2_metrics(CAR, T, ROAD._replace(**{field: v})).acc  # noqa: E731
    out = jax.vmap(f)(jnp.asarray([bad, float(getattr(ROAD, field))])) if vmap else jax.jit(f)(bad)
    out = np.atleast_1d(np.asarray(out))
    assert np.isposinf(out[0])
    if vmap:
        assert np.isfinite(out[1])


@settings(max_examples=10)
@given(field=st.sampled_from(QuarterCar._fields + ("tmd.m", "tmd.k", "tmd.c")), bad=st.sampled_from(BAD_VALUES),
       fn=st.sampled_from(["h2", "sine", "wk"]))
def test_traced_nonphysical_design_never_gives_a_finite_number(field, bad, fn):
    if field == "ct" and bad == 0.0:
        return  # ct = 0 is physical (the paper's car)

    def metrics(v):
        car, tmd = CAR, T
        if field.startswith("tmd."):
            tmd = T._replace(**{field[4:]: v})
        else:
            car = CAR._replace(**{field: v})
        if fn == "h2":
            return tmdopt.h2_metrics(car, tmd, ROAD)
        if fn == "sine":
            return tmdopt.sine_metrics(car, tmd, Sine())
        if fn == "wk":
            return tmdopt.wk_metrics(car, tmd, ROAD)
        return tmdopt.simulate(car, tmd, jnp.asarray(X), dt=1e-3, method="scan").rms

    out = np.asarray(jax.jit(metrics)(bad))
    assert not np.isfinite(out).any(), (field, bad, fn, out)


@pytest.mark.slow
@pytest.mark.parametrize("field", ["mb", "kt", "ct", "tmd.k"])
@pytest.mark.parametrize("bad", BAD_VALUES)
def test_traced_nonphysical_design_in_the_simulators_gives_inf(field, bad):
    if field == "ct" and bad == 0.0:
        return
    for sim in (tmdopt.simulate, tmdopt.simulate_nonlinear):
        def metrics(v):
            car, tmd = (CAR, T._replace(k=v)) if field == "tmd.k" else (CAR._replace(**{field: v}), T)
            return sim(car, tmd, jnp.asarray(X), dt=1e-3).rms
        out = np.asarray(jax.jit(metrics)(bad))
        assert not np.isfinite(out).any(), (field, bad, sim, out)


def test_traced_nonphysical_sine_gives_inf():
    f = jax.jit(lambda a, fr: tmdopt.sine_metrics(CAR, T, Sine(a, fr)).acc)  # one compilation for every case
    for bad in BAD_VALUES:
        assert np.isposinf(f(0.06, bad)) and np.isposinf(f(bad, 2.0))
    assert np.isfinite(f(0.06, 2.0))


# ------------------------------------------------------------------ 6. analysis helpers
@given(num=st.one_of(st.integers(-5, 1), st.floats(0.5, 100.0).filter(lambda x: x != int(x)), st.just(True)))
def test_spectral_metrics_num_must_be_an_integer_of_at_least_two(num):
    with pytest.raises(ValueError, match="num"):
        tmdopt.spectral_metrics(CAR, T, ROAD, num=num)


@given(f_max=st.sampled_from([np.inf, np.nan, -1.0, 0.05]))
def test_spectral_metrics_needs_a_finite_band(f_max):
    with pytest.raises(ValueError, match="f_max"):
        tmdopt.spectral_metrics(CAR, T, ROAD, f_max=f_max)


def test_output_psd_at_zero_frequency_is_its_limit_zero():
    f = np.array([0.0, 1e-6, 1e-4, 1.0])
    S = tmdopt.output_psd(CAR, T, ROAD, f)
    for s in S:
        s = np.asarray(s)
        assert s[0] == 0.0 and np.all(np.isfinite(s))
        assert s[1] < 1e-6 * s[3] and s[2] < 1e-3 * s[3]  # ~f² towards 0: the limit is 0


# ------------------------------------------------------------------ 7. closed-form helpers
POS_ARGS = dict(mu=0.2, f=1.0, zeta=0.1, m_primary=332.0, k_primary=25000.0)


@given(name=st.sampled_from(sorted(POS_ARGS)), bad=st.sampled_from(BAD_VALUES + ("1", None, 1j, [1.0])))
def test_tmd_from_ratios_names_the_bad_argument(name, bad):
    with pytest.raises(ValueError, match=name):
        tmdopt.tmd_from_ratios(**dict(POS_ARGS, **{name: bad}))


@given(mu=st.floats(1e-6, 1e300))
def test_paper_tmd_never_overflows_into_a_traceback(mu):
    try:
        t = tmdopt.paper_tmd(mu)
    except ValueError as e:
        assert "out of range" in str(e)
        return
    assert all(np.isfinite(float(x)) and float(x) > 0 for x in t)
    assert float(tmdopt.models.formulas.paper_k_tmd(mu, 25000.0)) == pytest.approx(0.5 * (mu + 2) * 25000.0 * mu / (mu + 1) ** 2
                                                                    if mu < 1e100 else 12500.0, rel=1e-12)


# ------------------------------------------------------------------ 8. unbounded work is refused before it starts
@pytest.mark.parametrize("call", [
    lambda: tmdopt.simulate(CAR, T, Sine(), duration=1e9),
    lambda: tmdopt.simulate(CAR, T, Sine(), dt=1e-12, duration=1.0),
    lambda: tmdopt.random_profile(jax.random.PRNGKey(0), ROAD, length=1e12),
    lambda: tmdopt.random_profile(jax.random.PRNGKey(0), ROAD, length=400.0, num=10**6),
    lambda: tmdopt.models.families.quarter_car_start_points(10**8, CAR, 66.4, ("k_tmd", "c_tmd")),
    lambda: tmdopt.simulate(CAR, T._replace(k=jnp.ones(10**5)), jnp.zeros(10**4), history=True),
    lambda: tmdopt.studies.pareto.nondominated(np.zeros((10**6, 2))),
])
def test_unbounded_requests_are_refused_quickly_stating_the_limit(call):
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="MAX_"):
        call()
    assert time.perf_counter() - t0 < 2.0


def test_start_points_halton_equals_the_digit_by_digit_definition():
    X = tmdopt.models.families.quarter_car_start_points(40, CAR, 66.4, ("k_tmd", "c_tmd", "ks", "cb"), include_formula=False)

    def radical_inverse(i, p):
        f, r = 1.0, 0.0
        while i:
            f /= p
            r += f * (i % p)
            i //= p
        return r

    h = np.array([[radical_inverse(i + 1, p) for p in (2, 3, 5, 7)] for i in range(40)])
    fb = math.sqrt(CAR.ks / CAR.mb) / (2 * math.pi)
    fw = math.sqrt((CAR.ks + CAR.kt) / CAR.mw) / (2 * math.pi)
    f = np.exp(np.log(fb / 4) + h[:, 0] * (np.log(1.5 * fw) - np.log(fb / 4)))
    np.testing.assert_allclose(X[:, 0], 66.4 * (2 * np.pi * f) ** 2, rtol=1e-12)
    np.testing.assert_allclose(X[:, 2], CAR.ks * 2.0 ** (2 * h[:, 2] - 1), rtol=1e-12)


def test_halton_every_column_is_the_radical_inverse_up_to_16_dims():
    """Regression: with 6 primes, a 7-dim call (the half car tuning all 7 variables) left its last
    column uninitialised (np.empty)."""
    def radical_inverse(i, p):
        f, r = 1.0, 0.0
        while i:
            f /= p
            r += f * (i % p)
            i //= p
        return r

    primes = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53)
    h = tmdopt.core.sequences.halton(30, 16, 0)
    np.testing.assert_allclose(h, [[radical_inverse(i + 1, p) for p in primes] for i in range(30)], rtol=0, atol=1e-15)
    X = tmdopt.models.families.half_car_start_points(20, tmdopt.HalfCar(), 66.4, tmdopt.models.families.HALF_CAR_VARIABLES)
    car = tmdopt.HalfCar()
    ratio = X[1:, 3:] / np.array([getattr(car, v) for v in tmdopt.models.families.HALF_CAR_VARIABLES[3:]])
    assert np.all((ratio > 0.5) & (ratio < 2.0)) and np.all(np.std(np.log(ratio), axis=0) > 0.1)


# ------------------------------------------------------------------ 9. overflowing weights
@given(w=st.floats(1e6, 1e308), n=st.integers(1, 3))
def test_huge_objective_weights_are_refused_or_finite(w, n):
    text = ",".join(f"{m}={w!r}" for m in ("acc", "sws", "dtl")[:n])
    try:
        v = tmdopt.tuning.spec.parse_objective(text)
    except ValueError as e:
        assert "MAX_WEIGHT" in str(e)
        return
    assert np.isfinite(v.sum()) and v.sum() <= tmdopt.tuning.spec.MAX_WEIGHT


# ------------------------------------------------------------------ 10. wrong types name the argument
WRONG = st.sampled_from(["1.0", None, 1.0 + 2.0j, np.array([1.0 + 1j]), [1.0, 2.0], (1.0,), {"a": 1.0}, b"1"])
TYPES = {QuarterCar: ("QuarterCar", QuarterCar()), TMD: ("TMD", T), RoadPSD: ("road", ROAD), Sine: ("sine", Sine()),
         tmdopt.NonlinearSpring: ("spring", tmdopt.NonlinearSpring())}


@given(cls=st.sampled_from(sorted(TYPES, key=lambda c: c.__name__)), data=st.data(), bad=WRONG)
def test_a_wrongly_typed_field_names_the_field(cls, data, bad):
    prefix, good = TYPES[cls]
    field = data.draw(st.sampled_from(cls._fields))
    with pytest.raises(ValueError, match=f"{prefix}.{field}"):
        good._replace(**{field: bad}).check()


@given(bad=st.sampled_from([None, (66.4, 3819.4, 100.7), [1.0, 2.0, 3.0], "tmd", CAR, ROAD]))
def test_a_wrong_design_type_names_car_or_tmd(bad):
    with pytest.raises(ValueError, match="tmd"):
        tmdopt.h2_metrics(CAR, bad, ROAD) if bad is not None else tmdopt.models.quarter_car.check_design(CAR, bad, tmd_required=True)
    if not isinstance(bad, QuarterCar):
        with pytest.raises(ValueError, match="car"):
            tmdopt.simulate(bad, T, X)


def test_no_complex_warning_and_no_silent_truncation():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for call in (lambda: tmdopt.sampled_profile(X + 0j, 1e-3), lambda: tmdopt.h2_metrics(CAR, T._replace(k=1.0 + 0j), ROAD),
                     lambda: tmdopt.simulate_ss(tmdopt.models.quarter_car.quarter_car_state_space(CAR, T), X + 1j, 1e-3)):
            with pytest.raises(ValueError, match="complex"):
                call()


def test_iso8608_stores_numbers():
    r = ISO8608("C", 20, waviness=2)
    assert isinstance(r.waviness, float) and isinstance(r.speed, float)


# ------------------------------------------------------------------ 11. empty batches
@pytest.mark.parametrize("history", [False, True])
def test_empty_design_and_road_batches_give_empty_results(history):
    empty_t = T._replace(k=jnp.zeros((0,)))
    h2 = tmdopt.h2_metrics(CAR, empty_t, ROAD)
    for sim in (tmdopt.simulate(CAR, empty_t, X, history=history), tmdopt.simulate(CAR, T, np.zeros((0, N)), history=history),
                tmdopt.simulate_nonlinear(CAR, empty_t, X, history=history)):
        assert sim.rms.acc.shape == h2.acc.shape == (0,) and sim.stable.shape == (0,)
        if history:
            assert sim.history.acc.shape == (0, N)
    out = tmdopt.simulate_ss(tmdopt.models.quarter_car.quarter_car_state_space(CAR, T), np.zeros((0, N, 1)), 1e-3)
    assert out.rms.shape == (0, 4)
    assert tmdopt.simulate(CAR, T._replace(k=jnp.zeros((3, 0))), np.zeros((2, 1, 1, N))).rms.acc.shape == (2, 3, 0)


# ------------------------------------------------------------------ beyond: excitation the sampling cannot represent
@given(freq=st.floats(500.0, 1e6))
def test_sine_above_nyquist_is_refused(freq):
    with pytest.raises(ValueError, match="Nyquist"):
        tmdopt.simulate(CAR, T, Sine(0.01, freq), dt=1e-3, duration=0.5)


def test_stiff_bump_stop_needs_a_smaller_step():
    spring = tmdopt.NonlinearSpring(0.0, 0.01, 1e8)
    with pytest.raises(ValueError, match="dt"):
        tmdopt.simulate_nonlinear(CAR, T, X, spring)
    out = tmdopt.simulate_nonlinear(CAR, T, X, spring, substeps=100)
    assert np.isfinite(float(out.rms.acc))


# ------------------------------------------------------------------ 3. CLI outputs checked before any work
UNWRITABLE = "/proc/tmdopt-not-here.json"


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs /proc (a folder nobody can create files in)")
@pytest.mark.parametrize("module,argv", [
    ("tmdopt.cli.optimize", ["--json", UNWRITABLE]),
    ("tmdopt.cli.optimize", ["--plot", "/proc/x.png"]),
    ("tmdopt.cli.optimize", ["--starts", "100000000"]),
    ("tmdopt.cli.optimize", ["--objective", "acc=1e308,sws=1e308"]),
    ("tmdopt.cli.validate", ["--json", UNWRITABLE]),
    ("tmdopt.cli.bench", ["--out", "/proc/tmdopt-bench"]),
    ("tmdopt.cli.reproduce", ["--out", "/proc/tmdopt-results"]),
    ("tmdopt.cli.reproduce", ["--out", __file__]),
])
def test_cli_refuses_unwritable_outputs_and_limits_before_work(module, argv, capsys):
    import importlib

    main = importlib.import_module(module).main
    t0 = time.perf_counter()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "error:" in err and argv[0] in err, err
    assert time.perf_counter() - t0 < 5.0


def test_write_probe_leaves_nothing_behind(tmp_path):
    from tmdopt.cli import check_output_folder, check_writable

    check_writable("--json", str(tmp_path / "a.json"))
    check_output_folder("--out", str(tmp_path / "new"))
    check_output_folder("--out", str(tmp_path))
    assert os.listdir(tmp_path) == []


@pytest.mark.slow
def test_a_step_too_small_for_the_gram_sums_is_refused_and_scan_still_works():
    with pytest.raises(ValueError, match="MIN_EIG_DT"):
        tmdopt.simulate(CAR, T, X, dt=1e-8)
    out = tmdopt.simulate(CAR, T, X, dt=1e-8, method="scan").rms
    assert float(out.sws) > 0


def _presets_inf(fn):
    f = jax.jit(fn)  # one compilation for every bad value
    for bad in BAD_VALUES:
        out = np.asarray(f(bad))
        assert not np.isfinite(out).any(), (bad, out)
    assert np.isfinite(np.asarray(f(3819.4))).all()


def test_traced_nonphysical_wheel_tmd_gives_inf():
    _presets_inf(lambda v: jnp.stack(tmdopt.models.presets.wheel_tmd_metrics(CAR, T._replace(k=v), ROAD)))


@pytest.mark.slow
def test_traced_nonphysical_seat_and_two_tmd_give_inf():
    seat = tmdopt.Seat.example()
    _presets_inf(lambda v: jnp.stack(tmdopt.seat_metrics(CAR, T, seat._replace(k=v), ROAD)))
    _presets_inf(lambda v: jnp.stack(tmdopt.models.presets.two_tmd_metrics(CAR, T, T._replace(k=v), ROAD)))
    _presets_inf(lambda v: tmdopt.models.presets.road_rms(tmdopt.models.quarter_car.quarter_car_model(False), dict(CAR._asdict(), ks=v),
                                           tmdopt.models.quarter_car.quarter_car_outputs(False), ROAD))


# ------------------------------------------------------------------ 7. traced values the checks cannot see
def test_a_traced_design_too_fast_for_the_step_is_inf_not_a_plausible_rms():
    """Under jit / vmap the step-size check of simulate becomes inf per design (concrete: a ValueError), and a
    design within the limit is the concrete call's value."""
    prof = tmdopt.random_profile(jax.random.PRNGKey(1), ROAD, 20.0, 1e-3)
    f = jax.jit(lambda k: tmdopt.simulate(CAR, tmdopt.TMD(66.4, k, 500.0), prof).rms.acc)
    with pytest.raises(ValueError, match="too large for the fastest mode"):
        tmdopt.simulate(CAR, tmdopt.TMD(66.4, 1e12, 500.0), prof)
    assert np.isposinf(f(1e12))
    assert float(f(4000.0)) == pytest.approx(float(tmdopt.simulate(CAR, tmdopt.TMD(66.4, 4000.0, 500.0), prof).rms.acc),
                                             rel=1e-12)
    got = np.asarray(jax.vmap(f)(jnp.array([4000.0, 1e12])))
    assert np.isfinite(got[0]) and np.isposinf(got[1])


def test_h2_metrics_with_a_traced_waviness_other_than_2_is_nan():
    f = jax.jit(lambda w: tmdopt.h2_metrics(CAR, T, tmdopt.RoadPSD(256e-6, 20.0, w)).acc)
    assert float(f(2.0)) == pytest.approx(float(tmdopt.h2_metrics(CAR, T, ROAD).acc), rel=1e-12)
    assert np.isnan(f(2.5)) and np.isnan(f(3.0))
    with pytest.raises(ValueError, match="waviness 2"):
        tmdopt.h2_metrics(CAR, T, tmdopt.RoadPSD(256e-6, 20.0, 2.5))


def test_the_gradient_at_a_non_physical_or_unstable_traced_design_is_nan_in_both_modes():
    """The value is inf; its derivative NaN (forward and reverse mode, per design under vmap), never the 0 of a
    plain where-mask; at a valid design both modes agree with a central difference."""
    def acc(c):
        return tmdopt.h2_metrics(CAR, tmdopt.TMD(66.4, 4000.0, c), ROAD).acc

    assert np.isposinf(jax.jit(acc)(-500.0))
    assert np.isnan(jax.grad(acc)(-500.0)) and np.isnan(jax.jacfwd(acc)(-500.0))
    g = np.asarray(jax.vmap(jax.grad(acc))(jnp.array([500.0, -500.0])))
    assert np.isfinite(g[0]) and np.isnan(g[1])
    h = 1e-3
    fd = (float(acc(500.0 + h)) - float(acc(500.0 - h))) / (2 * h)
    assert float(jax.grad(acc)(500.0)) == pytest.approx(fd, rel=1e-5)
    assert float(jax.jacfwd(acc)(500.0)) == pytest.approx(fd, rel=1e-5)
