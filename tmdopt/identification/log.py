"""Test-drive logs: a reader with every check made before any fitting.

A log is a uniformly sampled record of a vehicle's measured outputs on a road driven at a constant speed.

**CSV** (``,``, ``;``, tab or space separated; ``#`` / ``%`` / ``//`` comments): one header line naming the
columns with their units in brackets or parentheses, then one row per sample::

    time [s], body_acc [m/s^2], wheel_acc [g], sws [mm], speed [km/h], road [mm]

**NumPy** ``.npz``: one array per column in SI units (``time`` in s, or a scalar ``fs`` in Hz; ``speed`` a
scalar or a column).

Columns: ``time`` (s or ms; or ``fs=`` / the npz's ``fs`` instead), ``speed`` (m/s or km/h; or ``speed=``), and
the vehicle family's sensor channels (:attr:`tmdopt.models.families.Family.sensors`; the quarter car's:
``body_acc`` and ``wheel_acc`` in m/s² or g, ``sws`` in m or mm). ``body_acc`` is required. ``road`` (m or mm),
optional: the measured profile's height under the wheel at each sample (a profile measured against distance,
resampled at ``x = V t``), for identification with a measured road
(:func:`~tmdopt.identification.measured_road.identify_with_road`).

Refused, with one line naming the file and the problem: an unknown column or unit, a missing ``body_acc`` or
time base, non-uniform sampling (a spread of the time steps over 1e-6 of their mean), NaN or infinite values
(the first one's row), a clipped channel (:data:`CLIP_RUN` or more consecutive samples at the channel's extreme
value: a sensor at its range), a speed that varies by more than :data:`SPEED_SPREAD`, a record shorter than
:data:`MIN_CYCLES` cycles of the band's lowest frequency, and more than :data:`MAX_LOG_SAMPLES` samples.
"""

from __future__ import annotations

import os
import re
from typing import Mapping, NamedTuple

import numpy as np

from tmdopt.core import checks
from tmdopt.roads.measured import numeric_lines

__all__ = ["CLIP_RUN", "DriveLog", "MAX_LOG_SAMPLES", "MIN_CYCLES", "SPEED_SPREAD", "UNITS", "load_log", "drive_log"]

UNITS = {"time": {"s": 1.0, "ms": 1e-3}, "speed": {"m/s": 1.0, "km/h": 1 / 3.6},
         "acc": {"m/s^2": 1.0, "m/s2": 1.0, "g": 9.80665}, "displacement": {"m": 1.0, "mm": 1e-3}}
"""Accepted units of each kind of column and their factor to SI."""

_KIND = {"time": "time", "speed": "speed", "road": "displacement"}

CLIP_RUN = 5
"""Consecutive samples at a channel's extreme value that mark it as clipped."""

SPEED_SPREAD = 0.05
"""Largest relative spread (max − min)/mean of a speed column: the model is for one constant speed."""

MIN_CYCLES = 10
"""A record must last at least this many periods of the lowest frequency it is fitted over."""

MAX_LOG_SAMPLES = 20_000_000
"""Most samples of a log (a 10-minute log at 200 Hz has 120,000)."""


class DriveLog(NamedTuple):
    """A checked test-drive log, SI units.

    Attributes:
        fs: sample rate, Hz. speed: the constant speed, m/s.
        channels: ``{sensor: (N,) array}`` of the vehicle family's sensor channels, SI.
        source: where it came from (a path, or ``"arrays"``).
        road: ``(N,)`` the measured road's height under the wheel at each sample, m, or None (not measured).
    """

    fs: float
    speed: float
    channels: Mapping
    source: str = "arrays"
    road: object = None

    @property
    def duration(self) -> float:
        """Length of the record, s."""
        return len(next(iter(self.channels.values()))) / self.fs


def _kind(name: str, sensors) -> str:
    if name in _KIND:
        return _KIND[name]
    if name in sensors:
        return "acc" if sensors[name].kind == "acc" else "displacement"
    return ""


