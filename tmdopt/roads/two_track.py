"""Measured two-track roads: reading the left and right tracks, and their coherence.

Reading (:func:`load_two_track`)
--------------------------------
* One CSV / text file with three columns, distance, left and right elevation (a header such as
  ``distance_m,left_mm,right_mm`` states the units; ``units=`` otherwise, default metres), comment and
  blank lines as :func:`tmdopt.roads.measured.load_profile` takes them;
* two one-track files (left, right), each as :func:`~tmdopt.roads.measured.load_profile` reads it: they
  must have the same spacing and the same number of samples;
* an OpenCRG file (``.crg``) with ``track=`` (m): the long sections at ``v = ±track/2``.

The coherence (:func:`estimate_coherence`)
------------------------------------------
Welch cross-spectra of the two tracks' slopes (first differences / dx: the same pre-whitening as
:func:`tmdopt.roads.measured.profile_psd`, which leaves the coherency unchanged), Hann window, 50 %
overlap, segments of ``segment`` metres (default two wavelengths of the band's lower edge); the result is
the coherency ``Re S_LR / sqrt(S_LL S_RR)`` the two-track model uses (:mod:`tmdopt.roads.coherence`), to be
fitted by :func:`tmdopt.roads.coherence.fit_nc`.
"""

from __future__ import annotations

import math
import os
import re
from typing import NamedTuple

import numpy as np

from tmdopt.core import checks
from tmdopt.roads.measured import (MAX_PROFILE_SAMPLES, MIN_SAMPLES, MeasuredProfile, load_profile, measured_profile,
                                   numeric_lines, time_profile)
from tmdopt.roads.profiles import DEFAULT_BAND, Profile

__all__ = ["TwoTrackProfile", "estimate_coherence", "load_two_track"]



class TwoTrackProfile(NamedTuple):
    """Left and right tracks of a measured road on one uniform distance grid (:class:`MeasuredProfile` each)."""

    left: MeasuredProfile
    right: MeasuredProfile

    @property
    def dx(self) -> float:
        """Spacing, m."""
        return self.left.dx

    def time_profile(self, speed: float, dt: float | None = None) -> Profile:
        """Both tracks driven at ``speed`` m/s: a :class:`~tmdopt.roads.profiles.Profile` with ``x0`` (2, N)."""
        a, b = time_profile(self.left, speed, dt), time_profile(self.right, speed, dt)
        return Profile(np.stack([np.asarray(a.x0), np.asarray(b.x0)]), a.dt)


def _read_three_columns(path: str, units):
    rows, header = [], None
    for i, line, parts, vals in numeric_lines(path):
        if vals is None:
            if rows or header is not None:
                raise ValueError(f"{path}:{i}: expected three numbers (distance, left, right), got {line[:60]!r}")
            header = line
            continue
        if len(vals) != 3:
            raise ValueError(f"{path}:{i}: expected three columns (distance, left, right), got {len(vals)}: {line[:60]!r}")
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"{path}:{i}: a value is not finite: {line[:60]!r}")
        if rows and vals[0] <= rows[-1][0]:
            raise ValueError(f"{path}:{i}: distance {parts[0]} is not greater than the previous {rows[-1][0]!r}")
        rows.append(vals)
        if len(rows) > MAX_PROFILE_SAMPLES:
            raise ValueError(f"{path}:{i}: more than {MAX_PROFILE_SAMPLES} samples; split the record")
    if len(rows) < MIN_SAMPLES:
        raise ValueError(f"{path}: {len(rows)} samples; a profile needs at least {MIN_SAMPLES}")
    if header is not None:
        cols = [c for c in re.split(r"[,;\t]+", header) if c.strip()]
        said = {("mm" if re.search(r"mm\b|\(mm\)|\[mm\]", c) else "m" if re.search(r"_m\b|\(m\)|\[m\]", c) else None)
                for c in cols[1:]}
        said.discard(None)
        if len(said) > 1:
            raise ValueError(f"{path}: the header gives the two tracks different units ({header[:60]!r})")
        head = said.pop() if said else None
        if units is not None and head is not None and head != units:
            raise ValueError(f"{path}: the header says elevation in {head} but units={units!r} was asked for")
        units = units or head
    a = np.asarray(rows)
    return a[:, 0], a[:, 1], a[:, 2], units or "m"


