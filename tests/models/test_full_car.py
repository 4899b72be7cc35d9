"""Full car: exact H2 on the two-track road against quadrature of h S hᴴ with the full 4×4 cross-spectral
matrix (coherence and delay in it) of an independent Newton's-law model; the coherent symmetric car against
the half car; the difference part alone; rigid road motions; position gradients against finite differences;
the tuned position against scipy; the coherence model against scipy's Bessel function."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
import scipy.special
from hypothesis import given, settings
from hypothesis import strategies as st

import tmdopt
from tmdopt.models.full_car import (FULL_CAR_METRICS, FullCar, FullCarTMD, full_car_metrics, full_car_model,
                                    full_car_params, full_car_plant)
from tmdopt.models.half_car import HalfCar, HalfCarTMD, half_car_metrics
from tmdopt.models.plant import metric_vector
from tmdopt.roads import coherence
from reference import four_track_rms, full_car_corners, full_car_newton, full_car_newton_response, full_car_fields

full_cars = full_car_fields.map(lambda d: FullCar(**d))

full_tmds = st.builds(FullCarTMD, m=st.floats(20, 200), k=st.floats(2e3, 4e4), c=st.floats(50, 1500),
                      s=st.floats(-0.8, 0.8), y=st.floats(-0.6, 0.6))


def quadrature_metrics(car, tmd, road, f=None, mode="two_track"):
    """RMS and a_w of the independent Newton's-law model by quadrature with the full 4×4 track cross-spectrum."""
    f = np.geomspace(1e-4, 1e6, 60001) if f is None else f
    return four_track_rms(full_car_newton_response(car, tmd, f)[..., :4], f, car, road, mode)


@settings(max_examples=6)
@given(full_cars, full_tmds, st.floats(8.0, 35.0))
def test_exact_h2_matches_quadrature_of_the_four_track_cross_spectrum(car, tmd, speed):
    """Every metric and the Wk-weighted seat a_w, exact (filters, warp term, delay) against an independent
    Newton's-law model integrated with the full 4×4 cross-spectral matrix, to the quadrature's accuracy."""
    road = tmdopt.ISO8608("C", speed)
    got = full_car_metrics(car, road, tmd, wk=True)
    want, aw = quadrature_metrics(car, tmd, road)
    names = FULL_CAR_METRICS[:13]
    np.testing.assert_allclose([got[k] for k in names], want, rtol=2e-5)
    np.testing.assert_allclose(got["wk_acc"], aw, rtol=2e-5)


@pytest.mark.slow
def test_band_limited_route_matches_the_cross_spectrum_at_another_waviness():
    """The quadrature route of a waviness ≠ 2 (2×2 track cross-spectrum inside tmdopt) against the 4×4 one."""
    car, tmd = FullCar(), FullCarTMD(100.0, 8000.0, 400.0, 0.5, 0.3)
    road = tmdopt.ISO8608("C", 20.0)._replace(waviness=2.0 + 1e-9)
    band = (0.2, 60.0)
    got = full_car_metrics(car, road, tmd, band=band)
    f = np.geomspace(*band, 200001)
    want, _ = quadrature_metrics(car, tmd, road, f=f)
    np.testing.assert_allclose([got[k] for k in FULL_CAR_METRICS[:13]], want, rtol=1e-5)