def drive_log(channels: Mapping, *, fs: float, speed, sensors, source: str = "arrays", band_low: float = 0.5,
              road=None) -> DriveLog:
    """A :class:`DriveLog` from arrays in SI units, checked as the module says.

    Args:
        channels: ``{sensor: (N,) array}`` (e.g. ``{"body_acc": a}``), SI. fs: sample rate, Hz.
        speed: m/s, one value or an (N,) column (constant within :data:`SPEED_SPREAD`).
        sensors: the vehicle family's sensors (:attr:`~tmdopt.models.families.Family.sensors`, ``{name: Output}``).
        source: named in errors. band_low: the lowest frequency the log will be fitted over, Hz (its length check).
        road: ``(N,)`` the measured road's height under the wheel at each sample, m (optional).

    Raises:
        ValueError: naming the source and the problem.
    """
    checks.positive("fs", fs, scalar=True)
    checks.positive("band_low", band_low, scalar=True)
    if not isinstance(channels, Mapping) or not channels:
        raise ValueError(f"{source}: channels must be a non-empty dict of sensor arrays, got {channels!r}"[:300])
    unknown = [k for k in channels if k not in sensors]
    if unknown:
        raise ValueError(f"{source}: unknown channel {unknown[0]!r} (the vehicle's sensors: {', '.join(sensors)})")
    if "body_acc" not in channels:
        raise ValueError(f"{source}: a body_acc channel is required (has {', '.join(channels)})")
    out, n = {}, None
    for k, v in channels.items():
        a = np.asarray(v, dtype=float)
        if a.ndim != 1 or (n is not None and len(a) != n):
            raise ValueError(f"{source}: channel {k!r} must be one column of the same length as the others, got shape {a.shape}")
        n = len(a)
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ValueError(f"{source}: channel {k!r} has a non-finite value at sample {bad[0]} ({a[bad[0]]!r}); "
                             "cut the record or fill the gap first")
        _check_clipping(a, k, source)
        out[k] = a
    if n > MAX_LOG_SAMPLES:
        raise ValueError(f"{source}: {n} samples, more than {MAX_LOG_SAMPLES}; split the record")
    need = MIN_CYCLES / float(band_low)
    if n / float(fs) < need:
        raise ValueError(f"{source}: {n / float(fs):.3g} s is too short: fitting down to {band_low:g} Hz needs at least "
                         f"{need:.3g} s ({MIN_CYCLES} cycles)")
    sp = np.asarray(speed, dtype=float)
    if sp.ndim == 1 and len(sp) != n:
        raise ValueError(f"{source}: the speed column has {len(sp)} values for {n} samples")
    if sp.ndim > 1 or not np.all(np.isfinite(sp)) or np.any(sp <= 0):
        raise ValueError(f"{source}: speed must be positive and finite (m/s), got {speed!r}"[:300])
    spread = (sp.max() - sp.min()) / sp.mean()
    if spread > SPEED_SPREAD:
        raise ValueError(f"{source}: the speed varies by {100 * spread:.1f} % (from {sp.min():.3g} to {sp.max():.3g} m/s); "
                         f"the model is for one constant speed (at most {100 * SPEED_SPREAD:g} %): cut a steady section")
    if road is not None:
        road = np.asarray(road, dtype=float)
        if road.shape != (n,):
            raise ValueError(f"{source}: the road column must have one value per sample ({n}), got shape {road.shape}")
        bad = np.flatnonzero(~np.isfinite(road))
        if bad.size:
            raise ValueError(f"{source}: the road has a non-finite value at sample {bad[0]} ({road[bad[0]]!r}); "
                             "cut the record or fill the gap first")
    return DriveLog(float(fs), float(sp.mean()), out, source, road)


def _check_clipping(a, name, source):
    for ext in (a.max(), a.min()):
        run = np.diff(np.flatnonzero(np.diff(np.r_[0, (a == ext).astype(int), 0])))[::2]
        if run.size and run.max() >= CLIP_RUN and ext != 0:
            raise ValueError(f"{source}: channel {name!r} is clipped: {run.max()} consecutive samples at {ext:g} "
                             "(a sensor at its range); use a record within the sensor's range")


_HEAD = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*[\[(]\s*([^\])]+?)\s*[\])]\s*$")


