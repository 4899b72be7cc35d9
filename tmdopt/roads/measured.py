"""Measured road profiles: reading them, their displacement PSD, and the ISO 8608 fit.

Reading (:func:`load_profile`)
------------------------------
* CSV or plain text, two columns: distance (m) and elevation (m or mm), separated by commas,
  semicolons, tabs or spaces. Blank lines and comment lines (starting with ``#``, ``%`` or ``//``)
  are skipped; one header line is optional. The elevation unit is ``units="m"`` / ``"mm"``, or
  taken from the header (``elevation_mm``, ``z (mm)``, ``height [mm]``; the distance column may say
  ``mm`` too), else metres; a flag that contradicts the header is an error.
* OpenCRG files (``.crg``) through the optional ``pyopencrg`` package (``pip install
  tmdopt[crg]``): the longitudinal profile along the reference line (``v = 0``, or ``lateral=``).
* Uniform spacing is detected when every distance is within 1 % of a spacing of the uniform grid
  from the first to the last distance (files print distances rounded); otherwise the profile is
  **resampled by linear interpolation onto a uniform grid at the median spacing** (linear
  interpolation is a mild low-pass near the Nyquist wavenumber; the record's distances are kept in
  :attr:`MeasuredProfile.raw_spacing`). The distance axis starts at 0.
* Errors, all ``ValueError`` naming the file and the line: a line that is not two numbers, a NaN or
  infinite value, a distance not greater than the previous one, fewer than :data:`MIN_SAMPLES`
  samples.

The PSD (:func:`profile_psd`)
-----------------------------
One-sided spatial displacement PSD (m³ = m² per cycle/m) by Welch's method on the *slope* of the
profile (first differences / dx), divided by the difference filter's gain
``(2 sin(π n dx) / dx)²``: pre-whitening makes the steep road spectrum (n^-2) nearly flat, so the
Hann window's leakage does not bias the low wavenumbers, and removing each segment's mean slope is
a linear detrend of each segment of the elevation. Hann window, 50 % overlap; segments of at least
``2 / n_lo`` metres (two wavelengths of the band's lower edge, 182 m for ISO 8608's 0.011
cycles/m), or ``segment`` metres; the number of averages is reported.

The fit (:func:`fit_iso8608`)
-----------------------------
``Gd(n) = Gd(n0) (n / n0)^(-w)`` over the band (default ISO 8608's 0.011–2.83 cycles/m), by
maximum Whittle (Gamma) likelihood on the Welch bins, each bin weighted by 1 / (bins in its
third-octave band) so that each third-octave band counts equally, as ISO 8608's octave-band
presentation does. A least-squares line through log P is biased low by about e^-γ ≈ 0.56 for a raw
periodogram (the mean of the log of an exponential variable is log of its mean − γ); the Whittle
estimating equation ``Σ u (P/S − 1) ∂ log S = 0`` is unbiased for any number of averages, so no
correction factor is needed. The class letter follows the standard's boundaries
(:func:`tmdopt.roads.psd.iso_class`). Fit quality: the RMS deviation of the third-octave band levels
from the fitted line (dB), R² of those levels, and sandwich standard errors of log Gd(n0) and w
(approximate: they ignore the correlation of neighbouring Welch bins).
"""

from __future__ import annotations

import math
import os
import re
from typing import NamedTuple

import numpy as np

from tmdopt.core import checks
from tmdopt.roads.profiles import DEFAULT_BAND, Profile, from_distance
from tmdopt.roads.psd import N0, ISO8608_GD0, RoadPSD, iso_class
from tmdopt.roads.spectra import welch

__all__ = ["MAX_PROFILE_SAMPLES", "MIN_SAMPLES", "Iso8608Fit", "MeasuredProfile", "ProfilePSD", "fit_iso8608", "load_profile", "numeric_lines",
           "measured_profile", "plot_profile_psd", "profile_psd", "third_octave", "time_profile"]

MIN_SAMPLES = 64
"""Fewest samples a profile file may hold."""

MAX_PROFILE_SAMPLES = 5_000_000
"""Most samples a profile may hold (50 km at 1 cm); longer records are refused, not truncated."""