@settings(max_examples=8)
@given(full_cars, st.floats(20, 150), st.floats(3e3, 3e4), st.floats(100, 1200), st.floats(-0.8, 0.8), st.floats(8.0, 35.0))
def test_coherent_symmetric_car_is_the_half_car_with_axles_doubled(car, m, k, c, s, speed):
    """γ = 1, a symmetric car (seat and TMD on the centre line): no roll, and heave, pitch, seat, SWS and
    stroke equal the half car's with every axle quantity doubled (its DTL is the sum of the two corners)."""
    car = car._replace(y_seat=0.0)
    road = tmdopt.ISO8608("C", speed)
    fc = full_car_metrics(car, road, FullCarTMD(m, k, c, s, 0.0), mode="coherent", wk=True)
    hc = half_car_metrics(HalfCar(mb=car.mb, iy=car.iy, a=car.a, b=car.b, ks_front=2 * car.ks_front,
                                  ks_rear=2 * car.ks_rear, cb_front=2 * car.cb_front, cb_rear=2 * car.cb_rear,
                                  mw_front=2 * car.mw_front, mw_rear=2 * car.mw_rear, kt_front=2 * car.kt_front,
                                  kt_rear=2 * car.kt_rear, ct_front=2 * car.ct_front, ct_rear=2 * car.ct_rear,
                                  x_seat=car.x_seat), road, HalfCarTMD(m, k, c, s), wk=True)
    pairs = [("seat_acc", "seat_acc", 1), ("acc", "acc", 1), ("pitch_acc", "pitch_acc", 1), ("stroke", "stroke", 1),
             ("wk_acc", "wk_acc", 1)]
    pairs += [(f"sws_{ax}_{side}", f"sws_{ax}", 1) for ax in ("front", "rear") for side in ("left", "right")]
    pairs += [(f"dtl_{ax}_{side}", f"dtl_{ax}", 0.5) for ax in ("front", "rear") for side in ("left", "right")]
    np.testing.assert_allclose([fc[a] for a, _, _ in pairs], [hc[b] * x for _, b, x in pairs], rtol=1e-8)
    assert fc["roll_acc"] < 1e-6 * fc["pitch_acc"]


@settings(max_examples=8)
@given(full_cars, st.floats(8.0, 35.0))
def test_difference_part_alone_moves_no_heave_or_pitch_on_a_symmetric_car(car, speed):
    car = car._replace(y_seat=0.0)
    d = full_car_metrics(car, tmdopt.ISO8608("C", speed), FullCarTMD(100.0, 8000.0, 400.0, 0.3, 0.0), mode="difference")
    for k in ("seat_acc", "acc", "pitch_acc", "stroke"):
        assert d[k] < 1e-7 * d["roll_acc"], k
    assert d["roll_acc"] > 0 and d["sws_front_left"] > 0 and d["dtl_rear_right"] > 0


@given(full_cars, st.floats(-0.1, 0.1), st.floats(-0.05, 0.05), st.floats(-0.05, 0.05))
def test_rigid_road_motions_stretch_nothing_and_a_warp_does(car, z, pitch, roll):
    """A road plane (heave z, pitch, roll) rising under the car: the static shape follows it rigidly, every
    deflection and tire load of the static solution is zero, the road rows vanish on it; a warp deflects."""
    model, plant = full_car_model(1), full_car_plant(1)
    params = full_car_params(car, FullCarTMD(100.0, 8000.0, 400.0, 0.2, 0.1))
    x0 = np.array([z + x * pitch + y * roll for x, y in full_car_corners(car)])
    R = np.asarray(model.road_rows(params, plant.outputs))
    scale = np.abs(R).max()
    assert np.abs(R @ x0).max() <= 1e-10 * scale * max(np.abs(x0).max(), 1e-3)
    M, C, K, Kr, Cr, defl, _ = full_car_newton(car, FullCarTMD(100.0, 8000.0, 400.0, 0.2, 0.1))
    X = np.linalg.solve(K, Kr @ x0)  # the independent model's static solution
    assert max(abs(d @ X) for d in defl) <= 1e-9 * max(np.abs(x0).max(), 1e-6)
    warp = np.array([1.0, -1.0, -1.0, 1.0]) * 0.01
    Xw = np.linalg.solve(K, Kr @ warp)
    assert max(abs(d @ Xw) for d in defl) > 1e-5
    # the builder's road rows give the independent model's static deflections under the warp
    sws = R[4:8] @ warp
    np.testing.assert_allclose(sws, [d @ Xw for d in defl], rtol=1e-9, atol=1e-13)


@pytest.mark.slow
def test_position_gradient_equals_finite_differences():
    car, road = FullCar(), tmdopt.ISO8608("C", 20.0)
    plant = full_car_plant(1)
    base = full_car_params(car, FullCarTMD(120.0, 9000.0, 500.0, 0.4, 0.2))

    def seat(sy):
        p = dict(base, s_tmd=sy[0], y_tmd=sy[1])
        return metric_vector(plant, p, "random", road)[jnp.asarray([0, 3, 4])]

    x = jnp.asarray([0.4, 0.2])
    J = np.asarray(jax.jit(jax.jacfwd(seat))(x))
    f = jax.jit(seat)
    h = 1e-5
    fd = np.stack([(np.asarray(f(x + h * e)) - np.asarray(f(x - h * e))) / (2 * h) for e in np.eye(2)], axis=1)
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-9)
    assert np.abs(J).min() > 0  # both coordinates move the seat, the roll and the front-left SWS


