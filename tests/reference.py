"""Independent reference implementations used only by the tests.

Written directly from Newton's law as stated in the developers' brief, in
numpy, sharing no code with tmdopt.
"""

import numpy as np
import scipy.linalg as sla
import scipy.signal
from hypothesis import strategies as st


def qc_mck(mb, mw, ks, cb, kt, ct=0.0, mt=None, kd=None, cd=None):
    """M, C, K and road vectors (Kr, Cr) for x = [x_b, x_w, (x_t)]:
    M x'' + C x' + K x = Kr x0 + Cr x0'."""
    if mt is None:
        M = np.diag([mb, mw])
        K = np.array([[ks, -ks], [-ks, ks + kt]])
        C = np.array([[cb, -cb], [-cb, cb + ct]])
        return M, C, K, np.array([0.0, kt]), np.array([0.0, ct])
    M = np.diag([mb, mw, mt])
    K = np.array([[ks + kd, -ks, -kd], [-ks, ks + kt, 0.0], [-kd, 0.0, kd]])
    C = np.array([[cb + cd, -cb, -cd], [-cb, cb + ct, 0.0], [-cd, 0.0, cd]])
    return M, C, K, np.array([0.0, kt, 0.0]), np.array([0.0, ct, 0.0])


def qc_relative_ss(mb, mw, ks, cb, kt, ct=0.0, mt=None, kd=None, cd=None):
    """State space in road-relative coordinates, input road velocity,
    outputs [acc_b, sws, dtl]. Written out equation by equation."""
    tmd = mt is not None
    n = 3 if tmd else 2
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, 1))
    # z_i' = v_i - v0
    for i in range(n):
        A[i, n + i] = 1.0
        B[i, 0] = -1.0
    zb, zw, vb, vw = 0, 1, n, n + 1
    # body: mb vb' = -ks (zb - zw) - cb (vb - vw) - kd (zb - zt) - cd (vb - vt)
    rowb = np.zeros(2 * n)
    rowb[zb] += -ks; rowb[zw] += ks; rowb[vb] += -cb; rowb[vw] += cb
    roww = np.zeros(2 * n)
    roww[zb] += ks; roww[zw] += -ks - kt; roww[vb] += cb; roww[vw] += -cb - ct
    bw = ct / mw  # - ct (vw - v0)
    if tmd:
        zt, vt = 2, 5
        rowb[zb] += -kd; rowb[zt] += kd; rowb[vb] += -cd; rowb[vt] += cd
        rowt = np.zeros(2 * n)
        rowt[zb] += kd; rowt[zt] += -kd; rowt[vb] += cd; rowt[vt] += -cd
        A[vt] = rowt / mt
    A[vb] = rowb / mb
    A[vw] = roww / mw
    B[vw, 0] = bw
    C = np.zeros((3, 2 * n))
    C[0] = A[vb]
    C[1, zb] = 1.0; C[1, zw] = -1.0
    C[2, zw] = kt
    return A, B, C


def qc_road_response(freqs_hz, **kw):
    """Complex response from road displacement to [acc_b, sws, dtl] by solving
    (K - w² M + j w C) X = Kr + j w Cr at each frequency."""
    M, C, K, Kr, Cr = qc_mck(**kw)
    kt = kw["kt"]
    out = []
    for f in np.atleast_1d(freqs_hz):
        w = 2 * np.pi * f
        X = np.linalg.solve(K - w**2 * M + 1j * w * C, Kr + 1j * w * Cr)
        out.append([-(w**2) * X[0], X[0] - X[1], kt * (X[1] - 1.0)])
    return np.array(out)


# --- hypothesis strategies over physically sensible quarter cars and TMDs
cars = st.fixed_dictionaries(
    dict(
        mb=st.floats(200.0, 600.0),
        mw=st.floats(25.0, 70.0),
        ks=st.floats(1.0e4, 6.0e4),
        cb=st.floats(500.0, 4000.0),
        kt=st.floats(1.0e5, 4.0e5),
    )
)
tmd_ratios = st.tuples(st.floats(0.01, 0.3), st.floats(0.5, 1.6), st.floats(0.03, 0.4))  # mu, f, zeta


def tmd_from(car, ratios):
    mu, f, zeta = ratios
    m = mu * car["mb"]
    k = m * f**2 * car["ks"] / car["mb"]
    return dict(mt=m, kd=k, cd=2 * zeta * np.sqrt(k * m))


