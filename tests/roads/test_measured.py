"""Measured road profiles (tmdopt.roads.measured): reading, PSD, ISO 8608 fit, time-domain metrics of a file."""

import numpy as np
import pytest
import scipy.signal

import tmdopt
from tmdopt.roads.measured import (MIN_SAMPLES, fit_iso8608, load_profile, measured_profile, profile_psd, third_octave,
                             time_profile)

CLASS_GD0 = {"B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6}


def cosine_sum(seed, w, gd0=1.0, length=1000.0, dx=0.1, n_lo=0.008, n_hi=3.5, dn=None):
    """Independent generator: z(s) = sum sqrt(2 Gd(n_i) dn) cos(2 pi n_i s + phi_i), one frequency drawn
    uniformly in each cell of width dn (not on a DFT grid), uniform phases."""
    rng = np.random.default_rng(seed)
    dn = 1.0 / length if dn is None else dn
    n = np.arange(n_lo, n_hi, dn) + rng.uniform(0.0, dn, int(np.ceil((n_hi - n_lo) / dn)))[: np.arange(n_lo, n_hi, dn).size]
    amp = np.sqrt(2.0 * gd0 * (n / 0.1) ** (-w) * dn)
    phi = rng.uniform(0.0, 2 * np.pi, n.size)
    s = np.arange(int(round(length / dx)) + 1) * dx
    z = np.zeros_like(s)
    for i in range(0, n.size, 400):
        z += np.cos(2 * np.pi * np.outer(s, n[i:i + 400]) + phi[i:i + 400]) @ amp[i:i + 400]
    return s, z


def _write(path, s, z, header="distance_m,elevation_m", scale=1.0, fmt="{:.4f},{:.9g}", comments=("# test profile",)):
    with open(path, "w") as f:
        for c in comments:
            f.write(c + "\n")
        if header:
            f.write(header + "\n")
        for a, b in zip(s, z):
            f.write(fmt.format(a, b * scale) + "\n")
    return str(path)


# ------------------------------------------------------------------ reading


def test_csv_header_units_comments(tmp_path):
    s = np.arange(200) * 0.05
    z = 0.01 * np.sin(2 * np.pi * s / 3.0)
    p = load_profile(_write(tmp_path / "a.csv", s, z, "distance (m), elevation (mm)", 1e3, comments=("# a", "% b", "// c")))
    assert p.units == "mm" and not p.resampled and p.n_samples == 200
    np.testing.assert_allclose(p.elevation, z, atol=1e-12)
    np.testing.assert_allclose(p.dx, 0.05, rtol=1e-12)
    q = load_profile(_write(tmp_path / "b.txt", s, z, None, 1e3, "{:.4f}\t{:.9g}"), units="mm")
    np.testing.assert_allclose(q.elevation, z, atol=1e-12)
    r = load_profile(_write(tmp_path / "c.txt", s, z, None, 1.0, "{:.4f} ; {:.9g}"))
    assert r.units == "m"
    np.testing.assert_allclose(r.elevation, z, atol=1e-12)
    with pytest.raises(ValueError, match=r"c\.csv:2: the header says elevation in mm"):
        load_profile(_write(tmp_path / "c.csv", s, z, "s_m,z_mm", 1e3), units="m")


def test_non_uniform_spacing_is_resampled_linearly(tmp_path):
    rng = np.random.default_rng(0)
    s = np.cumsum(rng.uniform(0.05, 0.15, 500))
    z = np.sin(s)
    p = load_profile(_write(tmp_path / "n.csv", s, z, fmt="{:.12g},{:.12g}"))
    assert p.resampled and p.raw_spacing[0] < p.dx < p.raw_spacing[2]
    np.testing.assert_allclose(p.dx, np.median(np.diff(s)), rtol=1e-9)
    np.testing.assert_allclose(p.elevation, np.interp(s[0] + p.distance, s, z), atol=1e-12)
    # rounding of printed distances is not non-uniformity
    u = load_profile(_write(tmp_path / "u.csv", np.arange(300) * 0.1 + 1e-4 * rng.uniform(-1, 1, 300), np.zeros(300)))
    assert not u.resampled


@pytest.mark.parametrize("rows, where, words", [
    (["0,0", "0.1,nan"], ":3:", "elevation is nan"),
    (["0,0", "0.1,0", "0.1,0"], ":4:", "not greater than the previous"),
    (["0,0", "0.2,0", "0.1,0"], ":4:", "not greater than the previous"),
    (["0,0", "0.1,0,3"], ":3:", "two columns"),
    (["0,0", "0.1,abc"], ":3:", "expected two numbers"),
])
def test_malformed_files_name_the_line(tmp_path, rows, where, words):
    path = tmp_path / "bad.csv"
    path.write_text("distance,elevation\n" + "\n".join(rows) + "\n" + "\n".join(f"{1 + i},0" for i in range(80)) + "\n")
    with pytest.raises(ValueError) as e:
        load_profile(str(path))
    assert str(e.value).startswith(str(path) + where) and words in str(e.value), str(e.value)


def test_too_few_samples_and_too_short(tmp_path):
    s = np.arange(MIN_SAMPLES - 1) * 0.1
    with pytest.raises(ValueError, match=f"{MIN_SAMPLES - 1} samples; a profile needs at least {MIN_SAMPLES}"):
        load_profile(_write(tmp_path / "few.csv", s, s))
    s = np.arange(1000) * 0.1  # 100 m < 2 / 0.011 m
    p = load_profile(_write(tmp_path / "short.csv", s, np.sin(s)))
    with pytest.raises(ValueError, match="too short for the band's lower edge 0.011"):
        profile_psd(p)
    profile_psd(p, band=(0.05, 2.83))  # a higher band fits
    coarse = measured_profile(np.arange(3000) * 0.25, np.zeros(3000))
    with pytest.raises(ValueError, match="too coarse"):
        profile_psd(coarse)


def test_crg_file_through_pyopencrg(tmp_path):
    crg = pytest.importorskip("pyopencrg")
    s, z = np.arange(400) * 0.1, 0.01 * np.sin(np.arange(400) * 0.3)
    road = crg.generate.from_longitudinal_profile(s, z, width=3.0, v_inc=0.5)
    path = str(tmp_path / "r.crg")
    road.save(path, fmt="LDFI")
    p = load_profile(path)
    assert p.n_samples == 400
    np.testing.assert_allclose(p.dx, 0.1, rtol=1e-9)
    np.testing.assert_allclose(p.elevation - p.elevation[0], z - z[0], atol=1e-6)


def test_two_track_crg_reads_the_long_sections_at_half_the_track_each_side(tmp_path):
    """An OpenCRG surface whose left (v > 0) and right sides differ: ``load_two_track(track=)`` returns the long
    sections at v = +track/2 (left) and −track/2 (right); no track width is refused."""
    crg = pytest.importorskip("pyopencrg")
    from tmdopt.roads.two_track import load_two_track

    u = np.arange(500) * 0.1
    v = np.arange(-1.5, 1.5 + 1e-9, 0.25)
    zl, zr = 0.01 * np.sin(0.3 * u), 0.004 * np.cos(0.17 * u)
    w = (v + 0.75) / 1.5  # 0 at the right track (v = -0.75), 1 at the left one (v = +0.75), linear across
    z = zr[:, None] + (zl - zr)[:, None] * w[None, :]
    path = str(tmp_path / "tt.crg")
    crg.generate.CrgRoad(z, u_inc=0.1, v=v).save(path, fmt="LDFI")
    tt = load_two_track(path, track=1.5)
    for got, want in ((tt.left, zl), (tt.right, zr)):
        assert got.n_samples == 500
        np.testing.assert_allclose(got.dx, 0.1, rtol=1e-9)
        np.testing.assert_allclose(got.elevation - got.elevation[0], want - want[0], atol=1e-6)
    with pytest.raises(ValueError, match="track="):
        load_two_track(path)


# ------------------------------------------------------------------ PSD and fit


def test_psd_is_scipy_welch_of_the_slope_over_the_difference_gain():
    s, z = cosine_sum(3, 2.0, 1e-4, length=400.0, dx=0.1, dn=0.01)
    p = measured_profile(s, z)
    est = profile_psd(p)
    nper = int(np.ceil(2 / 0.011 / 0.1 - 1e-9))
    f, P = scipy.signal.welch(np.diff(z) / 0.1, fs=10.0, window="hann", nperseg=nper, detrend="constant")
    gain = (2 * np.sin(np.pi * f[1:] * 0.1) / 0.1) ** 2
    np.testing.assert_allclose(est.n, f[1:], rtol=1e-12)
    np.testing.assert_allclose(est.psd, P[1:] / gain, rtol=1e-9, atol=1e-12 * P[1:].max() / gain.max())
    assert est.averages == (len(z) - 1 - nper // 2) // (nper - nper // 2)


def test_psd_integrates_to_a_sine_variance():
    s = np.arange(20001) * 0.05
    z = 0.02 * np.sin(2 * np.pi * 0.5 * s) + 1e-3 * s  # a trend must not matter
    est = profile_psd(measured_profile(s, z))
    dn = est.n[1] - est.n[0]
    sel = np.abs(est.n - 0.5) < 0.05
    np.testing.assert_allclose(np.sum(est.psd[sel]) * dn, 0.02**2 / 2, rtol=2e-3)


def test_third_octave_means():
    n = np.linspace(0.011, 2.83, 1000)
    c, m, k = third_octave(n, n**-2)
    assert np.all(np.diff(c) > 0) and k.sum() == 1000
    assert np.all(np.abs(np.log2(c[1:] / c[:-1]) - 1 / 3) < 1e-12)


def test_fit_recovers_a_known_road_fast():
    s, z = cosine_sum(11, 2.5, dn=0.002)
    for cls, gd0 in CLASS_GD0.items():
        fit = fit_iso8608(profile_psd(measured_profile(s, np.sqrt(gd0) * z)))
        assert fit.road_class == cls
        assert abs(np.log(fit.gd0 / gd0)) < 4 * fit.se_log_gd0 and abs(fit.waviness - 2.5) < 4 * fit.se_waviness
        assert fit.error_db < 2.0 and fit.r2 > 0.98 and fit.averages == 9


@pytest.mark.slow
@pytest.mark.parametrize("w", [2.0, 2.5])
def test_fit_within_the_scatter_over_seeds(w):
    fits = []
    for seed in range(6):
        s, z = cosine_sum(seed, w)
        row = []
        for cls, gd0 in CLASS_GD0.items():
            f = fit_iso8608(profile_psd(measured_profile(s, np.sqrt(gd0) * z)))
            assert f.road_class == cls
            row.append((f.gd0 / gd0, f.waviness, f.se_log_gd0, f.se_waviness))
        fits.append(row)
    a = np.array(fits)  # (seeds, classes, 4)
    ratio, wav = a[..., 0], a[..., 1]
    k = a.shape[0]
    for j in range(len(CLASS_GD0)):
        sd_g, sd_w = np.std(np.log(ratio[:, j]), ddof=1), np.std(wav[:, j], ddof=1)
        assert abs(np.mean(np.log(ratio[:, j]))) < 3 * sd_g / np.sqrt(k)
        assert abs(np.mean(wav[:, j]) - w) < 3 * sd_w / np.sqrt(k)
        assert sd_g < 0.12 and sd_w < 0.06  # measured: 0.064 and 0.034 (1000 m at 0.1 m, 9 averages)
        # the reported standard errors are approximate: 0.55x the spread over seeds here (the sandwich sees the
        # scatter inside one realization; a deterministic-amplitude cosine sum has less of it than a Gaussian road)
        assert 0.4 < np.mean(a[:, j, 2]) / sd_g < 2.5 and 0.4 < np.mean(a[:, j, 3]) / sd_w < 2.5


@pytest.mark.slow
def test_fit_on_roadprofile_package():
    rp = pytest.importorskip("roadprofile")
    np.random.seed(0)
    for w, gd0, cls in ((2.0, 256e-6, "C"), (2.5, 1024e-6, "D")):
        g = rp.RoadProfile(Gdn0=gd0)
        g.w = w
        prof = g.generate(L=1000.0, dx=0.1)
        fit = fit_iso8608(profile_psd(measured_profile(prof.x, prof.profile)))
        assert fit.road_class == cls
        assert abs(np.log(fit.gd0 / gd0)) < 4 * fit.se_log_gd0 and abs(fit.waviness - w) < 4 * fit.se_waviness


# ------------------------------------------------------------------ time domain on a profile file


def _dlsim_rms(car, tmd, x0, dt):
    """Independent: the quarter car + TMD written out by hand, scipy ZOH discretization and dlsim."""
    mb, mw, ks, cb, kt, ct = (float(v) for v in car)
    m, k, c = (float(v) for v in tmd)
    # x = [xb - x0, xw - x0, xt - x0, vb, vw, vt], u = road velocity
    A = np.zeros((6, 6))
    A[0, 3] = A[1, 4] = A[2, 5] = 1.0
    A[3] = [-(ks + k) / mb, ks / mb, k / mb, -(cb + c) / mb, cb / mb, c / mb]
    A[4] = [ks / mw, -(ks + kt) / mw, 0, cb / mw, -(cb + ct) / mw, 0]
    A[5] = [k / m, 0, -k / m, c / m, 0, -c / m]
    B = np.array([[-1.0], [-1.0], [-1.0], [0.0], [ct / mw], [0.0]])
    C = np.array([A[3], [1, -1, 0, 0, 0, 0], [0, kt, 0, 0, 0, 0]])
    D = np.zeros((3, 1))
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, D), dt, method="zoh")
    v = np.diff(x0) / dt
    u = np.concatenate([v, v[-1:]])
    _, y, _ = scipy.signal.dlsim((Ad, Bd, Cd, Dd, dt), u)
    return np.sqrt(np.mean(y**2, axis=0))