@pytest.mark.slow
@pytest.mark.xdist_group("full-car-position")  # the same tuning as tests/cli/test_optimize_cli.py's full-car command
def test_tuned_position_agrees_with_scipy_on_the_exact_objective():
    """The gradient tuning of (s, y) alone (k, c fixed, no constraints) against scipy's L-BFGS-B with finite
    differences on the same exact objective; both in the body's footprint."""
    car, road = FullCar(), tmdopt.ISO8608("C", 20.0)
    r = tmdopt.optimize(0.1, car, road, tune=("s_tmd", "y_tmd"), constraints=(), starts=4)
    tmd = r.design.tmd

    def obj(sy):
        return full_car_metrics(car, road, tmd._replace(s=float(sy[0]), y=float(sy[1])))["seat_acc"]

    (xl, xh), (yl, yh) = tmdopt.models.full_car.footprint(car)
    best = min((scipy.optimize.minimize(obj, x0, method="L-BFGS-B", bounds=[(xl, xh), (yl, yh)]) for x0 in
                ([0.0, 0.0], [0.8, 0.4], [-1.0, -0.5])), key=lambda o: o.fun)
    assert r.design.metrics["seat_acc"] <= best.fun * (1 + 1e-7)
    np.testing.assert_allclose([tmd.s, tmd.y], best.x, atol=2e-3)


def test_isotropic_coherence_and_the_fit():
    x = np.geomspace(1e-3, 40.0, 60)
    np.testing.assert_allclose(coherence.isotropic_coherence(x / (2 * np.pi * 1.5), 1.5), x * scipy.special.k1(x),
                               rtol=1e-10)
    n = np.geomspace(0.011, 2.83, 300)
    for nc in (0.02, 0.1, 0.7):
        assert coherence.fit_nc(n, coherence.rational_coherence(n, nc)) == pytest.approx(nc, rel=1e-6)
    # the default: the isotropic road's best rational fit, inversely proportional to the track width
    assert coherence.default_nc(2.0) == pytest.approx(coherence.default_nc(1.0) / 2)
    iso = coherence.isotropic_coherence(n, 1.55)
    err = np.abs(coherence.rational_coherence(n, coherence.default_nc(1.55)) - iso).max()
    assert err < 0.05
    assert FullCar().coherence_nc == pytest.approx(coherence.default_nc(1.55))


@pytest.mark.parametrize("bad, match", [
    (lambda n: 1.5 * np.ones_like(n), r"coherence must be in \[0, 1\], got 1.5"),
    (lambda n: np.ones(3), "one value per frequency"),
    ("0.5", "coherence must be a function of n"),
])
def test_bad_coherence_is_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        coherence.coherence_values(bad, np.geomspace(0.02, 2.0, 50))
    if callable(bad):
        with pytest.raises(ValueError, match=match):
            coherence.fit_nc(np.geomspace(0.02, 2.0, 50), bad)


@pytest.mark.parametrize("change, match", [
    (dict(ix=-1.0), "FullCar.ix"), (dict(track_rear=0.0), "FullCar.track_rear"), (dict(arb_front=-5.0), "FullCar.arb_front"),
    (dict(coherence_nc=0.0), "FullCar.coherence_nc"), (dict(y_seat=2.0), "seat at .* outside the body's footprint"),
])
def test_bad_full_car_is_refused(change, match):
    with pytest.raises(ValueError, match=match):
        full_car_metrics(FullCar()._replace(**change), tmdopt.ISO8608("C", 20.0))


def test_tmd_outside_the_footprint_is_refused():
    with pytest.raises(ValueError, match=r"tmd at \(x, y\) = \(2, 0\) m is outside the body's footprint"):
        full_car_metrics(FullCar(), tmdopt.ISO8608("C", 20.0), FullCarTMD(100.0, 8000.0, 400.0, 2.0, 0.0))