def scipy_delayed_variances(ss, tau, scale=False):
    """C P Cᵀ with P = P_f + P_r + e^{Aτ}X + (e^{Aτ}X)ᵀ, each piece from scipy (and the scale
    C (P_f + P_r) Cᵀ of each output, against which roundoff is measured)."""
    A, B, C, D = (np.asarray(x) for x in ss)
    bf, br = B[:, :1], B[:, 1:2]
    Pf = sla.solve_continuous_lyapunov(A, -bf @ bf.T)
    Pr = sla.solve_continuous_lyapunov(A, -br @ br.T)
    X = sla.solve_sylvester(A, A.T, -bf @ br.T)
    E = sla.expm(A * tau) @ X
    out = np.einsum("qi,ij,qj->q", C, Pf + Pr + E + E.T, C)
    return (out, np.einsum("qi,ij,qj->q", C, Pf + Pr, C)) if scale else out


half_car_fields = st.fixed_dictionaries(dict(
    mb=st.floats(400, 1500), iy=st.floats(300, 3000), a=st.floats(0.9, 1.6), b=st.floats(1.0, 1.8),
    ks_front=st.floats(1.5e4, 5e4), ks_rear=st.floats(1.5e4, 5e4), cb_front=st.floats(800, 4000),
    cb_rear=st.floats(800, 4000), mw_front=st.floats(25, 70), mw_rear=st.floats(25, 70),
    kt_front=st.floats(1.2e5, 3e5), kt_rear=st.floats(1.2e5, 3e5), ct_front=st.floats(0, 300), ct_rear=st.floats(0, 300),
    x_seat=st.floats(-0.5, 0.8)))
"""Random half cars (the fields of tmdopt.HalfCar, SI) for the half-car tests."""


# ASTM E1926 Golden Car ratios (per unit sprung mass), at the sprung mass the package states (250 kg)
MS = 250.0
GOLDEN = dict(mb=MS, mw=0.15 * MS, ks=63.3 * MS, cb=6.0 * MS, kt=653.0 * MS, ct=0.0)


def golden_toml(tmp_path, extra=""):
    """A vehicle file (TOML, SI) of the ASTM E1926 Golden Car (``GOLDEN``, 250 kg sprung mass), with
    ``extra`` TOML appended; returns its path."""
    p = tmp_path / "golden.toml"
    body = "\n".join(f"{k} = {v!r}" for k, v in GOLDEN.items())
    p.write_text(f'name = "golden_file"\n\n[car]\n{body}\n{extra}')
    return str(p)


def wk_sections():
    """The four sections of Wk (ISO 8041) as ``(b, a)`` polynomials in s, highest power first (written
    here independently of tmdopt): high-pass, low-pass, acceleration-velocity transition, upward step."""
    w1, w2, w3, w4, w5, w6 = (2 * np.pi * f for f in (0.4, 100.0, 12.5, 12.5, 2.37, 3.35))
    q4, q5, q6 = 0.63, 0.91, 0.91
    return [
        ([1, 0, 0], [1, np.sqrt(2) * w1, w1**2]),  # high-pass
        ([w2**2], [1, np.sqrt(2) * w2, w2**2]),  # low-pass
        ([1 / w3, 1], [1 / w4**2, 1 / (q4 * w4), 1]),  # a-v transition
        (np.multiply((w5 / w6) ** 2, [1 / w5**2, 1 / (q5 * w5), 1]), [1 / w6**2, 1 / (q6 * w6), 1]),  # step
    ]


def wk_polynomials():
    """Wk as one rational function b(s)/a(s), multiplied out from :func:`wk_sections`."""
    b, a = np.array([1.0]), np.array([1.0])
    for bi, ai in wk_sections():
        b, a = np.polymul(b, bi), np.polymul(a, ai)
    return b / a[0], a / a[0]


def scipy_wk_ss():
    """Wk as the series connection of its sections, each by scipy's tf2ss (better conditioned than one
    canonical form of the 8th-order product)."""
    A, B, C, D = None, None, None, None
    for b, a in wk_sections():
        a2, b2, c2, d2 = scipy.signal.tf2ss(np.asarray(b, float) / a[0], np.asarray(a, float) / a[0])
        if A is None:
            A, B, C, D = a2, b2, c2, d2
            continue
        n, m = A.shape[0], a2.shape[0]
        A = np.block([[A, np.zeros((n, m))], [b2 @ C, a2]])
        B = np.concatenate([B, b2 @ D])
        C = np.concatenate([d2 @ C, c2], axis=1)
        D = d2 @ D
    return A, B, C, D


