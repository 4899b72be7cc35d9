"""The identification benchmark (``python -m tmdopt.bench --sections identification``): a quarter car and its road
identified from a 10-minute log at 200 Hz (two accelerometers), the first call in the process (compiles) and
again; and one evaluation of the likelihood against NumPy/LAPACK computing the same value. The same with the road
measured (:func:`tmdopt.identification.identify_with_road`), its likelihood against scipy's (Van Loan by
``scipy.linalg.expm``, the Riccati equation by ``solve_discrete_are``, the predictor by ``scipy.signal.dlsim``)."""

from __future__ import annotations

import math
import time

import numpy as np

from tmdopt.identification import drive_log, identify, identify_with_road
from tmdopt.identification.example import EXAMPLE, example_channels, example_drive
from tmdopt.identification.measured_road import road_likelihood
from tmdopt.identification.spectral import IMAGES, likelihood
from tmdopt.models.families import QUARTER_CAR
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.roads.psd import N0

__all__ = ["bench_identification", "markdown_identification"]

FREE = ("ks", "cb", "kt", "mw")


def _numpy_nll(car, channels, theta, fs, speed, f, P, m):
    """The same Whittle likelihood in NumPy: the model spectrum at every band and image by batched LAPACK solves."""
    p = dict(QUARTER_CAR.params(car, None))
    for i, k in enumerate(FREE):
        p[k] = math.exp(theta[i])
    gd0, w = math.exp(theta[4]), theta[5]
    sigma = np.exp(theta[6:])
    model = QUARTER_CAR.plant(0).model
    A, B, C, D = (np.asarray(x) for x in model.state_space(p, tuple(QUARTER_CAR.sensors[c] for c in channels)))
    k = np.arange(-IMAGES, IMAGES + 1)
    F = f[:, None] + k[None, :] * fs
    s = 2j * np.pi * F
    M = s[..., None, None] * np.eye(A.shape[0]) - A
    X = np.linalg.solve(M, np.broadcast_to(B[:, :1], M.shape[:-1] + (1,)))[..., 0]
    h = (np.einsum("qn,bkn->bkq", C, X) + D[:, 0]) * s[..., None]
    c = gd0 * (N0 * speed) ** w / speed
    G = c * np.abs(F) ** -w
    S = np.einsum("bk,bkq,bkr->bqr", G, h, np.conj(h))
    edge = (IMAGES + 0.5) * fs
    tail = sum(c / (fs * (w - 1.0)) * e ** (1.0 - w) - w * c * fs / 24.0 * e ** (-w - 1.0) for e in (edge + f, edge - f))
    hinf = C @ B[:, 0]
    S = S + tail[:, None, None] * np.outer(hinf, hinf) + (2.0 * sigma ** 2 / fs)[None, :, None] * np.eye(len(sigma))
    _, logdet = np.linalg.slogdet(S)
    tr = np.real(np.einsum("bij,bji->b", np.linalg.inv(S), P))
    return float(m * np.sum(logdet + tr))


def _scipy_road_nll(car, channels, theta, fs, y, x0):
    """The measured-road likelihood (every sample used, the predictor from rest) by scipy, from the builder's model."""
    import scipy.linalg as sla
    import scipy.signal

    p = dict(QUARTER_CAR.params(car, None))
    for i, k in enumerate(FREE):
        p[k] = math.exp(theta[i])
    sigma, q = np.exp(theta[len(FREE):len(FREE) + len(channels)]), math.exp(theta[-1])
    A, B, C, _ = (np.asarray(x) for x in QUARTER_CAR.plant(0).model.state_space(
        p, tuple(QUARTER_CAR.sensors[c] for c in channels)))
    n, dt, B = A.shape[0], 1.0 / fs, B[:, :1]
    E = sla.expm(np.block([[A, B], [np.zeros((1, n + 1))]]) * dt)
    Ad, Bd = E[:n, :n], E[:n, n:]
    V = sla.expm(np.block([[-A, B @ B.T], [np.zeros((n, n)), A.T]]) * dt)
    Q = q * (V[n:, n:].T @ V[:n, n:] - Bd @ Bd.T / dt)
    R = np.diag(sigma ** 2)
    P = sla.solve_discrete_are(Ad.T, C.T, 0.5 * (Q + Q.T), R)
    S = C @ P @ C.T + R
    K = Ad @ P @ C.T @ np.linalg.inv(S)
    yc = y - y.mean(axis=0)
    u = np.diff(x0) * fs
    nq = len(channels)
    _, e, _ = scipy.signal.dlsim((Ad - K @ C, np.hstack([K, Bd]), -C, np.hstack([np.eye(nq), np.zeros((nq, 1))]), dt),
                                 np.hstack([yc[:-1], u[:, None]]))
    return 0.5 * (len(e) * np.linalg.slogdet(S)[1] + np.einsum("ki,ij,kj->", e, np.linalg.inv(S), e))