def test_time_profile_of_a_file_is_its_samples(tmp_path):
    s = np.arange(300) * 0.1
    z = 0.01 * np.sin(s)
    path = _write(tmp_path / "p.csv", s, z, "distance_m,elevation_mm", 1e3, "{:.2f},{:.6f}")
    raw = np.loadtxt(path, delimiter=",", comments="#", skiprows=2)
    prof = time_profile(load_profile(path), 20.0)
    np.testing.assert_allclose(prof.dt, 0.1 / 20.0, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(prof.x0), raw[:, 1] * 1e-3 - np.mean(raw[:, 1] * 1e-3), atol=1e-15)
    fine = time_profile(load_profile(path), 20.0, dt=1e-3)  # 1 kHz: linear interpolation between the samples
    t = np.arange(fine.n_samples) * 1e-3
    np.testing.assert_allclose(np.asarray(fine.x0), np.interp(20.0 * t, s, np.asarray(prof.x0)), atol=1e-15)


@pytest.mark.slow
@pytest.mark.parametrize("vehicle, speed", [("paper_car", 20.0), ("heavy_truck", 13.0)])
def test_time_domain_metrics_of_a_file_equal_dlsim(tmp_path, vehicle, speed):
    s, z = cosine_sum(5, 2.0, 256e-6, length=200.0, dx=0.1, dn=0.01)
    path = _write(tmp_path / "p.csv", s, z, "distance_m,elevation_mm", 1e3, "{:.2f},{:.6f}")
    raw = np.loadtxt(path, delimiter=",", comments="#", skiprows=2)
    car = tmdopt.load_vehicle(vehicle).car
    tmd = tmdopt.paper_tmd(0.1, car)
    prof = time_profile(load_profile(path), speed)
    dt = 0.1 / speed
    np.testing.assert_allclose(prof.dt, dt, rtol=1e-12)
    m = tmdopt.metrics_of(car, tmd, prof)
    ref = _dlsim_rms(car, tmd, raw[:, 1] * 1e-3, dt)
    np.testing.assert_allclose([m["acc"], m["sws"], m["dtl"]], ref, rtol=1e-8)


