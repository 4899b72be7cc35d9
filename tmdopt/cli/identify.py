"""``tmdopt identify LOG --car START --free ks,cb,kt,mw [--speed V] [--json PATH|-] [--out FITTED.toml]
[--plot SPECTRA.png]``: the vehicle and the road from a test-drive log, with 95 % intervals: output only, or with
the measured road where the log has a ``road`` column (:func:`tmdopt.identification.identify_with_road`).

Prints a table (parameter, start, estimate, interval, identifiable?), the road's ISO 8608 fit and class, and a
goodness-of-fit line; ``--out`` writes the identified vehicle as a vehicle file carrying its intervals
(``[identified]``: :func:`tmdopt.identification.parameter_samples` reads it back for a robust tuning).
"""

from __future__ import annotations

import argparse
import math
import os

from tmdopt.cli.common import (add_json_option, add_vehicle_options, check_distinct_outputs, check_writable, emit_json,
                               option, run_with_vehicle, vehicle_input)
from tmdopt.cli.road import parse_band
from tmdopt.core import checks
from tmdopt.core.progress import steps
from tmdopt.files.vehicles import field_unit, vehicle_car
from tmdopt.files.write import vehicle_file_text, write_vehicle_file
from tmdopt.identification import identify, identify_with_road, load_log
from tmdopt.identification.uncertainty import identified_section
from tmdopt.models.families import FAMILIES
from tmdopt.reports.report import SCHEMA

__all__ = ["GOF_LIMIT", "PROG", "identification_json", "identification_text", "main", "parser"]

PROG = "tmdopt identify"

GOF_LIMIT = 4.0
"""A goodness-of-fit z-score beyond this in any band says the model misses something there."""


def parser() -> argparse.ArgumentParser:
    """The command's argument parser."""
    ap = argparse.ArgumentParser(prog=PROG, description="Identify a vehicle's parameters and the road (ISO 8608 level "
                                 "and waviness) from a test-drive log of measured accelerations, with 95 %% intervals: "
                                 "output only, or with the measured road where the log has a road column (then the "
                                 "sensors' noise too).")
    ap.add_argument("log", help="the log: CSV with a header of 'name [unit]' columns (time [s], body_acc [m/s^2], "
                    "wheel_acc [g], sws [mm], speed [km/h], road [mm]) or .npz in SI (see tmdopt.identification.log)")
    add_vehicle_options(ap, ("--vehicle",))
    ap.add_argument("--model", default="quarter_car", choices=[n for n, f in FAMILIES.items() if f.sensors],
                    help="the vehicle family the log is fitted with (default quarter_car)")
    ap.add_argument("--free", default="ks,cb,kt,mw", metavar="NAMES",
                    help="the car's fields to identify (default ks,cb,kt,mw); the others are held at the vehicle's")
    # own dests: a vehicle file's [road] speed and waviness are not the log's (run_with_vehicle's defaults skip them)
    ap.add_argument("--speed", dest="log_speed", type=float, default=None,
                    help="the speed, m/s, where the log has no speed column")
    ap.add_argument("--fs", type=float, default=None, help="the sample rate, Hz, where the log has no time column")
    ap.add_argument("--band", default="0.5:30", metavar="LO:HI", help="fitted band, Hz (default 0.5:30)")
    ap.add_argument("--resolution", type=float, default=0.01, metavar="HZ",
                    help="width of the averaged periodogram's bands, Hz (default 0.01: narrower than a resonance)")
    ap.add_argument("--waviness", dest="hold_waviness", type=float, default=None, metavar="W",
                    help="hold the road's waviness (default: fit it)")
    ap.add_argument("--output-only", action="store_true",
                    help="ignore the log's road column: identify from the outputs alone")
    ap.add_argument("--settle", type=float, default=None, metavar="S",
                    help="with a measured road: seconds left out at the start (default: 8 time constants of the "
                    "starting car's slowest mode)")
    ap.add_argument("--out", default=None, metavar="FITTED.toml",
                    help="write the identified vehicle: its car with the estimates, the fitted road and [identified]")
    ap.add_argument("--plot", default=None, metavar="PATH", help="write a PNG: measured vs model spectra per channel")
    add_json_option(ap)
    return ap


def main(argv=None) -> int:
    """CLI entry point; returns the exit code (2 with one line on a user error)."""
    return run_with_vehicle(PROG, parser(), _body, argv)