def _timed_fits(fit, dlog, start, kw, repeats):
    """``(result, first call s, [again s])``: the fit timed on its first call in the process and ``repeats`` more."""
    t0 = time.perf_counter()
    r = fit(dlog, start, FREE, **kw)
    first = time.perf_counter() - t0
    again = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fit(dlog, start, FREE, **kw)
        again.append(time.perf_counter() - t0)
    return r, first, again


def bench_identification(repeats: int, log, quick: bool = False) -> dict:
    """The section's numbers (see the module docstring); ``quick``: a 30-second log in 0.1 Hz bands."""
    duration, fs = (30.0 if quick else 600.0), 200.0
    kw = {"resolution": 0.1} if quick else {}  # else identify's defaults
    channels = example_channels(duration, fs, seed=1)
    dlog = drive_log(channels, fs=fs, speed=EXAMPLE["speed"], sensors=QUARTER_CAR.sensors)
    car = QuarterCar.paper()
    start = car._replace(ks=car.ks * 1.3, cb=car.cb * 0.7, kt=car.kt * 1.2, mw=car.mw * 0.8)
    r, first, again = _timed_fits(identify, dlog, start, kw, repeats)
    evaluate, names = likelihood(dlog, car, FREE, **kw)
    theta = np.array([math.log(r.estimate[k]) if k != "waviness" else r.estimate[k] for k in names])
    value = float(evaluate(theta)[0].block_until_ready())
    channels = tuple(c for c in QUARTER_CAR.sensors if c in dlog.channels)
    f, P, m = r.freqs, r.measured, r.bins
    t_jax, t_np = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        evaluate(theta)[2].block_until_ready()
        t_jax.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        peer = _numpy_nll(car, channels, theta, fs, EXAMPLE["speed"], f, P, m)
        t_np.append(time.perf_counter() - t0)
    out = {"duration_s": duration, "fs_hz": fs, "resolution_hz": kw.get("resolution", 0.01), "bands": int(len(f)), "images": 2 * IMAGES + 1, "parameters": len(theta),
           "first_call_s": first, "again_s": float(np.median(again)), "iterations": r.iterations,
           "converged": r.converged, "eval_ms": 1e3 * float(np.median(t_jax)), "numpy_value_ms": 1e3 * float(np.median(t_np)),
           "rel_diff_vs_numpy": abs(peer / value - 1.0),
           "estimates_over_true": {k: r.estimate[k] / float(getattr(car, k)) for k in FREE}}
    log(f"identification ({duration:g} s at {fs:g} Hz): first call {first:.1f} s, again {out['again_s']:.1f} s; "
        f"one evaluation {out['eval_ms']:.0f} ms (value, gradient, Fisher) vs NumPy {out['numpy_value_ms']:.0f} ms (value)")
    out["measured_road"] = _bench_measured_road(repeats, log, duration, fs, start, car, kw)
    return out


