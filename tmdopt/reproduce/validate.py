"""``python -m tmdopt.validate``: the optimizer recovers the closed-form TMD rules.

On the single-mass primary (``tmdopt.models.quarter_car.sdof_model("force", True)``: mass m = 1,
spring k = 1, **no** primary damping, point force on the primary) with a TMD of
mass ratio mu, the same solver as :func:`tmdopt.tuning.optimize.optimize`
(:func:`tmdopt.tuning.solver.constrained_minimize`: augmented Lagrangian + optax
L-BFGS, vmapped multi-start) is run for two rules:

``warburton_h2_force_displacement``
    minimise the H2 norm of the primary displacement under white-noise force
    (objective ``log ‖X/F‖₂²``, tuning k_tmd and c_tmd); compared with
    :func:`tmdopt.models.formulas.warburton_h2_force` (= the paper's Eq. 11 frequency).
    Agreement is expected to 1e-6 relative in f and zeta.

``den_hartog_hinf_force_displacement``
    minimise the *exact* peak of ``|X / (F/k)|`` over frequency. The peak is a
    max of two smooth local maxima (below and above the TMD frequency), so the
    problem is posed in epigraph form: variables (k_tmd, c_tmd, t), objective
    t, constraints ``peak_j(k, c) <= t`` for the two bands. Each band peak is
    found on a dense grid and polished by Newton's method on ``d|H|²/dω = 0``;
    its gradient follows from the envelope theorem. The result is compared with
    :func:`tmdopt.models.formulas.den_hartog`: Den Hartog's fixed-point formulas are an
    approximation (they place the maxima on the fixed points), so f and zeta
    differ at the 1e-3..1e-2 level and the exact minimax peak is slightly lower
    than the formula's; the report says by how much.

Conventions: f = ω_TMD / ω_primary, zeta = c / (2 sqrt(k m_TMD)).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.systems.builder import disp
from tmdopt.systems.h2 import h2_squared, transfer_coefficients
from tmdopt.models.quarter_car import SDOF, TMD, sdof_model, sdof_params
from tmdopt.tuning.problem import pick_best
from tmdopt.tuning.solver import SolverOptions, constrained_minimize
from tmdopt.models.formulas import den_hartog, warburton_h2_force

VALIDATION_MUS = (0.01, 0.02, 0.05, 0.1, 0.2)
PRIMARY = SDOF(m=1.0, k=1.0, c=0.0)
_OUT = (disp("primary"),)


def _ss(mu, k, c):
    return sdof_model("force", True).state_space(sdof_params(PRIMARY, TMD(mu, k, c)), _OUT)


@dataclasses.dataclass(frozen=True)
class _H2Problem:
    """u = log (k_tmd, c_tmd); objective log ‖X/F‖₂² (no constraints)."""

    def __call__(self, u, mu):
        k, c = jnp.exp(u[0]), jnp.exp(u[1])
        return jnp.log(h2_squared(_ss(mu, k, c), 0)[0]), jnp.zeros((0,), u.dtype)


def _coefficients(mu, k, c):
    """Transfer function F -> X of the built model as polynomials (Faddeev–LeVerrier)."""
    A, B, C, _ = _ss(mu, k, c)
    den, num = transfer_coefficients(A, B, C)
    return den, num[:, 0, 0]


def _mag2_poly(den, num, w):
    """|num(jw) / den(jw)|² (highest power first)."""
    s = 1j * w
    a = jnp.polyval(den.astype(jnp.complex128), s)
    b = jnp.polyval(num.astype(jnp.complex128), s)
    return jnp.real(b * jnp.conj(b)) / jnp.real(a * jnp.conj(a))


def _mag2(mu, k, c, w):
    """|X / (F/k_primary)|² at angular frequency w (rad/s, primary ω = 1)."""
    return _mag2_poly(*_coefficients(mu, k, c), w)


def _band_peak(mu, k, c, lo, hi, n=256, newton=8):
    """max over [lo, hi] of |H|² (grid + Newton polish); returns (value, argmax ω)."""
    w = lo + (hi - lo) * jnp.linspace(0.0, 1.0, n)
    den, num = jax.lax.stop_gradient(_coefficients(mu, k, c))
    vals = jax.vmap(lambda x: _mag2_poly(den, num, x))(w)
    w0 = w[jnp.argmax(vals)]
    d1 = jax.grad(lambda x: _mag2_poly(den, num, x))
    d2 = jax.grad(d1)

    def step(x, _):
        h2 = d2(x)
        x_new = x - d1(x) / jnp.where(h2 < 0, h2, -1.0)
        return jnp.clip(jnp.where(h2 < 0, x_new, x), lo, hi), None

    ws, _ = jax.lax.scan(step, w0, None, length=newton)
    ws = jax.lax.stop_gradient(ws)
    return _mag2(mu, k, c, ws), ws


@dataclasses.dataclass(frozen=True)
class _HinfProblem:
    """u = log (k_tmd, c_tmd, t); objective t/t_ref; g_j = sqrt(peak_j)/t - 1 for the two bands."""

    def __call__(self, u, data):
        mu, tref = data
        k, c, t = jnp.exp(u[0]), jnp.exp(u[1]), jnp.exp(u[2])
        wt = jnp.sqrt(k / mu)
        p1, _ = _band_peak(mu, k, c, 0.3 * wt, wt)
        p2, _ = _band_peak(mu, k, c, wt, 3.0 * wt)
        g = jnp.stack([jnp.sqrt(p1), jnp.sqrt(p2)]) / t - 1.0
        return t / tref, g


@jax.jit
def _exact_peak(mu, k, c):
    w = jnp.linspace(0.2, 3.0, 20001)
    den, num = _coefficients(mu, k, c)
    v = jax.vmap(lambda x: _mag2_poly(den, num, x))(w)
    i = jnp.argmax(v)
    p, _ = _band_peak(mu, k, c, w[jnp.maximum(i - 2, 0)], w[jnp.minimum(i + 2, w.shape[0] - 1)], n=16)
    return jnp.sqrt(p)


def exact_peak(mu, f, zeta) -> float:
    """Exact peak of |X/(F/k)| for the ratio design (grid of 20001 points over 0.2–3 ω_p + Newton polish)."""
    k = mu * f**2
    return float(_exact_peak(mu, k, 2 * zeta * math.sqrt(k * mu)))


def nishihara_asami(mu: float):
    """Exact H∞ optimum (f, zeta) of an undamped primary under force, in closed form.

    O. Nishihara, T. Asami, "Closed-form solutions to the exact optimizations of dynamic
    vibration absorbers", J. Vib. Acoust. 124 (2002) 576–582. Reported beside the learned
    optimum as a cross-check (the learned one does not use it).
    """
    f = 2 / (1 + mu) * math.sqrt(2 * (16 + 23 * mu + 9 * mu**2 + 2 * (2 + mu) * math.sqrt(4 + 3 * mu))
                                 / (3 * (64 + 80 * mu + 27 * mu**2)))
    z = 0.25 * math.sqrt((8 + 9 * mu - 4 * math.sqrt(4 + 3 * mu)) / (1 + mu))
    return f, z


def _ratios(mu, k, c):
    return math.sqrt(k / mu), c / (2 * math.sqrt(k * mu))


def _starts(mu, f0, z0):
    fs = f0 * np.array([0.8, 1.0, 1.25, 0.9])
    zs = z0 * np.array([0.5, 1.0, 2.0, 1.5])
    k = mu * fs**2
    return np.stack([np.log(k), np.log(2 * zs * np.sqrt(k * mu))], axis=1)


_OPTS = SolverOptions(gtol=1e-11, ctol=1e-12)


def warburton_case(mu: float) -> dict:
    """Learned vs Warburton's H2 rule at mass ratio ``mu`` (see module docstring)."""
    f0, z0 = (float(x) for x in warburton_h2_force(mu))
    sol = constrained_minimize(_H2Problem(), jnp.asarray(_starts(mu, f0, z0)), jnp.asarray(mu), _OPTS)
    i = int(np.argmin(np.where(np.asarray(sol.converged), np.asarray(sol.f), np.inf)))
    u = np.asarray(sol.u[i])
    f, z = _ratios(mu, math.exp(u[0]), math.exp(u[1]))
    return {
        "rule": "warburton_h2_force_displacement", "mu": mu,
        "closed_form": {"f": f0, "zeta": z0}, "learned": {"f": f, "zeta": z},
        "rel_err": {"f": abs(f / f0 - 1), "zeta": abs(z / z0 - 1)},
        "converged": bool(np.asarray(sol.converged)[i]), "iterations": int(np.asarray(sol.outer_iterations)[i]),
    }


