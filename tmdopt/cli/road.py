"""``python -m tmdopt.road FILE [--speed V] [--plot PSD.png] [--json PATH|-]``: a measured profile's
length, sampling, RMS, Welch PSD and ISO 8608 fit (Gd(n0), waviness, class, fit quality)."""

from __future__ import annotations

import argparse

from tmdopt.core import checks
from tmdopt.cli.common import add_json_option, check_distinct_outputs, check_writable, emit_json, option, run
from tmdopt.roads.measured import fit_iso8608, load_profile, plot_profile_psd, profile_psd
from tmdopt.roads.profiles import DEFAULT_BAND
from tmdopt.reports.report import SCHEMA

__all__ = ["PROG", "add_profile_options", "main", "parse_band", "parser", "profile_from_args", "profile_json",
           "profile_text"]

PROG = "python -m tmdopt.road"


def parse_band(text: str) -> tuple:
    """``"0.011:2.83"`` -> ``(0.011, 2.83)`` cycles/m."""
    try:
        lo, hi = (float(x) for x in str(text).split(":"))
    except ValueError:
        raise ValueError(f"expected LO:HI in cycles/m (e.g. 0.011:2.83), got {text!r}") from None
    return lo, hi


def add_profile_options(ap, file_option: bool = False) -> None:
    """The options of a measured profile: ``--units``, ``--band``, ``--segment`` (and ``--road-file`` when
    ``file_option``; otherwise the command takes the file as its positional argument)."""
    if file_option:
        ap.add_argument("--road-file", default=None, metavar="FILE",
                        help="measured profile (CSV / text: distance m, elevation m or mm; or OpenCRG .crg): tune on "
                        "its fitted ISO 8608 PSD and on the profile itself in the time domain")
    ap.add_argument("--units", choices=("m", "mm"), default=None, help="elevation unit (default: from the header, else m)")
    ap.add_argument("--lateral", type=float, default=0.0, metavar="V",
                    help="OpenCRG files: lateral position of the long section, m (default 0: the reference line)")
    ap.add_argument("--band", default=f"{DEFAULT_BAND[0]}:{DEFAULT_BAND[1]}", metavar="LO:HI",
                    help=f"fitted band, cycles/m (default ISO 8608's {DEFAULT_BAND[0]}:{DEFAULT_BAND[1]})")
    ap.add_argument("--segment", type=float, default=None, metavar="M",
                    help="Welch segment length, m (default 2 / band lower edge)")
    ap.add_argument("--fit-waviness", type=float, default=None, metavar="W",
                    help="fix the waviness (e.g. 2: the classic ISO classes; the tuning is then exact H2) and fit Gd(n0) "
                    "alone (default: fit both)")


def profile_from_args(path: str, args) -> dict:
    """Read, estimate and fit the profile ``path`` (every error a ValueError naming file and line)."""
    band = option("--band", parse_band, args.band)
    if args.segment is not None:
        option("--segment", checks.positive, "segment", args.segment)
    if args.fit_waviness is not None:
        option("--fit-waviness", checks.positive, "waviness", args.fit_waviness)
    option("--lateral", checks.finite, "lateral", args.lateral)
    prof = load_profile(path, args.units, args.lateral)
    psd = profile_psd(prof, band, args.segment)
    return {"profile": prof, "psd": psd, "fit": fit_iso8608(psd, band, args.fit_waviness), "band": band}