def _bench_measured_road(repeats, log, duration, fs, start, car, kw) -> dict:
    channels, road = example_drive(duration, fs, seed=1)
    dlog = drive_log(channels, fs=fs, speed=EXAMPLE["speed"], sensors=QUARTER_CAR.sensors, road=road)
    r, first, again = _timed_fits(identify_with_road, dlog, start, kw, repeats)
    evaluate, names = road_likelihood(dlog, car, FREE, settle=0.0, **kw)
    theta = np.log([r.estimate[k] for k in names])
    value = float(evaluate(theta)[0])
    order = tuple(c for c in QUARTER_CAR.sensors if c in dlog.channels)
    y = np.stack([dlog.channels[c] for c in order], axis=1)
    t_jax, t_sp = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        evaluate(theta)
        t_jax.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        peer = _scipy_road_nll(car, order, theta, fs, y, dlog.road)
        t_sp.append(time.perf_counter() - t0)
    out = {"duration_s": duration, "fs_hz": fs, "parameters": len(theta) + 2, "first_call_s": first,
           "again_s": float(np.median(again)), "iterations": r.iterations, "converged": r.converged,
           "eval_ms": 1e3 * float(np.median(t_jax)), "scipy_value_ms": 1e3 * float(np.median(t_sp)),
           "rel_diff_vs_scipy": abs(peer / value - 1.0),
           "estimates_over_true": {k: r.estimate[k] / float(getattr(car, k)) for k in FREE}}
    log(f"identification with the road measured: first call {first:.1f} s, again {out['again_s']:.1f} s; one "
        f"evaluation {out['eval_ms']:.0f} ms (value, gradient, Fisher) vs scipy {out['scipy_value_ms']:.0f} ms (value)")
    return out


def markdown_identification(res: dict) -> list:
    """The section of benchmarks.md."""
    s = res.get("identification")
    if not s:
        return []
    ratio = s["numpy_value_ms"] / s["eval_ms"]
    return ["## Identification (a quarter car and its road from a log, output only)", "",
            f"A {s['duration_s'] / 60:.3g}-minute log at {s['fs_hz']:g} Hz (body and wheel accelerometers), "
            f"{s['parameters']} parameters (K_s, C_b, K_t, M_w, the road's Gd(n0) and waviness, two sensor noises), "
            f"{s['bands']} bands of {s['resolution_hz']:g} Hz × {s['images']} aliasing images, from a start 20-30 % off:", "",
            "| | s |", "|---|---:|",
            f"| whole identification, first call in the process (compiles) | {s['first_call_s']:.1f} |",
            f"| again ({s['iterations']} scoring iterations, {'converged' if s['converged'] else 'NOT converged'}) | "
            f"{s['again_s']:.1f} |", "",
            f"- One evaluation of the likelihood with its gradient and Fisher information: {s['eval_ms']:.0f} ms; NumPy "
            f"(batched LAPACK) computes the value alone in {s['numpy_value_ms']:.0f} ms (**{ratio:.2g}×** tmdopt's time, "
            f"and a finite-difference gradient would need {s['parameters'] + 1} values); they agree to "
            f"{s['rel_diff_vs_numpy']:.1e}.", ""] + _markdown_measured_road(s.get("measured_road"))


def _markdown_measured_road(s) -> list:
    if not s:
        return []
    ratio = s["scipy_value_ms"] / s["eval_ms"]
    return ["With the road measured (`identify_with_road`: the same car on a drive of the same length with the road "
            f"logged; {s['parameters']} parameters: K_s, C_b, K_t, M_w, two sensor noises, the road velocity's "
            "intensity between samples, and the profile's Gd(n0) and waviness):", "",
            "| | s |", "|---|---:|",
            f"| whole identification, first call in the process (compiles) | {s['first_call_s']:.1f} |",
            f"| again ({s['iterations']} scoring iterations, {'converged' if s['converged'] else 'NOT converged'}) | "
            f"{s['again_s']:.1f} |", "",
            f"- One evaluation of the outputs' likelihood with its gradient and Fisher information: {s['eval_ms']:.0f} "
            f"ms; scipy (`expm`, `solve_discrete_are`, `dlsim`) computes the value alone in {s['scipy_value_ms']:.0f} ms "
            f"(**{ratio:.2g}×** tmdopt's time); they agree to {s['rel_diff_vs_scipy']:.1e}.", ""]