def test_two_track_profiles_have_the_target_coherence():
    """Welch coherency Re(S_LR)/sqrt(S_LL S_RR) (scipy) of synthesized tracks, averaged over realizations,
    follows the target γ(n), for the exact model's n_c and for a user's function; each track keeps the ISO PSD."""
    import scipy.signal as sig
    road = tmdopt.ISO8608("C", 20.0)
    targets = (0.12, lambda n: np.exp(-n / 0.3))
    for target in targets:
        p = coherence.two_track_profile(jax.random.PRNGKey(7), road, target, length=2000.0, dt=0.005, num=24)
        x = np.asarray(p.x0)
        assert x.shape[:2] == (24, 2)
        fs = 1 / p.dt
        f, Sll = sig.welch(x[:, 0], fs, nperseg=1024, axis=-1)
        _, Srr = sig.welch(x[:, 1], fs, nperseg=1024, axis=-1)
        _, Slr = sig.csd(x[:, 0], x[:, 1], fs, nperseg=1024, axis=-1)
        n = f / road.speed
        sel = (n > 0.03) & (n < 1.5)
        got = np.real(Slr.mean(0))[sel] / np.sqrt(Sll.mean(0)[sel] * Srr.mean(0)[sel])
        want = coherence.rational_coherence(n[sel], target) if not callable(target) else target(n[sel])
        assert np.abs(got - want).mean() < 0.02 and np.abs(got - want).max() < 0.12
        iso = np.asarray(road.spatial_psd(n[sel])) / road.speed  # the temporal PSD of one track
        np.testing.assert_allclose(np.median(Sll.mean(0)[sel] / iso), 1.0, rtol=0.05)


def test_time_domain_on_two_tracks_matches_scipy_with_the_warp():
    """The full car on a two-track profile against scipy's dlsim of the independent Newton's-law model in
    absolute coordinates (road displacements as states, so the static warp is in it), RMS per output."""
    import scipy.signal as sig
    car, tmd = FullCar(), FullCarTMD(100.0, 8000.0, 400.0, 0.5, 0.3)
    speed, dt = 20.0, 2e-3  # τ = 2.6 / 20 = 0.13 s = 65 samples
    p = coherence.two_track_profile(jax.random.PRNGKey(3), tmdopt.ISO8608("C", speed), car.coherence_nc,
                                    length=300.0, dt=dt)
    got = full_car_metrics(car, p, tmd, speed=speed)
    x0 = np.asarray(p.x0)
    m = 65
    rear = [np.concatenate([np.full(m, t[0]), t[:-m]]) for t in x0]
    tracks = np.stack([x0[0], x0[1], rear[0], rear[1]], axis=1)  # (N, 4)
    u = np.diff(tracks, axis=0, append=tracks[-1:] + (tracks[-1:] - tracks[-2:-1])) / dt
    M, C, K, Kr, Cr, defl, _ = full_car_newton(car, tmd)
    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n), np.zeros((n, 4))], [-Mi @ K, -Mi @ C, Mi @ Kr],
                  [np.zeros((4, 2 * n + 4))]])
    B = np.concatenate([np.zeros((n, 4)), Mi @ Cr, np.eye(4)])
    seat = np.array([1.0, car.x_seat, car.y_seat] + [0.0] * (n - 3))
    acc_rows = np.concatenate([-Mi @ K, -Mi @ C, Mi @ Kr], axis=1)
    Crow = [seat @ acc_rows, acc_rows[0], acc_rows[1], acc_rows[2]]
    Drow = [seat @ Mi @ Cr, (Mi @ Cr)[0], (Mi @ Cr)[1], (Mi @ Cr)[2]]
    for d in defl:
        Crow.append(np.concatenate([d, np.zeros(n + 4)]))
        Drow.append(np.zeros(4))
    for i, ax in enumerate(["front", "front", "rear", "rear"]):
        r = np.zeros(2 * n + 4)
        r[3 + i], r[2 * n + i] = 1.0, -1.0
        Crow.append(getattr(car, f"kt_{ax}") * r)
        Drow.append(np.zeros(4))
    Cm, Dm = np.stack(Crow), np.stack(Drow)
    x_init = np.concatenate([np.linalg.solve(K, Kr @ tracks[0]), np.zeros(n), tracks[0]])  # at rest on the road
    _, y, _ = sig.dlsim(sig.cont2discrete((A, B, Cm, Dm), dt, method="zoh"), u, x0=x_init)
    want = np.sqrt(np.mean(y ** 2, axis=0))
    np.testing.assert_allclose([got[k] for k in FULL_CAR_METRICS[:12]], want, rtol=1e-7)


