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