def _body(args) -> int:
    fam = FAMILIES[args.model]
    car = vehicle_car(args.vehicle, fam.car_type)
    if car is None:
        raise ValueError(f"--car: {args.vehicle.source} has no [{fam.name}] section for --model {fam.name}")
    band = option("--band", _hz_band, args.band)
    free = tuple(p.strip() for p in args.free.split(",") if p.strip())
    if not free:
        raise ValueError(f"--free: name at least one field to identify, got {args.free!r}")
    for p in free:
        if p not in car._fields or not float(getattr(car, p)) > 0:
            what = "is not a field" if p not in car._fields else "is not a positive field (it is 0 here)"
            raise ValueError(f"--free: {p!r} {what} of the {fam.name} ({', '.join(car._fields)})")
    if len(set(free)) != len(free):
        raise ValueError(f"--free names a field twice: {args.free!r}")
    for opt, v in (("--speed", args.log_speed), ("--fs", args.fs), ("--waviness", args.hold_waviness)):
        if v is not None:
            option(opt, checks.positive, opt[2:], v, scalar=True)
    option("--resolution", checks.positive, "resolution", args.resolution, scalar=True)
    if args.settle is not None:
        option("--settle", checks.nonnegative, "settle", args.settle, scalar=True)
    outs = [("--json", args.json), ("--out", args.out), ("--plot", args.plot)]
    for opt, path in outs:
        if path is not None and not (opt == "--json" and path == "-"):
            check_writable(opt, path)
    if args.out is not None and not str(args.out).lower().endswith(".toml"):
        raise ValueError(f"--out: a vehicle file ends in .toml, got {args.out!r}")
    check_distinct_outputs(outs, [("LOG", args.log)] + vehicle_input(args))
    with steps(2, "identify") as step:
        step("reading the log")
        log = load_log(args.log, sensors=fam.sensors, fs=args.fs, speed=args.log_speed, band_low=band[0])
        if not band[1] < log.fs / 2:
            raise ValueError(f"--band: the upper edge {band[1]:g} Hz must be below the log's Nyquist frequency "
                             f"{log.fs / 2:g} Hz")
        if args.settle is not None and (log.road is None or args.output_only):
            raise ValueError("--settle: only for a fit with the measured road (" + ("--output-only is given)"
                             if args.output_only else "the log has no road column)"))
        if log.road is not None and not args.output_only:
            step("fitting with the measured road")
            r = identify_with_road(log, car, free, settle=args.settle, band=band, resolution=args.resolution,
                                   waviness=args.hold_waviness)
        else:
            step("fitting (output only)")
            r = identify(log, car, free, band=band, resolution=args.resolution, waviness=args.hold_waviness)
    emit_json(args.json, {"schema": SCHEMA, **identification_json(r, log, band, args)}, identification_text(r, log, band))
    if args.out is not None:
        comments = {n: f"95 % interval {r.interval[n][0]:.5g} to {r.interval[n][1]:.5g}"
                    + ("" if r.identifiable[n] else " (NOT identifiable)") for n in free}
        text = vehicle_file_text(f"{args.vehicle.name}_identified", r.car, road=r.road,
                                 description=f"{args.vehicle.name} identified from {os.path.basename(args.log)}",
                                 identified=identified_section(r, args.log), comments=comments)
        write_vehicle_file(args.out, text)
    if args.plot is not None:
        from tmdopt.identification.plots import plot_fit

        plot_fit(args.plot, r, title=f"{os.path.basename(args.log)}: measured vs identified model")
    return 0


def _hz_band(text: str) -> tuple:
    lo, hi = parse_band(text)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise ValueError(f"expected LO:HI Hz with 0 < LO < HI, got {text!r}")
    return lo, hi


def _unit(name: str) -> str:
    if name == "gd0":
        return "m^3"
    if name == "waviness":
        return ""
    if name == "road_q":
        return "m^2/s"
    if name.startswith("noise_"):
        return "m" if name == "noise_sws" else "m/s^2"
    return field_unit(name)


def _worst_gof(r) -> tuple:
    """(|z|, channel, f_lo, f_hi) of the band and channel fitted worst."""
    return max(((abs(z), c, lo, hi) for lo, hi, zs in r.gof for c, z in zs.items()), default=(0.0, "", 0.0, 0.0))