def profile_json(m: dict, speed: float | None = None) -> dict:
    """The profile, its PSD summary and its fit as JSON-able data."""
    prof, psd, fit = m["profile"], m["psd"], m["fit"]
    out = {
        "file": prof.source, "length_m": prof.length, "samples": prof.n_samples, "dx_m": prof.dx,
        "resampled": prof.resampled, "file_spacing_m": {"min": prof.raw_spacing[0], "median": prof.raw_spacing[1],
                                                         "max": prof.raw_spacing[2]},
        "units": prof.units, "rms_m": prof.rms,
        "psd": {"method": "Welch on the slope, pre-whitened, Hann, 50 % overlap, one-sided, cycles/m",
                "averages": psd.averages, "segment_m": psd.segment, "resolution_cycles_per_m": 1.0 / psd.segment},
        "fit": {"gd0_m3": fit.gd0, "waviness": fit.waviness, "class": fit.road_class, "band_cycles_per_m": list(fit.band),
                "bins": fit.bins, "error_db": fit.error_db, "r2": fit.r2, "se_log_gd0": fit.se_log_gd0,
                "se_waviness": fit.se_waviness, "waviness_fitted": fit.waviness_fitted, "method": "Whittle (Gamma) likelihood, third-octave-equal weights"},
    }
    if speed is not None:
        out["speed"] = {"speed_m_s": speed, "duration_s": prof.length / speed, "dt_s": prof.dx / speed,
                        "band_hz": [fit.band[0] * speed, fit.band[1] * speed]}
    return out


def profile_text(m: dict, speed: float | None = None) -> str:
    """Human-readable summary of :func:`profile_from_args`'s result."""
    prof, psd, fit = m["profile"], m["psd"], m["fit"]
    sp = prof.raw_spacing
    lines = [
        f"profile {prof.source}: {prof.n_samples} samples over {prof.length:.6g} m, dx = {prof.dx:.6g} m"
        + (f" (resampled by linear interpolation: the file's spacing ranged {sp[0]:.4g}-{sp[2]:.4g} m)" if prof.resampled else ""),
        f"elevation in {prof.units}; RMS about the best-fit line {prof.rms * 1e3:.4g} mm",
        f"PSD: Welch on the slope (pre-whitened), {psd.averages} averages of {psd.segment:.4g} m segments "
        f"(resolution {1.0 / psd.segment:.4g} cycles/m)",
        f"ISO 8608 fit over {fit.band[0]:g}-{fit.band[1]:g} cycles/m ({fit.bins} bins): Gd(n0) = {fit.gd0 * 1e6:.4g}e-6 m^3 "
        f"(+-{100 * fit.se_log_gd0:.2g} %), w = {fit.waviness:.3f} "
        + (f"(+-{fit.se_waviness:.2g})" if fit.waviness_fitted else "(fixed)") + f"; class {fit.road_class}",
        f"fit quality: third-octave levels within {fit.error_db:.2f} dB RMS of the fit, R^2 = {fit.r2:.4f}",
    ]
    if speed is not None:
        lines.append(f"at {speed:g} m/s: {prof.length / speed:.4g} s, dt = {prof.dx / speed:.4g} s, "
                     f"band {fit.band[0] * speed:.3g}-{fit.band[1] * speed:.3g} Hz")
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    """The command's argument parser."""
    ap = argparse.ArgumentParser(prog=PROG, description="Read a measured road profile, estimate its displacement PSD "
                                 "(Welch) and fit ISO 8608 (Gd(n0), waviness, class).")
    ap.add_argument("file", help="profile: CSV / text (distance m, elevation m or mm) or OpenCRG .crg")
    ap.add_argument("--speed", type=float, default=None, help="vehicle speed, m/s: also print duration and band in Hz")
    add_profile_options(ap)
    ap.add_argument("--plot", default=None, metavar="PATH", help="write a PNG: measured PSD, fit, ISO class bands")
    add_json_option(ap)
    return ap


def main(argv=None) -> int:
    """CLI entry point; returns the exit code (2 with one line on a user error)."""
    return run(PROG, parser(), _body, argv)


def _body(args) -> int:
    if args.speed is not None:
        option("--speed", checks.positive, "speed", args.speed)
    check_writable("--json", args.json)
    if args.plot is not None:
        check_writable("--plot", args.plot)
    check_distinct_outputs([("--json", args.json), ("--plot", args.plot)], [("FILE", args.file)])
    m = profile_from_args(args.file, args)
    out = {"schema": SCHEMA, **profile_json(m, args.speed)}
    emit_json(args.json, out, profile_text(m, args.speed))
    if args.plot:
        plot_profile_psd(args.plot, m["psd"], m["fit"], title=f"{args.file}")
    return 0