def test_a_measured_two_track_file_is_read_and_its_coherence_fitted(tmp_path):
    """Synthesized tracks written as a three-column CSV (mm) and as two one-track files: read back, their
    Welch coherency fitted by fit_nc recovers the n_c they were made with; mismatched files are refused."""
    from tmdopt.roads.two_track import estimate_coherence, load_two_track
    road = tmdopt.ISO8608("C", 20.0)
    p = coherence.two_track_profile(jax.random.PRNGKey(11), road, 0.15, length=20000.0, dt=0.005)
    x = np.asarray(p.x0)
    s = np.arange(x.shape[1]) * 0.1
    f = tmp_path / "tracks.csv"
    np.savetxt(f, np.c_[s, 1e3 * x[0], 1e3 * x[1]], delimiter=",", header="distance_m,left_mm,right_mm", comments="")
    tt = load_two_track(str(f))
    np.testing.assert_allclose(tt.left.elevation, x[0], atol=1e-9)
    n, g, k = estimate_coherence(tt, band=(0.02, 1.0), segment=100.0)
    assert k > 100
    assert coherence.fit_nc(n, g, band=(0.02, 1.0)) == pytest.approx(0.15, rel=0.12)
    assert tt.time_profile(20.0).x0.shape == (2, x.shape[1])
    s, x = s[:2000], x[:, :2000]  # the two-file reading and its refusals need no long record
    for side, col in (("l", 0), ("r", 1)):
        np.savetxt(tmp_path / f"{side}.csv", np.c_[s, x[col]], delimiter=",", header="distance_m,elevation_m", comments="")
    two = load_two_track(str(tmp_path / "l.csv"), str(tmp_path / "r.csv"))
    np.testing.assert_allclose(two.right.elevation, x[1], atol=1e-12)
    np.savetxt(tmp_path / "short.csv", np.c_[s[:-5], x[1][:-5]], delimiter=",", header="distance_m,elevation_m", comments="")
    with pytest.raises(ValueError, match="different lengths"):
        load_two_track(str(tmp_path / "l.csv"), str(tmp_path / "short.csv"))
    np.savetxt(tmp_path / "coarse.csv", np.c_[2 * s, x[1]], delimiter=",", header="distance_m,elevation_m", comments="")
    with pytest.raises(ValueError, match="different spacings"):
        load_two_track(str(tmp_path / "l.csv"), str(tmp_path / "coarse.csv"))
    (tmp_path / "bad.csv").write_text("distance_m,left_m,right_m\n0,0,0\n0.1,0.001\n")
    with pytest.raises(ValueError, match=r"bad.csv:3: expected three columns"):
        load_two_track(str(tmp_path / "bad.csv"))


def test_a_users_coherence_function_through_quadrature():
    """A user's γ(n): the exact model's own γ agrees with the exact H2 (to the band's truncation), γ = 1 with the
    coherent road, a published-style exponential form lies between; values outside [0, 1] are refused."""
    car, tmd = FullCar(), FullCarTMD(100.0, 8000.0, 400.0, 0.5, 0.3)
    road = tmdopt.ISO8608("C", 20.0)
    band = (1e-3, 3e3)
    own = full_car_metrics(car, road, tmd, coherence=lambda n: coherence.rational_coherence(n, car.coherence_nc),
                           band=band, wk=True)
    exact = full_car_metrics(car, road, tmd, wk=True)
    for k in ("seat_acc", "acc", "pitch_acc", "roll_acc", "sws_front_left", "stroke", "wk_acc"):
        assert own[k] == pytest.approx(exact[k], rel=1e-4), k
    one = full_car_metrics(car, road, tmd, coherence=lambda n: np.ones_like(n), band=band)
    assert one["roll_acc"] == pytest.approx(full_car_metrics(car, road, tmd, mode="coherent")["roll_acc"], rel=1e-4)
    expo = full_car_metrics(car, road, tmd, coherence=lambda n: np.exp(-n / 0.1), band=band)
    assert 0 < expo["roll_acc"] < full_car_metrics(car, road, tmd, coherence=lambda n: np.zeros_like(n), band=band)["roll_acc"]
    with pytest.raises(ValueError, match=r"coherence must be in \[0, 1\]"):
        full_car_metrics(car, road, tmd, coherence=lambda n: 2 * np.ones_like(n))
