"""Are the identification's intervals honest? A coverage study (``python -m tmdopt.reproduce --identification``):
many synthetic logs of a known car, each identified, and how often each true value lies in its 95 % interval.

The logs are the shipped example's kind (:func:`tmdopt.identification.example.example_channels`: the paper's
quarter car on a class B road, sampled exactly, two accelerometers with sensor noise), each with its own seed; the
identification starts 20-30 % off and frees K_s, C_b, K_t, M_w, the road's level and waviness and both noises.
All logs are fitted in one batch (:func:`tmdopt.identification.spectral.identify_many`: one vmapped evaluation per
scoring iteration). The same study is made with the road measured (:func:`tmdopt.identification.example.example_drive`,
fitted by :func:`tmdopt.identification.measured_road.identify_many_with_road`, again in one batch). With honest
intervals each coverage is a binomial share around 0.95 and each parameter's
z-score ``(estimate − true) / se`` has standard deviation 1. A fit whose parameter has no finite error (a flat
direction) gives no interval: it is counted apart, not as one that holds the truth.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from tmdopt.core.fileio import json_text, write_text
from tmdopt.identification import drive_log, identify_many
from tmdopt.identification.example import EXAMPLE, example_channels, example_drive
from tmdopt.identification.measured_road import identify_many_with_road
from tmdopt.models.families import QUARTER_CAR
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.roads.psd import N0

__all__ = ["COVERAGE", "compute_coverage", "coverage_markdown", "write_coverage_report"]

COVERAGE = {"logs": 50, "road_logs": 100, "duration": 180.0, "fs": 200.0, "band": (0.5, 25.0), "resolution": 0.05,
            "seed": 100}
"""The study's defaults: logs (output only; with the road measured, a cheaper fit: ``road_logs``), their length (s)
and rate (Hz), the fitted band (Hz), resolution (Hz), first seed."""

FREE = ("ks", "cb", "kt", "mw")


def compute_coverage(logs: int | None = None, duration: float | None = None) -> dict:
    """The study (see the module doc); ``logs`` (both routes) and ``duration`` override :data:`COVERAGE`'s (a quick
    run)."""
    c = dict(COVERAGE, **{k: v for k, v in (("logs", logs), ("road_logs", logs), ("duration", duration))
                          if v is not None})
    car = QuarterCar.paper()
    true = {**{k: float(getattr(car, k)) for k in FREE}, "gd0": EXAMPLE["gd0"], "waviness": 2.0,
            **{f"noise_{k}": v for k, v in EXAMPLE["noise"].items()}}
    start = car._replace(ks=car.ks * 1.3, cb=car.cb * 0.7, kt=car.kt * 1.2, mw=car.mw * 0.8)
    kw = dict(band=c["band"], resolution=c["resolution"])
    out = {"config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in c.items()}}

    def study(n, make, fit):
        t0 = time.perf_counter()
        dlogs = [drive_log(ch, fs=c["fs"], speed=EXAMPLE["speed"], sensors=QUARTER_CAR.sensors, road=road)
                 for ch, road in map(make, range(n))]
        made = time.perf_counter() - t0
        t0 = time.perf_counter()
        fits = fit(dlogs, start, FREE, **kw)
        return {"logs": n, "parameters": _rows(fits, true), "converged": float(np.mean([r.converged for r in fits])),
                "binomial_sd": math.sqrt(0.95 * 0.05 / n),
                "seconds": {"logs": made, "identification": time.perf_counter() - t0}}

    out.update(study(c["logs"], lambda i: (example_channels(c["duration"], c["fs"], seed=c["seed"] + i), None),
                     identify_many))
    # the road velocity's white intensity between samples (a parameter of the measured-road route only)
    true["road_q"] = 2.0 * math.pi ** 2 * EXAMPLE["gd0"] * N0 ** 2 * EXAMPLE["speed"]
    out["measured_road"] = study(c["road_logs"], lambda i: example_drive(c["duration"], c["fs"], seed=c["seed"] + i),
                                 identify_many_with_road)
    return out


def _rows(fits, true) -> dict:
    rows = {}
    for name, v in ((k, v) for k, v in true.items() if k in fits[0].names):
        inside, z, ident, flat, claimed = [], [], [], 0, []
        for r in fits:
            ident.append(r.identifiable[name])
            if not math.isfinite(r.se[name]):  # no interval: counted apart, not as covering the truth
                flat += 1
                continue
            lo, hi = r.interval[name]
            inside.append(lo <= v <= hi)
            if r.identifiable[name]:
                claimed.append(lo <= v <= hi)
            est = r.estimate[name]
            z.append(((math.log(est) - math.log(v)) if name != "waviness" else (est - v)) / r.se[name])
        z = np.asarray(z)
        rows[name] = {"true": v, "coverage": float(np.mean(inside)) if inside else math.nan,
                      "z_sd": float(np.std(z)) if z.size else math.nan, "z_mean": float(np.mean(z)) if z.size else math.nan,
                      "identifiable": float(np.mean(ident)), "no_interval": flat,
                      "coverage_where_identifiable": float(np.mean(claimed)) if claimed else math.nan,
                      "identifiable_fits": len(claimed)}
    return rows


def coverage_markdown(d: dict) -> str:
    """The study as Markdown."""
    c, n = d["config"], d["logs"]
    L = ["# Are the identification's intervals honest?", "",
         "Generated by `python -m tmdopt.reproduce --identification` (`tmdopt/reproduce/identification.py`).", "",
         f"{n} synthetic logs of the paper's quarter car on an ISO 8608 class B road at 20 m/s, {c['duration']:g} s at "
         f"{c['fs']:g} Hz each (body and wheel accelerometers with white noise; sampled exactly, a seed each), "
         f"identified output-only over {c['band'][0]:g}-{c['band'][1]:g} Hz from a start 20-30 % off, all in one "
         f"batch ({d['seconds']['identification']:.0f} s on this machine; {100 * d['converged']:.0f} % converged).", "",
         "With honest 95 % intervals each coverage is a binomial share around 0.95 and the z-scores "
         "(estimate − true) / se have mean 0 and standard deviation 1. A coverage below the band, or a z sd well "
         "above 1, means intervals too narrow to trust.", "", *_table(d), ""]
    wheel = d["parameters"].get("noise_wheel_acc", {})
    if wheel.get("coverage", 1.0) < _band(d)[0]:
        L += ["Output only, the wheel's sensor noise lies far below a white-like floor of aliased road in the sampled "
              "wheel acceleration, from which it differs only in shape: the likelihood hardly depends on it, the "
              "estimate of a variance that small runs high and the interval from the curvature is not to be trusted. "
              "The fit's identifiable flag says so: it is raised for it in "
              f"{100 * wheel['identifiable']:.0f} % of the fits (\"coverage there\" counts those). With the road "
              "measured (below) the noise is seen directly.", ""]
    if "measured_road" in d:
        r = d["measured_road"]
        L += ["## With the road measured", "",
              f"The same car, road, sensors and start, {r['logs']} drives of the same length with the road's height "
              "under the wheel logged at each sample, identified by the exact likelihood of the steady-state Kalman "
              "predictor (`identify_many_with_road`: the road between samples as process noise of intensity `road_q`; "
              f"the road's level and waviness from the profile itself), all in one batch "
              f"({r['seconds']['identification']:.0f} s; {100 * r['converged']:.0f} % converged).", "", *_table(r), ""]
    return "\n".join(L)


def _band(d) -> tuple:
    """The two-standard-deviation binomial band of a study's coverages."""
    return 0.95 - 2 * d["binomial_sd"], min(1.0, 0.95 + 2 * d["binomial_sd"])