# ---------------------------------------------------------------------------------------------
# The full car, from Newton's law (absolute coordinates), with its devices
# ---------------------------------------------------------------------------------------------

full_car_fields = st.fixed_dictionaries(dict(
    mb=st.floats(900, 2200), iy=st.floats(1000, 4000), ix=st.floats(250, 900), a=st.floats(0.9, 1.6),
    b=st.floats(1.0, 1.8), track_front=st.floats(1.3, 1.7), track_rear=st.floats(1.3, 1.7),
    ks_front=st.floats(1.5e4, 5e4), ks_rear=st.floats(1.5e4, 5e4), cb_front=st.floats(800, 4000),
    cb_rear=st.floats(800, 4000), mw_front=st.floats(25, 70), mw_rear=st.floats(25, 70),
    kt_front=st.floats(1.2e5, 3e5), kt_rear=st.floats(1.2e5, 3e5), ct_front=st.floats(0, 300), ct_rear=st.floats(0, 300),
    arb_front=st.floats(0, 3e4), arb_rear=st.floats(0, 2e4), x_seat=st.floats(-0.5, 0.8), y_seat=st.floats(-0.5, 0.5),
    coherence_nc=st.floats(0.03, 0.5)))
"""Random full-car fields (SI), a plausible range of each (``FullCar(**d)``)."""


def full_car_corners(car):
    """(x, y) of the four corners [FL, FR, RL, RR], m (x forward, y left)."""
    return [(car.a, car.track_front / 2), (car.a, -car.track_front / 2), (-car.b, car.track_rear / 2),
            (-car.b, -car.track_rear / 2)]


_AXLES4 = ("front", "front", "rear", "rear")


def full_car_newton(car, tmd=None, extra=None):
    """M, C, K, the road matrices Kr, Cr (n × 4), the suspension deflection rows and the actuator columns
    Fu (n × 4: +u on the corner's body point, −u on its wheel) of the full car from Newton's law.

    DOFs [z, θ, φ, wheel FL, FR, RL, RR(, tmd)(, joint FL, FR, RL, RR)]; a body point at (x, y) moves
    z + x θ + y φ. ``extra``: per-axle device values b_isd_<axle> (inerter body point ↔ wheel),
    c_sky_<axle> (damper body point ↔ ground), b_ser_<axle> with c_ser_<axle> (inerter body point ↔
    massless joint, damper joint ↔ wheel), b_tmdi (inerter TMD ↔ front-left wheel)."""
    extra = extra or {}
    series = "b_ser_front" in extra
    nt = 7 + (tmd is not None)
    n = nt + 4 * series
    M = np.zeros((n, n))
    M[:nt, :nt] = np.diag([car.mb, car.iy, car.ix, car.mw_front, car.mw_front, car.mw_rear, car.mw_rear]
                          + ([tmd.m] if tmd is not None else []))
    K, C, Kr, Cr, Fu = (np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4)))
    e = np.eye(n)

    def body(x, y):
        r = np.zeros(n)
        r[:3] = 1.0, x, y
        return r

    defl = []
    for i, ((x, y), ax) in enumerate(zip(full_car_corners(car), _AXLES4)):
        p, w = body(x, y), e[3 + i]
        r = p - w
        defl.append(r)
        K += getattr(car, f"ks_{ax}") * np.outer(r, r)
        C += getattr(car, f"cb_{ax}") * np.outer(r, r)
        K += getattr(car, f"kt_{ax}") * np.outer(w, w)
        C += getattr(car, f"ct_{ax}") * np.outer(w, w)
        Kr[:, i] = getattr(car, f"kt_{ax}") * w
        Cr[:, i] = getattr(car, f"ct_{ax}") * w
        Fu[:, i] = r
        M += extra.get(f"b_isd_{ax}", 0.0) * np.outer(r, r)
        C += extra.get(f"c_sky_{ax}", 0.0) * np.outer(p, p)
        if series:
            j = e[nt + i]
            M += extra[f"b_ser_{ax}"] * np.outer(p - j, p - j)
            C += extra[f"c_ser_{ax}"] * np.outer(j - w, j - w)
    for (l, r), k in (((0, 1), car.arb_front), ((2, 3), car.arb_rear)):
        d = defl[l] - defl[r]
        K += k * np.outer(d, d)
    if tmd is not None:
        d = e[7] - body(tmd.s, tmd.y)
        K += tmd.k * np.outer(d, d)
        C += tmd.c * np.outer(d, d)
        if "b_tmdi" in extra:
            t = e[7] - e[3]
            M += extra["b_tmdi"] * np.outer(t, t)
    return M, C, K, Kr, Cr, defl, Fu