def test_fixed_waviness_fits_gd0_alone():
    s, z = cosine_sum(2, 2.0, 256e-6, dn=0.002)
    psd = profile_psd(measured_profile(s, z))
    free, fixed = fit_iso8608(psd), fit_iso8608(psd, waviness=2.0)
    assert fixed.waviness == 2.0 and not fixed.waviness_fitted and fixed.se_waviness == 0 and free.waviness_fitted
    # with w fixed, the Whittle Gd(n0) is the weighted mean of P (n/n0)^w: check it by hand
    sel = (psd.n >= 0.011) & (psd.n <= 2.83)
    n, p = psd.n[sel], psd.psd[sel]
    idx = np.floor(3 * np.log2(n / 0.011) + 1e-12).astype(int)
    u = 1.0 / np.bincount(idx)[idx]
    np.testing.assert_allclose(fixed.gd0, np.sum(u * p * (n / 0.1) ** 2) / np.sum(u), rtol=1e-12)
    assert abs(np.log(fixed.gd0 / 256e-6)) < 4 * fixed.se_log_gd0 and fixed.road_class == "C"


def test_segment_and_flat_road_messages_say_what_is_wrong():
    """A segment too short names the spacing and the least useful length; one longer than the profile says so
    (not "a higher band"); a flat profile has no roughness (not "0 PSD bins")."""
    x = np.arange(0.0, 200.0, 0.05)
    prof = tmdopt.measured_profile(x, 1e-3 * np.sin(x))
    with pytest.raises(ValueError, match=r"segment 0.001 m is at most 0.2 m.*longer segment") as e:
        tmdopt.profile_psd(prof, segment=0.001)
    assert "nperseg" not in str(e.value)
    with pytest.raises(ValueError, match=r"segment 1e\+06 m is longer than the profile.*shorter segment") as e:
        tmdopt.profile_psd(prof, segment=1e6)
    assert "higher band" not in str(e.value)
    flat = tmdopt.profile_psd(tmdopt.measured_profile(x, 0.0 * x))
    with pytest.raises(ValueError, match="PSD is zero over the band") as e:
        tmdopt.fit_iso8608(flat)
    assert "0 PSD bins" not in str(e.value)