_COMMENT = ("#", "%", "//")
_MM = re.compile(r"(\bmm\b|_mm\b|\(mm\)|\[mm\])", re.I)
_M = re.compile(r"(\bm\b|_m\b|\(m\)|\[m\])", re.I)


class MeasuredProfile(NamedTuple):
    """A longitudinal road profile on a uniform distance grid.

    Attributes:
        elevation: (M,) elevation, m, at distances ``k dx`` (k = 0 .. M-1).
        dx: spacing, m.
        source: the file it came from (or a label).
        resampled: True when the file's spacing was not uniform and the profile was linearly
            interpolated onto the grid.
        raw_spacing: (min, median, max) spacing of the file's distances, m.
        units: the elevation unit read (``"m"`` or ``"mm"``).
    """

    elevation: np.ndarray
    dx: float
    source: str = "<array>"
    resampled: bool = False
    raw_spacing: tuple = (float("nan"),) * 3
    units: str = "m"

    @property
    def n_samples(self) -> int:
        return int(self.elevation.shape[0])

    @property
    def length(self) -> float:
        """(M - 1) dx, m."""
        return (self.n_samples - 1) * self.dx

    @property
    def distance(self) -> np.ndarray:
        return np.arange(self.n_samples) * self.dx

    @property
    def rms(self) -> float:
        """RMS elevation about the least-squares line through the profile, m."""
        s = self.distance
        z = self.elevation - np.polyval(np.polyfit(s, self.elevation, 1), s)
        return float(np.sqrt(np.mean(z**2)))