def full_car_newton_outputs(car, tmd, X, w, extra=None):
    """Outputs in metric order (seat, CG, pitch, roll acc; SWS ×4; DTL ×4[; TMD stroke]) per column of the
    absolute displacement amplitudes X (nf, n, p) whose first 4 columns are the road tracks' (1 m each)."""
    *_, defl, _ = full_car_newton(car, tmd, extra)
    n = X.shape[1]
    acc = -(w ** 2)[:, None]
    seat = np.zeros(n)
    seat[:3] = 1.0, car.x_seat, car.y_seat
    rows = [acc * np.einsum("i,fip->fp", seat, X), acc * X[:, 0], acc * X[:, 1], acc * X[:, 2]]
    rows += [np.einsum("i,fip->fp", d, X) for d in defl]
    road = np.zeros((4, X.shape[2]))
    road[:, :4] = np.eye(4)
    for i, ax in enumerate(_AXLES4):
        rows.append(getattr(car, f"kt_{ax}") * (X[:, 3 + i] - road[i][None]))
    if tmd is not None:
        t = np.zeros(n)
        t[7], t[:3] = 1.0, (-1.0, -tmd.s, -tmd.y)
        rows.append(np.einsum("i,fip->fp", t, X))
    return np.stack(rows, axis=1)


def full_car_newton_response(car, tmd, f, extra=None):
    """(nf, q, 4) outputs per metre of each road track [FL, FR, RL, RR] (and (nf, q, 8) with the four
    actuator forces, N, after them), from :func:`full_car_newton`."""
    M, C, K, Kr, Cr, _, Fu = full_car_newton(car, tmd, extra)
    w = 2 * np.pi * np.asarray(f)
    Z = K[None] - (w ** 2)[:, None, None] * M[None] + 1j * w[:, None, None] * C[None]
    F = np.concatenate([Kr[None] + 1j * w[:, None, None] * Cr[None], np.broadcast_to(Fu, (len(w),) + Fu.shape)], axis=2)
    X = np.linalg.solve(Z, F)
    return full_car_newton_outputs(car, tmd, X, w, extra)


def four_track_rms(h, f, car, road, mode="two_track"):
    """RMS per output by quadrature (trapezoid in log f over ``f``) of h S hᴴ, S the 4×4 cross-spectral matrix of
    the tracks [FL, FR, RL, RR]: each the ISO PSD of ``road`` (waviness 2), left/right coherence
    γ(n) = 1/(1 + (n/n_c)²) (``mode="coherent"``: γ = 1), the rear tracks the front ones delayed by (a + b)/V.
    Also the Wk-weighted RMS of output 0 (the seat). ``h``: (nf, q, 4) per metre of track displacement."""
    w = 2 * np.pi * f
    V = road.speed
    G = road.gd0 * (f / V / road.n0) ** -2 / V  # temporal displacement PSD of one track, m²/Hz
    g = 1.0 / (1.0 + (f / V / car.coherence_nc) ** 2) if mode == "two_track" else np.ones_like(f)
    d = np.exp(1j * w * (car.a + car.b) / V)  # E[X_front X_rear*] = S e^{+jωτ}
    one = np.ones_like(f)
    S = np.stack([np.stack([one, g, d, g * d], -1), np.stack([g, one, g * d, d], -1),
                  np.stack([np.conj(d), g * np.conj(d), one, g], -1), np.stack([g * np.conj(d), np.conj(d), g, one], -1)], -2)
    S = S * G[:, None, None]
    var = np.real(np.einsum("fqi,fij,fqj->fq", h, S, np.conj(h)))
    b, a = wk_polynomials()
    wk2 = np.abs(np.polyval(b, 1j * w) / np.polyval(a, 1j * w)) ** 2
    rms = np.sqrt(np.trapezoid(var * f[:, None], np.log(f), axis=0))
    aw = float(np.sqrt(np.trapezoid(var[:, 0] * wk2 * f, np.log(f))))
    return rms, aw