def _table(d) -> list:
    lo, hi = _band(d)
    out = [f"Band for {d['logs']} logs: {lo:.2f} to {hi:.2f} (0.95 give or take {d['binomial_sd']:.3f}).", "",
           "| parameter | true | coverage of the 95 % interval | z mean | z sd | reported identifiable | coverage there "
           "| no interval |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    outside, claimed = [], []
    for name, r in d["parameters"].items():
        r = {k: (math.nan if v is None else v) for k, v in r.items()}  # JSON writes NaN as null
        there = r["coverage_where_identifiable"]
        out.append(f"| {name} | {r['true']:.4g} | {r['coverage']:.2f} | {r['z_mean']:+.2f} | {r['z_sd']:.2f} | "
                   f"{100 * r['identifiable']:.0f} % | " + (f"{there:.2f} of {r['identifiable_fits']}" if there == there
                                                            else "–") + f" | {r['no_interval']} |")
        if not lo <= r["coverage"] or not r["coverage"] == r["coverage"]:
            outside.append(f"{name} ({r['coverage']:.2f})")
            if there == there and r["identifiable_fits"] < d["logs"]:
                claimed.append(f"{name}: {there:.2f} of the {r['identifiable_fits']} fits that report it identifiable")
    out += ["", "Every coverage is within the band." if not outside else
            f"Below the band: {', '.join(outside)}; the others are within it."
            + (f" Where the fit claims it ({'; '.join(claimed)})." if claimed else "")]
    return out


def write_coverage_report(out: str, d: dict) -> list:
    """Write ``IDENTIFICATION.md`` and ``identification_coverage.json`` into ``out``; returns the file names."""
    os.makedirs(out, exist_ok=True)
    write_text(os.path.join(out, "IDENTIFICATION.md"), coverage_markdown(d))
    write_text(os.path.join(out, "identification_coverage.json"), json_text(d) + "\n")
    return ["IDENTIFICATION.md", "identification_coverage.json"]