def load_two_track(path, right=None, *, track: float | None = None, units: str | None = None) -> TwoTrackProfile:
    """Read a two-track road (see the module doc).

    Args:
        path: a three-column file, the left track's file (with ``right``), or an OpenCRG file (with ``track``).
        right: the right track's file, or None.
        track: OpenCRG only: the track width, m (the long sections at ``v = ±track/2``).
        units: elevation unit ``"m"`` or ``"mm"`` (default: from the header, else metres).

    Returns:
        :class:`TwoTrackProfile`.

    Raises:
        ValueError: ``PATH[:LINE]: problem`` for a malformed file; tracks of different spacing or length.
    """
    checks.instance("path", path, (str, os.PathLike), "a str or os.PathLike")
    path = os.fspath(path)
    if units is not None and units not in ("m", "mm"):
        raise ValueError(f"units must be 'm' or 'mm', got {units!r}")
    if path.lower().endswith(".crg"):
        if track is None:
            raise ValueError(f"{path}: an OpenCRG two-track read needs track= (the track width, m)")
        checks.positive("track", track, scalar=True)
        return _same_grid(load_profile(path, units, lateral=0.5 * float(track)),
                          load_profile(path, units, lateral=-0.5 * float(track)))
    if right is not None:
        import warnings

        with warnings.catch_warnings():  # a missing unit is said once per file by load_profile: keep both
            warnings.simplefilter("always")
            return _same_grid(load_profile(path, units), load_profile(os.fspath(right), units))
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file" if not os.path.exists(path) else f"{path}: is not a file")
    s, zl, zr, units = _read_three_columns(path, units)
    return TwoTrackProfile(measured_profile(s, zl, f"{path} (left)", units), measured_profile(s, zr, f"{path} (right)", units))


def _same_grid(left: MeasuredProfile, right: MeasuredProfile) -> TwoTrackProfile:
    if abs(left.dx - right.dx) > 1e-9 * left.dx:
        raise ValueError(f"the tracks have different spacings: {left.source} {left.dx:g} m, {right.source} {right.dx:g} m")
    if len(left.elevation) != len(right.elevation):
        raise ValueError(f"the tracks have different lengths: {left.source} {len(left.elevation)} samples, "
                         f"{right.source} {len(right.elevation)}")
    return TwoTrackProfile(left, right)


def estimate_coherence(road: TwoTrackProfile, band=DEFAULT_BAND, segment: float | None = None) -> tuple:
    """Welch estimate of the coherency ``Re S_LR / sqrt(S_LL S_RR)`` of two tracks, over ``band`` (cycles/m).

    Args:
        road: :class:`TwoTrackProfile`. band: (lo, hi) cycles/m. segment: Welch segment length, m (default
            ``2 / band[0]``, at most the record).

    Returns:
        ``(n, gamma, averages)``: spatial frequencies (cycles/m) inside the band, the coherency there, and
        the number of segments averaged.
    """
    checks.instance("road", road, TwoTrackProfile)
    dx = road.dx
    zl, zr = np.asarray(road.left.elevation, float), np.asarray(road.right.elevation, float)
    L = dx * (len(zl) - 1)
    seg = min(2.0 / float(band[0]) if segment is None else float(segment), L)
    checks.positive("segment", seg, scalar=True)
    m = max(int(round(seg / dx)), 8)
    sl, sr = np.diff(zl) / dx, np.diff(zr) / dx
    if m > len(sl):
        raise ValueError(f"estimate_coherence: the record ({L:g} m) is shorter than one segment ({seg:g} m)")
    step = m // 2
    starts = range(0, len(sl) - m + 1, step)
    w = np.hanning(m)
    Fl = np.stack([np.fft.rfft(w * (sl[i:i + m] - sl[i:i + m].mean())) for i in starts])
    Fr = np.stack([np.fft.rfft(w * (sr[i:i + m] - sr[i:i + m].mean())) for i in starts])
    Sll, Srr = np.mean(np.abs(Fl) ** 2, 0), np.mean(np.abs(Fr) ** 2, 0)
    Slr = np.mean(Fl * np.conj(Fr), 0)
    n = np.fft.rfftfreq(m, dx)
    keep = (n >= band[0]) & (n <= band[1]) & (Sll > 0) & (Srr > 0)
    return n[keep], np.real(Slr[keep]) / np.sqrt(Sll[keep] * Srr[keep]), len(starts)