def qc_sampled_log(car, gd0, speed, fs, duration, noise, seed, tmd=None):
    """Body and wheel accelerations of the quarter car (+ TMD: (m, k, c)) sampled at ``fs`` on a waviness-2 road
    (white road velocity of intensity 2π² Gd n0² V), exactly: the state's discrete transition and noise covariance
    by Van Loan's matrix exponential (scipy), the first state drawn from the stationary covariance; plus white
    sensor noise of standard deviation ``noise = (body, wheel)``. Returns ``{"body_acc", "wheel_acc"}``."""
    kw = {} if tmd is None else dict(mt=tmd[0], kd=tmd[1], cd=tmd[2])
    A, B, _ = qc_relative_ss(car.mb, car.mw, car.ks, car.cb, car.kt, **kw)
    n = A.shape[0]
    nd = n // 2
    q = 2 * np.pi ** 2 * gd0 * 0.1 ** 2 * speed
    E = sla.expm(np.block([[-A, q * B @ B.T], [np.zeros((n, n)), A.T]]) / fs)
    Ad = E[n:, n:].T
    Qd = Ad @ E[:n, n:]
    rng = np.random.default_rng(seed)
    N = int(round(duration * fs))
    def factor(S):  # L Lᵀ = S for a positive semi-definite S (Qd has rank 1: one noise)
        w, V = np.linalg.eigh(0.5 * (S + S.T))
        return V * np.sqrt(np.clip(w, 0.0, None))

    x = factor(sla.solve_discrete_lyapunov(Ad, Qd)) @ rng.standard_normal(n)
    W = rng.standard_normal((N, n)) @ factor(Qd).T
    X = np.empty((N, n))
    for k in range(N):
        X[k] = x
        x = Ad @ x + W[k]
    return {"body_acc": X @ A[nd] + noise[0] * rng.standard_normal(N),
            "wheel_acc": X @ A[nd + 1] + noise[1] * rng.standard_normal(N)}


def qc_sampled_drive(car, gd0, speed, fs, duration, noise, seed, tmd=None):
    """:func:`qc_sampled_log` with the road measured: the state carries the road displacement ``x0`` (``x0' = v0``,
    the white road velocity), sampled with the rest exactly (Van Loan, scipy), ``x0`` from 0 and the car's state
    from its stationary covariance. Returns ``({"body_acc", "wheel_acc"}, road (N,))``."""
    kw = {} if tmd is None else dict(mt=tmd[0], kd=tmd[1], cd=tmd[2])
    A, B, _ = qc_relative_ss(car.mb, car.mw, car.ks, car.cb, car.kt, **kw)
    n = A.shape[0]
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n] = A
    Ba = np.vstack([B, [[1.0]]])
    q = 2 * np.pi ** 2 * gd0 * 0.1 ** 2 * speed
    E = sla.expm(np.block([[-Aa, q * Ba @ Ba.T], [np.zeros((n + 1, n + 1)), Aa.T]]) / fs)
    Ad = E[n + 1:, n + 1:].T
    Qd = Ad @ E[:n + 1, n + 1:]

    def factor(S):
        w, V = np.linalg.eigh(0.5 * (S + S.T))
        return V * np.sqrt(np.clip(w, 0.0, None))

    rng = np.random.default_rng(seed)
    N = int(round(duration * fs))
    x = np.zeros(n + 1)
    x[:n] = factor(sla.solve_discrete_lyapunov(Ad[:n, :n], Qd[:n, :n])) @ rng.standard_normal(n)
    W = rng.standard_normal((N, n + 1)) @ factor(Qd).T
    X = np.empty((N, n + 1))
    for k in range(N):
        X[k] = x
        x = Ad @ x + W[k]
    nd = n // 2
    return ({"body_acc": X[:, :n] @ A[nd] + noise[0] * rng.standard_normal(N),
             "wheel_acc": X[:, :n] @ A[nd + 1] + noise[1] * rng.standard_normal(N)}, X[:, n])
