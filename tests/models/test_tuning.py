"""Closed-form tuning rules and the paper's Table 3."""

import math

import numpy as np
import pytest
import scipy.optimize

import tmdopt
import tmdopt.models.formulas

# The paper's Table 3, as printed: mu, M_TMD, K_TMD, C_TMD
TABLE3 = [(0.02, "6.64", "485", "12"), (0.05, "16.6", "1160", "27"), (0.10, "33.2", "2170", "54"),
          (0.20, "66.4", "3820", "100")]


def _unit(printed: str) -> float:
    """Value of one unit in the last printed significant digit ('1160' -> 10, '6.64' -> 0.01)."""
    if "." in printed:
        return 10.0 ** -len(printed.split(".")[1])
    stripped = printed.rstrip("0")
    return 10.0 ** (len(printed) - len(stripped)) if stripped else 1.0


@pytest.mark.parametrize("mu, m, k, c", TABLE3)
def test_table3_to_printed_digits(mu, m, k, c):
    tmd = tmdopt.paper_tmd(mu, tmdopt.QuarterCar.paper())
    for got, printed in ((tmd.m, m), (tmd.k, k), (tmd.c, c)):
        # within one unit of the last printed digit (the paper's C column is
        # neither consistently rounded nor truncated: 11.35 -> 12, 27.8 -> 27)
        assert abs(float(got) - float(printed)) < _unit(printed), (printed, float(got))


def test_paper_tmd_is_damping_ratio_one_tenth():
    for mu in (0.02, 0.05, 0.1, 0.2):
        assert float(tmdopt.paper_tmd(mu).zeta) == pytest.approx(0.1, rel=1e-12)


def test_eq11_is_warburton_frequency_on_body_mode():
    car = tmdopt.QuarterCar.paper()
    for mu in (0.01, 0.1, 0.3):
        f, _ = tmdopt.warburton_h2_force(mu)
        tmd = tmdopt.tmd_from_ratios(mu, f, 0.1, car.mb, car.ks)
        assert float(tmd.k) == pytest.approx(float(tmdopt.models.formulas.paper_k_tmd(mu, car.ks)), rel=1e-13)


def _sdof_force_h2(mu, f, zeta):
    """Primary displacement variance under unit white force, via scipy Lyapunov (independent)."""
    import scipy.linalg

    m, k, mt = 1.0, 1.0, mu
    kd = mt * f**2
    cd = 2 * zeta * math.sqrt(kd * mt)
    M = np.diag([m, mt])
    K = np.array([[k + kd, -kd], [-kd, kd]])
    C = np.array([[cd, -cd], [-cd, cd]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    B = np.array([[0.0], [0.0], [1.0 / m], [0.0]])
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    return P[0, 0]


@pytest.mark.parametrize("mu", [0.01, 0.05, 0.2])
def test_warburton_is_the_h2_optimum_independently(mu):
    res = scipy.optimize.minimize(lambda x: _sdof_force_h2(mu, *x), x0=[1.0, 0.1], method="Nelder-Mead",
                                  options=dict(xatol=1e-10, fatol=1e-14, maxiter=4000))
    f, z = tmdopt.warburton_h2_force(mu)
    np.testing.assert_allclose(res.x, [float(f), float(z)], rtol=1e-5)


@pytest.mark.parametrize("mu", [0.02, 0.1])
def test_den_hartog_equal_fixed_points(mu):
    """With f = 1/(1+mu) the two fixed points (independent of damping) have equal height."""
    f, z = tmdopt.den_hartog(mu)

    def amp(r, zeta):  # |X k / F| of the undamped primary, r = omega / omega_p, TMD zeta own-frequency
        g = float(f)
        c = 2 * zeta * g  # c / (m_t omega_p)
        num = complex(g**2 - r**2, c * r)
        den = complex((1 - r**2) * (g**2 - r**2) - mu * r**2 * g**2, c * r * (1 - r**2 - mu * r**2))
        return abs(num / den)

    r = np.linspace(0.7, 1.3, 20001)
    a0, a1 = np.array([amp(x, 0.0) for x in r]), np.array([amp(x, 10.0) for x in r])
    cross = r[np.where(np.diff(np.sign(a0 - a1)) != 0)[0]]
    assert len(cross) == 2
    h = [amp(x, 0.5) for x in cross]
    assert h[0] == pytest.approx(h[1], rel=1e-3)
    # Den Hartog's zeta makes the response nearly flat at the fixed points
    peak = max(amp(x, float(z)) for x in r)
    assert peak == pytest.approx(max(h), rel=0.02)


def test_den_hartog_damping_convention():
    mu = 0.1
    _, z = tmdopt.den_hartog(mu)
    zeta_dh_book = math.sqrt(3 * mu / (8 * (1 + mu) ** 3))  # c / (2 m_t omega_primary)
    assert float(z) == pytest.approx(zeta_dh_book * (1 + mu), rel=1e-12)


@pytest.mark.parametrize("mu", [0.0, -0.1, float("nan")])
def test_bad_mu(mu):
    with pytest.raises(ValueError, match="mu"):
        tmdopt.paper_tmd(mu)
    with pytest.raises(ValueError, match="mu"):
        tmdopt.warburton_h2_force(mu)