def identification_text(r, log, band) -> str:
    """The table of :func:`tmdopt.identification.identify`'s result, the road and the goodness of fit."""
    lines = [f"log {log.source}: {log.duration:.4g} s at {log.fs:g} Hz, {log.speed:g} m/s; channels "
             f"{', '.join(r.channels)}",
             (f"fitted with the measured road (road and goodness of fit {band[0]:g}-{band[1]:g} Hz): "
              if r.method == "measured road" else
              f"fitted output only, {band[0]:g}-{band[1]:g} Hz ({len(r.freqs)} bands of {r.bins} bins): ")
             + f"{r.iterations} scoring iterations, " + ("converged" if r.converged else "NOT converged"),
             "", f"{'parameter':<20}{'start':>12}{'estimate':>12}{'95 % interval':>27}  identifiable"]
    for n in r.names:
        u = _unit(n)
        label = f"{n} ({u})" if u else n
        start = f"{r.start[n]:12.5g}" if n in r.start else f"{'':>12}"
        lo, hi = r.interval[n]
        interval = f"{lo:.5g} to {hi:.5g}" if math.isfinite(r.se[n]) else "none (flat)"
        lines.append(f"{label:<20}{start}{r.estimate[n]:12.5g}{interval:>27}  {'yes' if r.identifiable[n] else 'NO'}")
    road = r.road
    lo, hi = r.interval["gd0"]
    lines += ["", f"road: Gd(n0) = {road.gd0 * 1e6:.4g}e-6 m^3 ({lo * 1e6:.4g} to {hi * 1e6:.4g}e-6), waviness "
              f"{road.waviness:.3f}" + (f" ({r.interval['waviness'][0]:.3f} to {r.interval['waviness'][1]:.3f})"
                                        if "waviness" in r.interval else " (held)") + f"; ISO 8608 class {r.road_class}"]
    z, c, flo, fhi = _worst_gof(r)
    verdict = ("the model fits the log in every band" if z <= GOF_LIMIT else
               f"the model misses something at {flo:.3g}-{fhi:.3g} Hz in {c}: another family, a device, a nonlinearity?")
    lines.append(f"goodness of fit: largest |z| {z:.2f} over {len(r.gof)} bands x {len(r.channels)} channels "
                 f"(limit {GOF_LIMIT:g}): {verdict}")
    if not all(r.identifiable[n] for n in r.names if n in r.car._fields):
        lines.append("NOT identifiable: the log cannot pin these down; hold them at known values (leave them out of "
                     "--free) or log more (longer, more channels)")
    return "\n".join(lines)


_METHODS = {
    "output-only": "Whittle likelihood of the averaged periodogram matrices, exact sampled spectrum, damped Fisher "
                   "scoring; intervals from the inverse Fisher information",
    "measured road": "exact likelihood of the steady-state Kalman predictor on the measured road (the road between "
                     "samples as process noise), damped Fisher scoring; the road's level and waviness by Whittle "
                     "likelihood of the profile's differences; intervals from the inverse Fisher information"}


def identification_json(r, log, band, args=None) -> dict:
    """The identification as JSON-able data (``parameters``: one entry per fitted name)."""
    z, c, flo, fhi = _worst_gof(r)
    return {
        "log": {"file": log.source, "fs_hz": log.fs, "duration_s": log.duration, "speed_m_s": log.speed,
                "channels": list(r.channels)},
        "fit": {"band_hz": list(band), "bands": len(r.freqs), "bins_per_band": r.bins, "converged": r.converged,
                "iterations": r.iterations, "nll": r.nll, "route": r.method, "method": _METHODS[r.method]},
        "parameters": [{"name": n, "unit": _unit(n), "start": r.start.get(n), "estimate": r.estimate[n],
                        "interval95": list(r.interval[n]), "se": r.se[n],
                        "se_of": "value" if n == "waviness" else "log(value)", "identifiable": r.identifiable[n]}
                       for n in r.names],
        "correlation": {"names": list(r.names), "matrix": [[float(x) for x in row] for row in r.correlation]},
        "road": {"gd0_m3": r.road.gd0, "waviness": r.road.waviness, "class": r.road_class, "speed_m_s": r.road.speed},
        "gof": {"limit": GOF_LIMIT, "largest_abs_z": z, "worst": {"channel": c, "band_hz": [flo, fhi]},
                "bands": [{"band_hz": [lo, hi], "z": zs} for lo, hi, zs in r.gof]},
        "car": {k: float(v) for k, v in r.car._asdict().items()},
        "model": type(r.car).__name__,
        "out": None if args is None else args.out,
    }