def den_hartog_case(mu: float) -> dict:
    """Learned exact H∞ optimum vs Den Hartog's fixed-point rule at ``mu``."""
    f0, z0 = (float(x) for x in den_hartog(mu))
    peak0 = exact_peak(mu, f0, z0)
    s = _starts(mu, f0, z0)
    u0 = np.concatenate([s, np.full((len(s), 1), math.log(1.2 * peak0))], axis=1)
    sol = constrained_minimize(_HinfProblem(), jnp.asarray(u0), (jnp.asarray(mu), jnp.asarray(peak0)), _OPTS)
    ok = np.asarray(sol.converged) & np.asarray(sol.feasible)
    i = pick_best(ok, np.asarray(sol.f), np.asarray(sol.g))  # the one rule: least violation if none is feasible
    u = np.asarray(sol.u[i])
    f, z = _ratios(mu, math.exp(u[0]), math.exp(u[1]))
    peak = exact_peak(mu, f, z)
    return {
        "rule": "den_hartog_hinf_force_displacement", "mu": mu,
        "closed_form": {"f": f0, "zeta": z0}, "learned": {"f": f, "zeta": z},
        "rel_err": {"f": abs(f / f0 - 1), "zeta": abs(z / z0 - 1)},
        "peak": {"closed_form": peak0, "learned": peak, "rel_diff": peak0 / peak - 1},
        "exact_closed_form": dict(zip(("f", "zeta"), nishihara_asami(mu))),
        "converged": bool(np.asarray(sol.converged)[i]), "feasible": bool(np.asarray(sol.feasible)[i]),
        "iterations": int(np.asarray(sol.outer_iterations)[i]),
    }