def load_log(path, *, sensors, fs: float | None = None, speed: float | None = None, band_low: float = 0.5) -> DriveLog:
    """Read a test-drive log (CSV or ``.npz``, see the module doc) into a checked :class:`DriveLog`.

    Args:
        path: the file. sensors: the vehicle family's sensors (``{name: Output}``).
        fs: sample rate, Hz, where the file has no time column. speed: m/s, where it has no speed column.
        band_low: the lowest frequency the log will be fitted over, Hz (the length check).

    Raises:
        ValueError: ``PATH[:LINE]: problem``, before any fitting.
    """
    checks.instance("path", path, (str, os.PathLike), "a str or os.PathLike")
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file" if not os.path.exists(path) else f"{path}: is not a file")
    cols = _read_npz(path) if path.lower().endswith(".npz") else _read_csv(path, sensors)
    for k in cols:
        if k not in sensors and k not in _KIND and k != "fs":
            raise ValueError(f"{path}: unknown column {k!r} (known: time, speed, road, {', '.join(sensors)})")
    t = cols.pop("time", None)
    if "fs" in cols:
        fs = float(np.asarray(cols.pop("fs")))
    if t is not None:
        dt = np.diff(np.asarray(t, float))
        if dt.size < 1 or np.any(dt <= 0) or (dt.max() - dt.min()) > 1e-6 * dt.mean():
            raise ValueError(f"{path}: the time column is not uniformly sampled (steps from {dt.min():.6g} to "
                             f"{dt.max():.6g} s); resample onto a uniform grid first")
        fs = 1.0 / float(dt.mean())
    if fs is None:
        raise ValueError(f"{path}: no time base: give a time column or fs= (Hz)")
    sp = cols.pop("speed", None)
    if sp is None:
        if speed is None:
            raise ValueError(f"{path}: no speed: give a speed column or speed= (m/s)")
        sp = speed
    elif speed is not None:
        raise ValueError(f"{path}: has a speed column; speed={speed!r} would contradict it")
    road = cols.pop("road", None)
    return drive_log(cols, fs=fs, speed=sp, sensors=sensors, source=path, band_low=band_low, road=road)


def _read_npz(path: str) -> dict:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: np.asarray(z[k]) for k in z.files}
    except Exception as e:  # numpy raises several types for a malformed archive
        raise ValueError(f"{path}: not a readable .npz archive: {e}") from None


def _read_csv(path: str, sensors) -> dict:
    names, scale, rows = None, None, []
    for i, line, parts, vals in numeric_lines(path):
        if vals is None:
            if names is not None or rows:
                raise ValueError(f"{path}:{i}: expected {len(names or [])} numbers, got {line[:60]!r}")
            names, scale = [], []
            for c in (c for c in re.split(r"[,;\t]+", line) if c.strip()):
                m = _HEAD.match(c)
                if not m:
                    raise ValueError(f"{path}:{i}: column {c.strip()!r} must be 'name [unit]', e.g. 'body_acc [m/s^2]'")
                name, unit = m.group(1), m.group(2)
                kind = _kind(name, sensors)
                if not kind:
                    raise ValueError(f"{path}:{i}: unknown column {name!r} (known: time, speed, road, {', '.join(sensors)})")
                if unit not in UNITS[kind]:
                    raise ValueError(f"{path}:{i}: column {name!r} in {unit!r}: use one of {', '.join(UNITS[kind])}")
                names.append(name)
                scale.append(UNITS[kind][unit])
            if len(set(names)) != len(names):
                raise ValueError(f"{path}:{i}: a column is named twice ({', '.join(names)})")
            continue
        if names is None:
            raise ValueError(f"{path}:{i}: the first line must name the columns with units, e.g. 'time [s], body_acc [m/s^2]'")
        if len(vals) != len(names):
            raise ValueError(f"{path}:{i}: expected {len(names)} columns ({', '.join(names)}), got {len(vals)}")
        rows.append(vals)
        if len(rows) > MAX_LOG_SAMPLES:
            raise ValueError(f"{path}:{i}: more than {MAX_LOG_SAMPLES} samples; split the record")
    if not rows:
        raise ValueError(f"{path}: no data rows")
    a = np.asarray(rows) * np.asarray(scale)[None, :]
    return {n: a[:, j] for j, n in enumerate(names)}
