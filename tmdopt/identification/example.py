"""The example test-drive log shipped with tmdopt, and the script that makes it.

``tmdopt/data/logs/example_drive.csv``: 90 s at 100 Hz of the paper's quarter car
(:meth:`~tmdopt.models.quarter_car.QuarterCar.paper`) driven at 72 km/h over a random ISO 8608 class B road
(Gd(n0) = 64e-6 m³, waviness 2), with an accelerometer on the body (m/s²) and one on the wheel (in g), each with
white sensor noise (0.02 m/s² and 0.2 m/s²). The road velocity of a waviness-2 road is white, so the model's
state at the samples is exactly a first-order autoregression, whose transition and noise covariance come from one
matrix exponential (Van Loan): the log is the model's outputs sampled as a logger without an anti-aliasing filter
samples them, with every aliased image in, the case :mod:`~tmdopt.identification.spectral` models. Values are
written to 5 significant digits. Regenerate it (the package's copy, from a checkout) with::

    python -c "from tmdopt.identification.example import write_example_log; write_example_log()"

and identify it with ``tmdopt identify --vehicle paper_car`` and the path :func:`example_log_path` returns.
"""

from __future__ import annotations

import os
from importlib import resources

import jax
import jax.scipy.linalg  # noqa: F401  (jax.scipy.linalg.expm)
import numpy as np

from tmdopt.core import checks
from tmdopt.core.fileio import write_text
from tmdopt.models.families import QUARTER_CAR
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.roads.psd import N0

__all__ = ["EXAMPLE", "example_channels", "example_drive", "example_log_path", "example_log_text", "write_example_log"]

EXAMPLE = {"gd0": 64e-6, "speed": 20.0, "fs": 100.0, "duration": 90.0, "settle": 20.0,
           "noise": {"body_acc": 0.02, "wheel_acc": 0.2}, "seed": 2026}
"""What the example log is: the road (Gd(n0), m³, waviness 2; m/s), the log's sample rate (Hz), length and the
settling time dropped before it (s), the sensor noise (m/s²) and the seed."""


def example_log_path() -> str:
    """The path of the shipped example log."""
    return str(resources.files("tmdopt") / "data" / "logs" / "example_drive.csv")


def example_channels(duration: float | None = None, fs: float | None = None, seed: int | None = None) -> dict:
    """The example's sensor channels ``{"body_acc", "wheel_acc"}`` (m/s², (N,) each), sampled exactly (the module
    doc); ``duration`` (s), ``fs`` (Hz) and ``seed`` default to :data:`EXAMPLE`'s (the benchmark takes a longer log)."""
    return _sampled(duration, fs, seed, road=False)[0]


def example_drive(duration: float | None = None, fs: float | None = None, seed: int | None = None) -> tuple:
    """The example's car on the same kind of road with the road measured: ``(channels, road)``, the sensor channels
    as :func:`example_channels` and the road's height under the wheel at each sample (m, (N,)), all sampled exactly
    (the road displacement is one more state, the integral of the white road velocity). A drive for
    :func:`~tmdopt.identification.measured_road.identify_with_road`; its random draws differ from
    :func:`example_channels`' for the same seed."""
    return _sampled(duration, fs, seed, road=True)


def _sampled(duration, fs, seed, road: bool):
    e = EXAMPLE
    for name, v in (("duration", duration), ("fs", fs)):
        if v is not None:
            checks.positive(name, v, scalar=True)
    if seed is not None:
        checks.integer("seed", seed, 0)
    fs = e["fs"] if fs is None else float(fs)
    duration = e["duration"] if duration is None else float(duration)
    dt = 1.0 / fs
    car = QuarterCar.paper()
    channels = ("body_acc", "wheel_acc")
    model = QUARTER_CAR.plant(0).model
    A, B, C, D = (np.asarray(x) for x in model.state_space(QUARTER_CAR.params(car, None),
                                                           tuple(QUARTER_CAR.sensors[c] for c in channels)))
    if np.any(D):  # not with the paper's car (no tire damper); a guard should the example change
        raise ValueError("the example's sensors must not feed the road velocity through (a tire damper)")
    if road:  # the road displacement x0' = v0 as one more state
        A = np.block([[A, np.zeros((len(A), 1))], [np.zeros((1, len(A) + 1))]])
        B = np.vstack([B[:, :1], [[1.0]]])
        C = np.hstack([C, np.zeros((len(C), 1))])
    # waviness 2: the road velocity is white, of intensity q; the state sampled at dt is exactly x_{k+1} = Ad x_k + w_k,
    # cov(w) = Qd, both from one matrix exponential (Van Loan)
    n = A.shape[0]
    q = 2.0 * np.pi ** 2 * e["gd0"] * N0 ** 2 * e["speed"]
    E = np.asarray(jax.scipy.linalg.expm(np.block([[-A, q * B @ B.T], [np.zeros((n, n)), A.T]]) * dt))
    Ad = E[n:, n:].T
    Qd = Ad @ E[:n, n:]
    w, V = np.linalg.eigh(0.5 * (Qd + Qd.T))
    root = V * np.sqrt(np.clip(w, 0.0, None))
    rng = np.random.default_rng(e["seed"] if seed is None else seed)
    n_log = int(round(duration * fs))
    skip = int(round(e["settle"] * fs))  # from rest: the first seconds are dropped
    W = rng.standard_normal((skip + n_log, n)) @ root.T
    x = np.zeros(n)
    X = np.empty((skip + n_log, n))
    for k in range(skip + n_log):  # a 4- or 5-state model, once per log
        X[k] = x
        x = Ad @ x + W[k]
    y = X[skip:] @ C.T  # (n_log, 2)
    out = {c: y[:, i] + e["noise"][c] * rng.standard_normal(n_log) for i, c in enumerate(channels)}
    return out, (X[skip:, -1] if road else None)


def example_log_text() -> str:
    """The example log's CSV text, computed (see the module doc)."""
    ch = example_channels()
    fs = EXAMPLE["fs"]
    lines = ["# tmdopt example test-drive log: the paper's quarter car at 72 km/h on an ISO 8608 class B road,",
             "# sampled exactly by tmdopt (tmdopt.identification.example: its doc says how)",
             "time [s], body_acc [m/s^2], wheel_acc [g], speed [km/h]"]
    lines += [f"{k / fs:.4f}, {b:.5g}, {w / 9.80665:.5g}, 72"
              for k, (b, w) in enumerate(zip(ch["body_acc"], ch["wheel_acc"]))]
    return "\n".join(lines) + "\n"


def write_example_log(path: str | None = None) -> str:
    """Write the example log (default: over the package's copy); returns the path."""
    path = example_log_path() if path is None else os.fspath(path)
    write_text(path, example_log_text())
    return path