def run(mus=VALIDATION_MUS) -> dict:
    """All cases; the JSON layout of ``--json``."""
    return {"cases": [warburton_case(m) for m in mus] + [den_hartog_case(m) for m in mus]}


def report(res: dict) -> str:
    lines = [
        "tmdopt.reproduce.validate: undamped 1-DOF primary (m = k = 1) + TMD, force input, primary displacement;",
        "learned = tmdopt.optimize's solver (augmented Lagrangian + optax L-BFGS); f = w_TMD/w_p, zeta = c/(2 sqrt(k m_TMD))",
        "",
        f"{'rule':<12} {'mu':>5} {'f closed':>11} {'f learned':>11} {'rel err':>9} {'zeta closed':>12} {'zeta learned':>12} {'rel err':>9}  note",
    ]
    for c in res["cases"]:
        name = "Warburton H2" if c["rule"].startswith("warburton") else "DenHartog Hinf"
        note = "" if c.get("converged", True) else "NOT converged"
        if "peak" in c:
            note = (f"peak: formula {c['peak']['closed_form']:.6f}, exact optimum {c['peak']['learned']:.6f} "
                    f"(formula {100 * c['peak']['rel_diff']:.3f} % higher) " + note)
        if "exact_closed_form" in c:
            e = c["exact_closed_form"]
            note += (f"; vs exact closed form (Nishihara-Asami): f {abs(c['learned']['f'] / e['f'] - 1):.1e}, "
                     f"zeta {abs(c['learned']['zeta'] / e['zeta'] - 1):.1e}")
        lines.append(
            f"{name:<12} {c['mu']:5.2f} {c['closed_form']['f']:11.8f} {c['learned']['f']:11.8f} {c['rel_err']['f']:9.1e} "
            f"{c['closed_form']['zeta']:12.8f} {c['learned']['zeta']:12.8f} {c['rel_err']['zeta']:9.1e}  {note}"
        )
    lines += ["", "Warburton: expected agreement 1e-6 (exact rule). Den Hartog: the fixed-point formulas are an approximation",
              "of the minimax (H-infinity) optimum; the table shows how close they are in f, zeta and peak amplitude."]
    return "\n".join(lines)