def measured_profile(distance, elevation, source: str = "<array>", units: str = "m") -> MeasuredProfile:
    """A :class:`MeasuredProfile` from arrays (elevation in ``units``), resampled if not uniform.

    Raises:
        ValueError: fewer than :data:`MIN_SAMPLES` samples, NaN, distances not increasing.
    """
    s = np.asarray(distance, dtype=float).reshape(-1)
    z = np.asarray(elevation, dtype=float).reshape(-1)
    if units not in ("m", "mm"):
        raise ValueError(f"units must be 'm' or 'mm', got {units!r}")
    if s.shape != z.shape:
        raise ValueError(f"{source}: distance and elevation differ in length ({s.size} vs {z.size})")
    if s.size < MIN_SAMPLES:
        raise ValueError(f"{source}: {s.size} samples; a profile needs at least {MIN_SAMPLES}")
    if s.size > MAX_PROFILE_SAMPLES:
        raise ValueError(f"{source}: {s.size} samples; at most {MAX_PROFILE_SAMPLES} are accepted (split the record)")
    for name, a in (("distance", s), ("elevation", z)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ValueError(f"{source}: sample {bad[0] + 1}: {name} is {a[bad[0]]!r}")
    d = np.diff(s)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        i = bad[0] + 1
        raise ValueError(f"{source}: sample {i + 1}: distance {s[i]!r} is not greater than the previous {s[i - 1]!r}")
    return _uniform(s, z * (1e-3 if units == "mm" else 1.0), source, units)


def _uniform(s, z, source, units) -> MeasuredProfile:
    d = np.diff(s)
    spacing = (float(d.min()), float(np.median(d)), float(d.max()))
    dx = (s[-1] - s[0]) / (s.size - 1)
    if np.max(np.abs(s - (s[0] + dx * np.arange(s.size)))) <= 0.01 * dx:
        return MeasuredProfile(z.copy(), float(dx), source, False, spacing, units)
    dx = spacing[1]
    n = int(math.floor((s[-1] - s[0]) / dx + 1e-9)) + 1
    if n > MAX_PROFILE_SAMPLES:
        raise ValueError(f"{source}: resampling at the median spacing {dx:g} m would give {n} samples; at most "
                         f"{MAX_PROFILE_SAMPLES} are accepted")
    grid = s[0] + dx * np.arange(n)
    return MeasuredProfile(np.interp(grid, s, z), float(dx), source, True, spacing, units)


def _units_from_header(header: str, flag, source: str, line: int) -> tuple:
    cols = [c for c in re.split(r"[,;\t]+|\s{2,}", header.strip()) if c.strip()]
    if len(cols) < 2:
        cols = header.split()
    dist_mm = bool(cols and _MM.search(cols[0]))
    head = "mm" if len(cols) > 1 and _MM.search(cols[1]) else ("m" if len(cols) > 1 and _M.search(cols[1]) else None)
    if flag is not None and head is not None and flag != head:
        raise ValueError(f"{source}:{line}: the header says elevation in {head} but units={flag!r} was asked for")
    return dist_mm, flag or head or "m", head is not None


def numeric_lines(path: str):
    """The data and header lines of a text table (CSV, ``;``, tab or space separated; blank lines and comments
    ``#``, ``%``, ``//`` skipped): yields ``(line number, line, fields, numbers)``, ``numbers`` None where a
    field is not a number (a header).

    Raises:
        ValueError: the file cannot be read as UTF-8 text (naming it).
    """
    try:
        with open(path, encoding="utf-8-sig") as f:
            lines = f.read().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: cannot read: {e}") from None
    for i, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith(_COMMENT):
            continue
        parts = [p for p in re.split(r"[,;\t ]+", line) if p]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            vals = None
        yield i, line, parts, vals


def _read_text(path: str, units):
    rows, where, header_seen, dist_mm, stated = [], [], False, False, False
    for i, line, parts, vals in numeric_lines(path):
        if vals is None:
            if rows or header_seen:
                raise ValueError(f"{path}:{i}: expected two numbers (distance, elevation), got {line[:60]!r}")
            header_seen = True
            dist_mm, units, stated = _units_from_header(line, units, path, i)
            continue
        if len(vals) != 2:
            raise ValueError(f"{path}:{i}: expected two columns (distance, elevation), got {len(vals)}: {line[:60]!r}")
        for name, v in zip(("distance", "elevation"), vals):
            if not math.isfinite(v):
                raise ValueError(f"{path}:{i}: {name} is {v!r}")
        if rows and vals[0] <= rows[-1][0]:
            raise ValueError(f"{path}:{i}: distance {parts[0]} is not greater than the previous "
                             f"{rows[-1][0]!r} (line {where[-1]})")
        rows.append(vals)
        where.append(i)
        if len(rows) > MAX_PROFILE_SAMPLES:
            raise ValueError(f"{path}:{i}: more than {MAX_PROFILE_SAMPLES} samples; split the record")
    if len(rows) < MIN_SAMPLES:
        raise ValueError(f"{path}: {len(rows)} samples; a profile needs at least {MIN_SAMPLES}")
    a = np.asarray(rows)
    return a[:, 0] * (1e-3 if dist_mm else 1.0), a[:, 1], units or "m", stated


def _read_crg(path: str, lateral: float):
    try:
        import pyopencrg
    except ImportError:
        raise ValueError(f"{path}: reading OpenCRG files needs the optional package pyopencrg "
                         "(pip install 'tmdopt[crg]')") from None
    try:
        road = pyopencrg.read(path)
        u, z = road.long_section(float(lateral))
    except Exception as e:  # pyopencrg raises its own types for malformed files
        raise ValueError(f"{path}: not a readable OpenCRG file: {e}") from None
    return np.asarray(u, float), np.asarray(z, float), "m"


def load_profile(path: str, units: str | None = None, lateral: float = 0.0) -> MeasuredProfile:
    """Read a measured longitudinal profile (CSV / text, or OpenCRG ``.crg``); see the module doc.

    Args:
        path: the file.
        units: elevation unit ``"m"`` or ``"mm"`` (default: from the header, else m).
        lateral: OpenCRG only: the lateral position v of the long section, m.

    Returns:
        :class:`MeasuredProfile` (uniform spacing; resampled if the file's was not).

    Raises:
        ValueError: ``PATH:LINE: problem`` for a malformed file.
    """
    checks.instance("path", path, (str, os.PathLike), "a str or os.PathLike")
    path = os.fspath(path)
    if units is not None and units not in ("m", "mm"):
        raise ValueError(f"units must be 'm' or 'mm', got {units!r}")
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file" if not os.path.exists(path) else f"{path}: is not a file")
    if path.lower().endswith(".crg"):
        s, z, units = _read_crg(path, lateral)
    else:
        given = units
        s, z, units, in_header = _read_text(path, units)
        if given is None and not in_header:
            import warnings

            rms = float(np.std(z))
            hint = (f" (their RMS is {rms:.3g} m: almost surely millimetres)" if rms > 0.05 else "")
            warnings.warn(f"{path}: neither a header with units (e.g. distance_m,elevation_mm) nor units= says the "
                          f"elevations' unit: read as metres{hint}; pass units='mm' (--units mm) or add the header",
                          UserWarning, stacklevel=2)
    return measured_profile(s, z, path, units)


class ProfilePSD(NamedTuple):
    """Welch estimate of a profile's one-sided displacement PSD.

    Attributes:
        n: (K,) spatial frequencies, cycles/m (DC dropped).
        psd: (K,) Gd(n), m³.
        averages: number of Welch segments averaged.
        segment: segment length, m (frequency resolution 1 / segment).
        dx: the profile's spacing, m.
    """

    n: np.ndarray
    psd: np.ndarray
    averages: int
    segment: float
    dx: float


def profile_psd(profile: MeasuredProfile, band=DEFAULT_BAND, segment: float | None = None) -> ProfilePSD:
    """Displacement PSD of ``profile`` (pre-whitened Welch; see the module doc).

    Args:
        profile: :class:`MeasuredProfile`.
        band: (lo, hi) cycles/m the estimate must cover: it sets the segment length (at least
            ``2 / lo``) and needs ``hi`` below the Nyquist wavenumber ``1 / (2 dx)``.
        segment: segment length, m (default ``2 / lo``).

    Raises:
        ValueError: the profile is shorter than one segment, or sampled too coarsely for ``hi``.
    """
    checks.instance("profile", profile, MeasuredProfile)
    if segment is not None:
        checks.positive("segment", segment, scalar=True)
    lo, hi = _band(band)
    src = profile.source
    if not hi < 0.5 / profile.dx:
        raise ValueError(f"{src}: spacing {profile.dx:g} m is too coarse for the band's upper edge {hi:g} cycles/m "
                         f"(needs dx < {0.5 / hi:.4g} m); pass a lower band")
    need = 2.0 / lo if segment is None else float(segment)
    checks.positive("segment", need)
    nper = int(math.ceil(need / profile.dx - 1e-9))
    if segment is not None and nper < 4:
        raise ValueError(f"{src}: segment {float(segment):g} m is at most {4 * profile.dx:g} m, four samples of "
                         f"{profile.dx:g} m: pass a longer segment (at least two wavelengths of the band's lower edge, "
                         f"{2.0 / lo:.6g} m)")
    if nper + 1 > profile.n_samples:
        if segment is not None:
            raise ValueError(f"{src}: segment {float(segment):g} m is longer than the profile ({profile.length:.6g} m): "
                             "pass a shorter segment")
        raise ValueError(f"{src}: profile of {profile.length:.6g} m is too short for the band's lower edge {lo:g} "
                         f"cycles/m (needs at least {need:.6g} m: two wavelengths); pass a higher band")
    slope = np.diff(profile.elevation) / profile.dx
    f, p = welch(slope, 1.0 / profile.dx, nperseg=nper)
    f, p = np.asarray(f)[1:], np.asarray(p)[1:]
    gain = (2.0 * np.sin(np.pi * f * profile.dx) / profile.dx) ** 2
    step = nper - nper // 2
    averages = (slope.size - nper // 2) // step
    return ProfilePSD(f, p / gain, int(averages), nper * profile.dx, profile.dx)


def _band(band) -> tuple:
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise ValueError(f"band must be (lo, hi) cycles/m, got {band!r}") from None
    checks.positive("band lower edge", lo)
    if not (math.isfinite(hi) and hi > lo):
        raise ValueError(f"band must have a finite upper edge above the lower, got {band!r}")
    return lo, hi


def third_octave(n, psd, band=DEFAULT_BAND) -> tuple:
    """Mean PSD per third-octave band from the band's lower edge: ``(centres, means, counts)``
    (geometric centres, cycles/m; bands holding no bin are left out)."""
    lo, hi = _band(band)
    n, psd = checks.real("n", n), checks.real("psd", psd)
    if n.ndim != 1 or psd.shape != n.shape:
        raise ValueError(f"n and psd must be 1-D of one length, got shapes n {n.shape}, psd {psd.shape}")
    sel = (n >= lo) & (n <= hi)
    idx = np.floor(3.0 * np.log2(n[sel] / lo) + 1e-12).astype(int)
    ks = np.unique(idx)
    centres = lo * 2.0 ** ((ks + 0.5) / 3.0)
    means = np.array([psd[sel][idx == k].mean() for k in ks])
    counts = np.array([int(np.sum(idx == k)) for k in ks])
    return centres, means, counts


class Iso8608Fit(NamedTuple):
    """ISO 8608 fit of a profile's PSD.

    Attributes:
        gd0: fitted Gd(n0), m³ (n0 = 0.1 cycles/m). waviness: fitted w.
        road_class: class letter of ``gd0`` by the standard's boundaries.
        band: (lo, hi) cycles/m fitted. bins: Welch bins in the band. averages: Welch averages.
        error_db: RMS deviation of the third-octave band levels from the fit, dB.
        r2: R² of the third-octave band levels (log10) explained by the fitted line.
        se_log_gd0, se_waviness: approximate standard errors of ln Gd(n0) and w (0 when fixed).
        waviness_fitted: False when w was fixed (``fit_iso8608(..., waviness=W)``).
    """

    gd0: float
    waviness: float
    road_class: str
    band: tuple
    bins: int
    averages: int
    error_db: float
    r2: float
    se_log_gd0: float
    se_waviness: float
    waviness_fitted: bool = True

    def road(self, speed: float) -> RoadPSD:
        """The fitted road at ``speed`` m/s."""
        checks.positive("speed", speed)
        return RoadPSD(float(self.gd0), float(speed), float(self.waviness))


def _whittle(x, p, u):
    """argmin over (a, w) of Σ u [log S + P/S], S = a e^{-w x}: returns (a, w, H^-1 J H^-1)."""
    def score(w):
        q = u * p * np.exp(w * (x - x.mean()))
        return np.sum(q * x) / np.sum(q) - np.sum(u * x) / np.sum(u)  # dJ/dw / U, increasing in w

    lo, hi = 0.0, 10.0
    if score(lo) > 0 or score(hi) < 0:
        raise ValueError(f"waviness fit did not bracket a solution in [{lo}, {hi}]")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if score(mid) < 0 else (lo, mid)
    w = 0.5 * (lo + hi)
    a = np.sum(u * p * np.exp(w * x)) / np.sum(u)
    g = np.stack([np.ones_like(x), -x], axis=1)  # d log S / d(log a, w)
    r = p / (a * np.exp(-w * x)) - 1.0
    H = (u[:, None] * g).T @ g
    J = ((u * r)[:, None] * g).T @ ((u * r)[:, None] * g)
    Hi = np.linalg.inv(H)
    return a, w, Hi @ J @ Hi


def fit_iso8608(psd: ProfilePSD, band=DEFAULT_BAND, waviness: float | None = None) -> Iso8608Fit:
    """Fit ``Gd(n0) (n/n0)^-w`` to a :class:`ProfilePSD` over ``band`` (see the module doc).

    Args:
        psd: the estimate. band: (lo, hi) cycles/m.
        waviness: fix w (e.g. 2, the classic ISO classes, whose roads tune by exact H2) and fit Gd(n0)
            alone; ``None`` (default) fits both.

    Raises:
        ValueError: fewer than 6 bins in the band, or a band outside the estimate.
    """
    checks.instance("psd", psd, ProfilePSD)
    if waviness is not None:
        checks.positive("waviness", waviness, scalar=True)
    lo, hi = _band(band)
    inband = (psd.n >= lo) & (psd.n <= hi)
    sel = inband & (psd.psd > 0)
    if np.sum(inband) >= 6 and not np.any(sel):
        raise ValueError(f"the profile's PSD is zero over the band ({lo:g}, {hi:g}) cycles/m: a flat (or straight) "
                         "profile has no roughness to fit")
    if np.sum(sel) < 6:
        raise ValueError(f"band ({lo:g}, {hi:g}) cycles/m holds {int(np.sum(sel))} PSD bins with power; the fit needs "
                         "at least 6")
    n, p = psd.n[sel], psd.psd[sel]
    x = np.log(n / N0)
    idx = np.floor(3.0 * np.log2(n / lo) + 1e-12).astype(int)
    counts = np.bincount(idx)
    u = 1.0 / counts[idx]
    if waviness is None:
        a, w, cov = _whittle(x, p, u)
    else:
        checks.positive("waviness", waviness)
        w = float(waviness)
        a = np.sum(u * p * np.exp(w * x)) / np.sum(u)
        r = p / (a * np.exp(-w * x)) - 1.0
        cov = np.diag([np.sum((u * r) ** 2) / np.sum(u) ** 2, 0.0])  # sandwich for ln a alone; w exact
    c, m, _ = third_octave(n, p, (lo, hi))
    fit = a * (c / N0) ** (-w)
    dev = np.log10(m / fit)
    lm = np.log10(m)
    r2 = 1.0 - np.sum(dev**2) / np.sum((lm - lm.mean()) ** 2) if lm.size > 1 else float("nan")
    return Iso8608Fit(float(a), float(w), iso_class(a), (lo, hi), int(n.size), int(psd.averages),
                      float(10.0 * np.sqrt(np.mean(dev**2))), float(r2), float(np.sqrt(cov[0, 0])), float(np.sqrt(cov[1, 1])),
                      waviness is None)


def time_profile(profile: MeasuredProfile, speed: float, dt: float | None = None) -> Profile:
    """The profile driven at ``speed`` m/s as a :class:`tmdopt.roads.profiles.Profile` (elevation about its mean).

    Args:
        dt: time step, s; default ``dx / speed`` (the profile's own spacing, no resampling);
            otherwise linear interpolation at ``s = speed k dt`` (exact for the piecewise-linear road).
    """
    checks.instance("profile", profile, MeasuredProfile)
    checks.positive("speed", speed, scalar=True)
    z = profile.elevation - np.mean(profile.elevation)
    if dt is None:
        return Profile(np.asarray(z), float(profile.dx / float(speed)))
    return from_distance(z, profile.dx, float(speed), float(dt))


def plot_profile_psd(path: str, psd: ProfilePSD, fit: Iso8608Fit | None = None, title: str = "") -> None:
    """Write a PNG: the measured PSD, its third-octave means, the fit and the ISO 8608 class bands (w = 2)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tmdopt.core.fileio import save_figure

    checks.instance("path", path, (str, os.PathLike), "a str or os.PathLike")
    checks.instance("psd", psd, ProfilePSD)
    checks.instance("fit", fit, (Iso8608Fit, type(None)))
    lo, hi = fit.band if fit is not None else DEFAULT_BAND
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    n = np.geomspace(min(lo, psd.n[0]), max(hi, psd.n[-1]), 200)
    keys = list(ISO8608_GD0)
    for i, k in enumerate(keys):
        low, _, up = ISO8608_GD0[k]
        low = low if low is not None else ISO8608_GD0[k][1] / 2 / 10
        up = up if up is not None else ISO8608_GD0[k][1] * 2 * 10
        ax.fill_between(n, low * (n / N0) ** -2, up * (n / N0) ** -2, color="0.9" if i % 2 else "0.97", lw=0)
        ax.text(n[-1] * 0.7, ISO8608_GD0[k][1] * (n[-1] * 0.7 / N0) ** -2, k, fontsize=8, color="0.4", va="center")
    ax.loglog(psd.n, psd.psd, color="tab:blue", lw=0.6, alpha=0.6, label=f"Welch ({psd.averages} averages)")
    c, m, _ = third_octave(psd.n, psd.psd, (lo, hi))
    ax.loglog(c, m, "o", color="tab:blue", ms=4, label="third-octave means")
    if fit is not None:
        nb = np.geomspace(lo, hi, 50)
        ax.loglog(nb, fit.gd0 * (nb / N0) ** -fit.waviness, color="tab:red", lw=1.5,
                  label=f"fit: Gd(n0) = {fit.gd0 * 1e6:.4g}e-6 m^3, w = {fit.waviness:.3f} (class {fit.road_class})")
    ax.axvspan(lo, hi, color="tab:green", alpha=0.05)
    inband = psd.psd[(psd.n >= lo) & (psd.n <= hi) & (psd.psd > 0)]
    ax.set_ylim(np.min(inband) / 30, np.max(inband) * 30)
    ax.set_xlabel("spatial frequency n (cycles/m)")
    ax.set_ylabel("Gd(n) (m^3)")
    ax.set_title(title or "road displacement PSD and ISO 8608 classes (w = 2)", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
