"""Road profiles (harmonic superposition, sine, user samples) and the Welch PSD estimate."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal as sig
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

import tmdopt
from tmdopt.roads import profiles as P
from tmdopt.roads.spectra import history_psd, welch

roads = st.builds(
    tmdopt.RoadPSD,
    gd0=st.sampled_from([16e-6, 256e-6, 4096e-6]),
    speed=st.floats(5.0, 40.0),
    waviness=st.floats(1.5, 3.0),
    n0=st.just(0.1),
)


@settings(max_examples=6, phases=[Phase.explicit, Phase.reuse, Phase.generate])
@given(roads, st.sampled_from([37.3, 150.0, 400.0]), st.integers(0, 2**31 - 1))
def test_variance_is_sum_gd_dn_exactly(road, length, seed):
    dt = 1e-3
    z, h = P.spatial_profile(jax.random.key(seed), road, length, road.speed * dt)
    period = np.asarray(z)[:-1]  # one period (the last sample repeats the first)
    # independent amplitude formula: A_i = sqrt(2 Gd(n_i) dn), n_i = i / L
    L = h.length
    n = h.index / L
    np.testing.assert_allclose(h.n, n, rtol=1e-14)
    gd = road.gd0 * (n / 0.1) ** (-road.waviness)
    np.testing.assert_allclose(h.amplitude, np.sqrt(2 * gd / L), rtol=1e-13)
    want = np.sum(gd / L)
    np.testing.assert_allclose(np.mean(period**2), want, rtol=1e-10)
    assert abs(np.mean(period)) < 1e-12 * np.sqrt(want)
    # numpy FFT recovers exactly the amplitudes on the harmonic bins and nothing else
    spec = np.abs(np.fft.rfft(period)) * 2 / period.size
    np.testing.assert_allclose(spec[h.index], h.amplitude, rtol=1e-9)
    others = np.delete(spec, h.index)
    assert others.max() < 1e-10 * h.amplitude.max()
    lo, hi = h.band
    assert lo >= 0.011 - 1 / L and hi <= 2.83 + 1 / L


def test_random_profile_time_grid_seeds_and_keys():
    road = tmdopt.ISO8608("C", 20.0)
    prof = P.random_profile(jax.random.key(7), road, num=3)  # paper: 400 m at 20 m/s, 1 kHz
    assert prof.x0.shape == (3, 20001) and prof.dt == 1e-3
    np.testing.assert_allclose(prof.t[-1], 20.0)
    assert not np.allclose(prof.x0[0], prof.x0[1])
    z, _ = P.spatial_profile(jax.random.key(7), road, 400.0, 0.02, num=3)
    np.testing.assert_array_equal(np.asarray(z), np.asarray(prof.x0))
    keys = jax.random.split(jax.random.key(7), 3)
    np.testing.assert_array_equal(np.asarray(P.random_profile(keys, road).x0), np.asarray(prof.x0))
    one = P.random_profile(keys[1], road)
    np.testing.assert_array_equal(np.asarray(one.x0), np.asarray(prof.x0[1]))
    raw = P.random_profile(jax.random.PRNGKey(3), road)
    assert raw.x0.shape == (20001,)


def test_welch_psd_of_profile_within_3db_of_gd():
    road = tmdopt.ISO8608("D", 20.0)
    dx = 0.02
    z, h = P.spatial_profile(jax.random.key(11), road, 400.0, dx, num=16)
    f, Pz = welch(z[:, :-1], 1.0 / dx, nperseg=4096)
    Pm = np.asarray(Pz).mean(0)
    sel = (f >= 0.1) & (f <= 2.0)
    ratio_db = 10 * np.log10(Pm[sel] / (road.gd0 * (f[sel] / 0.1) ** -2.0))
    assert np.all(np.abs(ratio_db) < 3.0), ratio_db.min()


@pytest.mark.parametrize("nperseg,noverlap", [(256, None), pytest.param(300, 100, marks=pytest.mark.slow),
                                              pytest.param(64, 0, marks=pytest.mark.slow), (1001, 500)])
def test_welch_matches_scipy(nperseg, noverlap):
    x = np.random.default_rng(nperseg).standard_normal((2, 3, 4000)).cumsum(-1)
    f, p = welch(x, 250.0, nperseg, noverlap)
    f2, p2 = sig.welch(x, 250.0, nperseg=nperseg, noverlap=noverlap)
    np.testing.assert_allclose(np.asarray(f), f2, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(p), p2, rtol=1e-10, atol=1e-14 * p2.max())


def test_history_psd_shapes():
    h = tmdopt.Metrics(*(jnp.asarray(np.random.default_rng(i).standard_normal(3000)) for i in range(3)))
    f, m = history_psd(h, 1e-3, nperseg=512)
    f2, p2 = sig.welch(np.asarray(h.dtl), 1e3, nperseg=512)
    np.testing.assert_allclose(np.asarray(m.dtl), p2, rtol=1e-10)


def test_sine_sampled_and_from_distance():
    prof = P.sine_profile(tmdopt.Sine(0.06, 2.0), duration=1.0, dt=1e-3)
    t = np.arange(1001) * 1e-3
    np.testing.assert_allclose(np.asarray(prof.x0), 0.06 * np.sin(2 * np.pi * 2.0 * t), atol=1e-15)
    batched = P.sine_profile(tmdopt.Sine(jnp.array([0.01, 0.02]), 2.0), duration=0.5, dt=1e-3)
    assert batched.x0.shape == (2, 501)
    z = np.random.default_rng(0).standard_normal(101)
    tp = P.from_distance(z, dx=0.1, speed=7.0, dt=1e-2)
    s = np.arange(tp.n_samples) * 0.07
    np.testing.assert_allclose(np.asarray(tp.x0), np.interp(s, np.arange(101) * 0.1, z), rtol=1e-13)
    assert s[-1] <= 10.0 + 1e-12 and s[-1] + 0.07 > 10.0


def test_bad_inputs_name_the_value():
    road = tmdopt.ISO8608("C", 20.0)
    key = jax.random.key(0)
    with pytest.raises(ValueError, match="length"):
        P.random_profile(key, road, length=-5.0)
    with pytest.raises(ValueError, match="speed"):
        P.random_profile(key, tmdopt.RoadPSD(256e-6, -20.0))
    with pytest.raises(ValueError, match="dt"):
        P.random_profile(key, road, dt=0.0)
    with pytest.raises(ValueError, match="Nyquist"):
        P.random_profile(key, road, band=(0.1, 30.0))
    with pytest.raises(ValueError, match="no harmonic"):
        P.random_profile(key, road, length=10.0, band=(0.011, 0.05))
    with pytest.raises(ValueError, match="nan"):
        P.sampled_profile(np.array([0.0, np.nan, 0.1]), 1e-3)
    with pytest.raises(ValueError, match="dt"):
        P.sampled_profile(np.zeros(10), -1e-3)
    with pytest.raises(ValueError, match="duration"):
        P.sine_profile(tmdopt.Sine(), duration=-1.0)
    with pytest.raises(ValueError, match="nperseg"):
        welch(np.zeros(100), 1.0, nperseg=200)
