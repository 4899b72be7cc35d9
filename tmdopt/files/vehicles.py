"""Vehicle files: a quarter car (and optionally its TMD, road and study) in TOML or JSON, SI units.

A vehicle file holds one study::

    name = "my_bus"                 # optional
    description = "..."             # optional

    [car]                           # required: the quarter car, SI
    mb = 3000.0                     # sprung (body) mass, kg            > 0
    mw = 400.0                      # unsprung (wheel) mass, kg         > 0
    ks = 150000.0                   # suspension stiffness, N/m         > 0
    cb = 9000.0                     # suspension damping, N*s/m         > 0
    kt = 1200000.0                  # tire stiffness, N/m               > 0
    ct = 500.0                      # tire damping, N*s/m (optional, 0) >= 0

    [tmd]                           # optional
    mu = 0.1                        # mass ratio m_TMD / mb, or
    # m = 300.0                     # the TMD mass, kg (not both)
    k = 20000.0                     # optional: fixed stiffness when not tuned, N/m
    c = 800.0                       # optional: fixed damping when not tuned, N*s/m

    [road]                          # optional
    class = "C"                     # ISO 8608 class A-H (geometric-mean Gd(n0)), or
    # gd0 = 300e-6                  # Gd(n0), m^3 (not both)
    waviness = 2.0                  # w (optional, 2)
    speed = 20.0                    # m/s

    [half_car]                      # optional: a half car for --model half_car (tmdopt.HalfCar's fields:
    # mb, iy, a, b, ks_front, ks_rear, cb_front, cb_rear, mw_front, mw_rear, kt_front, kt_rear,
    # ct_front, ct_rear (optional, 0), x_seat (optional, m from the CG, + forward)); a file with only
    # [half_car] gets its front axle's quarter car as [car]

    [full_car]                      # optional: a full car for --model full_car (tmdopt.FullCar's fields:
    # mb, iy, ix, a, b, track_front, track_rear, ks_front, ks_rear, cb_front, cb_rear, mw_front, mw_rear,
    # kt_front, kt_rear; optional: ct_front, ct_rear, arb_front, arb_rear (0), x_seat, y_seat (m, + forward,
    # + left), coherence_nc (cycles/m)); a file with only [full_car] gets its front-left corner's quarter car

    [identified]                    # optional, written by `tmdopt identify --out`: what a log pinned down
    log = "drive.csv"               # the log the values were identified from
    section = "car"                 # the car section they belong to (car, half_car or full_car)
    parameters = ["ks", "cb"]       # the identified fields (their values: the section's)
    se_log = [0.012, 0.034]         # standard errors of log(value) (inf: a flat direction, no interval)
    correlation = [[1.0, 0.2], [0.2, 1.0]]   # of log(value) (nan where not identifiable)
    identifiable = [true, true]

    [study]                         # optional: the tuning study (python -m tmdopt.optimize's options)
    tune = ["k_tmd", "c_tmd"]       # or "k_tmd,c_tmd"
    objective = "acc"               # or {acc = 1.0, sws = 0.5}
    constraints = ["sws<=passive", "dtl<=passive"]   # [] for none
    bounds = {k_tmd = [100.0, 1e6]}
    starts = 64
    seed = 0
    baselines = "rigid"

Every key is checked: an unknown or missing key, a wrong type or a non-physical value raises one
``ValueError`` that names the file, the line (where it can be found) and the key, e.g.
``bus.toml:7: car.ks: must be finite and > 0, got -1.0``.

Named vehicles ship with the package (:func:`vehicle_names`): ``paper_car`` (the paper's Table 1),
``golden_car`` (ASTM E1926's Golden Car, whose ratios are per unit sprung mass, scaled to
m_s = 250 kg), ``heavy_truck`` (an illustrative truck axle end with tire damping) and ``sedan`` (an
illustrative full car, ``--model full_car``).
:func:`load_vehicle` takes a name or a path and a list of ``"section.key=value"`` overrides
(the CLIs' ``--set``).
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
from importlib import resources
from typing import Mapping, NamedTuple

from tmdopt.models.full_car import FullCar
from tmdopt.models.half_car import HalfCar
from tmdopt.tuning.starts import MAX_STARTS
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.models.families import QUARTER_CAR_VARIABLES
from tmdopt.tuning.spec import Constraint, canonical_tune, parse_objective
from tmdopt.roads.psd import ISO8608_GD0

__all__ = ["car_text", "field_unit", "vehicle_car", "Identified", "SCHEMA_KEYS", "Vehicle", "apply_overrides", "load_vehicle", "parse_vehicle", "vehicle_json",
           "vehicle_names", "vehicle_text"]

SCHEMA_KEYS = {
    "": ("name", "description", "car", "half_car", "full_car", "tmd", "road", "study", "identified"),
    "car": ("mb", "mw", "ks", "cb", "kt", "ct"),
    "tmd": ("mu", "m", "k", "c"),
    "road": ("class", "gd0", "waviness", "speed"),
    "study": ("tune", "objective", "constraints", "bounds", "starts", "seed", "baselines"),
    "half_car": tuple(HalfCar._fields),
    "full_car": tuple(FullCar._fields),
    "identified": ("log", "section", "parameters", "se_log", "correlation", "identifiable"),
}
"""The keys a vehicle file may hold, per section (``""``: the top level)."""

_REQUIRED_CAR = ("mb", "mw", "ks", "cb", "kt")
_POSITIVE = {"car": ("mb", "mw", "ks", "cb", "kt"), "tmd": ("mu", "m", "k", "c"), "road": ("gd0", "waviness", "speed")}


class Identified(NamedTuple):
    """A vehicle file's ``[identified]`` section: the uncertainty of the values a log gave.

    Attributes:
        log: the log's file. section: the car section the values are in (``car``, ``half_car``, ``full_car``).
        parameters: the identified fields. se_log: (k,) standard errors of their logarithms (inf: not identifiable).
        correlation: (k, k) correlations of the logarithms (nan in the rows of one not identifiable).
        identifiable: (k,) whether each was pinned down (``tmdopt.identification``'s rule).
    """

    log: str
    section: str
    parameters: tuple
    se_log: tuple
    correlation: tuple
    identifiable: tuple


class Vehicle(NamedTuple):
    """A resolved vehicle file.

    Attributes:
        name: the vehicle's name (file ``name``, else the file's stem).
        car: the :class:`~tmdopt.models.quarter_car.QuarterCar` (SI).
        tmd: ``{"mu", "k", "c"}`` (each optional; a file's ``m`` is turned into ``mu = m / mb``).
        road: ``{"class" | "gd0", "waviness", "speed"}`` (each optional).
        study: the ``[study]`` options, checked (``tune`` a tuple, ``constraints`` a list of
            strings, ``bounds`` ``{name: (lo, hi)}``, ``objective`` a string or mapping).
        source: the path, or ``"package:NAME"`` for a named vehicle.
        description: free text.
        overrides: the ``"section.key=value"`` overrides applied, in order.
        half_car: the ``[half_car]`` section as a :class:`~tmdopt.models.half_car.HalfCar` (``--model half_car``),
            or None. A file with only ``[half_car]`` gets, as ``car``, the quarter car of its front axle.
        full_car: the ``[full_car]`` section as a :class:`~tmdopt.models.full_car.FullCar` (``--model full_car``),
            or None. A file with only ``[full_car]`` gets, as ``car``, the quarter car of its front-left corner.
        identified: the ``[identified]`` section (:class:`Identified`), or None.
    """

    name: str
    car: QuarterCar
    tmd: dict
    road: dict
    study: dict
    source: str
    description: str = ""
    overrides: tuple = ()
    half_car: HalfCar | None = None
    full_car: FullCar | None = None
    identified: Identified | None = None


def vehicle_names() -> tuple:
    """Names of the vehicles shipped with tmdopt (``--car NAME``), sorted."""
    folder = resources.files("tmdopt") / "data" / "vehicles"
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


def _read_source(name_or_path: str) -> tuple:
    """``(text, source label, format)`` of a named vehicle or a file."""
    s = str(name_or_path)
    if s in vehicle_names():
        text = (resources.files("tmdopt") / "data" / "vehicles" / f"{s}.toml").read_text(encoding="utf-8")
        return text, f"package:{s}", "toml"
    if not os.path.exists(s):
        raise ValueError(f"{s}: no such vehicle file, and not a named vehicle ({', '.join(vehicle_names())})")
    if os.path.isdir(s):
        raise ValueError(f"{s}: is a folder, not a vehicle file")
    ext = os.path.splitext(s)[1].lower()
    if ext not in (".toml", ".json"):
        raise ValueError(f"{s}: vehicle files must end in .toml or .json, got {ext or 'no extension'!r}")
    try:
        with open(s, encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{s}: cannot read: {e}") from None
    return text, s, ext[1:]


def _line_of(text: str, section: str, key: str | None) -> int | None:
    """1-based line of ``key`` in ``section`` of a TOML or JSON text (None if not found)."""
    lines = text.splitlines()
    start = 0
    if section:
        pat = re.compile(rf"^\s*(\[\s*{re.escape(section)}\s*\]|\"{re.escape(section)}\"\s*:)")
        hits = [i for i, ln in enumerate(lines) if pat.search(ln)]
        if not hits:
            return None
        start = hits[0]
        if key is None:
            return start + 1
    if key is None:
        return None
    if not section:  # a top-level key may be a table
        hits = [i for i, ln in enumerate(lines) if re.match(rf"^\s*\[\s*{re.escape(key)}\s*\]", ln)]
        if hits:
            return hits[0] + 1
    pat = re.compile(rf"^\s*(\"?{re.escape(key)}\"?\s*[=:])|[{{,]\s*\"?{re.escape(key)}\"?\s*[=:]")
    for i in range(start, len(lines)):
        if (i > start or not section) and re.match(r"^\s*\[\s*[A-Za-z_]", lines[i]):
            break  # the next TOML table
        if pat.search(lines[i]):
            return i + 1
    return None


class _Checker:
    """Raises ValueError ``SOURCE[:LINE]: section.key: problem``."""

    def __init__(self, source: str, text: str):
        self.source, self.text = source, text

    def fail(self, section: str, key: str | None, problem: str, shown: str | None = None):
        line = _line_of(self.text, section, key)
        where = f"{self.source}:{line}" if line else self.source
        what = shown or ".".join(p for p in (section, key) if p)
        raise ValueError(f"{where}: {what + ': ' if what else ''}{problem}")

    def number(self, section, key, value, positive=True, shown=None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(section, key, f"must be a number, got {type(value).__name__} {value!r}", shown)
        v = float(value)
        if not math.isfinite(v) or (v <= 0 if positive else v < 0):
            self.fail(section, key, f"must be finite and {'>' if positive else '>='} 0, got {value!r}", shown)
        return v

    def integer(self, section, key, value, lo: int, hi: int | None = None, limit: str = "") -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            self.fail(section, key, f"must be an integer >= {lo}, got {value!r}")
        if hi is not None and value > hi:
            self.fail(section, key, f"must be at most {hi} ({limit}), got {value!r}")
        return int(value)

    def keys(self, section: str, table, required=()) -> None:
        if not isinstance(table, Mapping):
            self.fail("", section, f"must be a table, got {type(table).__name__}")
        for k in table:
            if k not in SCHEMA_KEYS[section]:
                self.fail(section, k, f"unknown key (allowed: {', '.join(SCHEMA_KEYS[section])})")
        for k in required:
            if k not in table:
                self.fail(section, None, f"missing key {section + '.' if section else ''}{k}")


_OPTIONAL = ("ct_front", "ct_rear", "arb_front", "arb_rear", "x_seat", "y_seat", "coherence_nc")
_SIGNED = {"x_seat": "m from the CG, + forward", "y_seat": "m from the CG, + left"}


def _section_car(ck: _Checker, d, section: str, car_type: type):
    """The ``[section]`` of a multi-axle family as its ``car_type`` (optional keys :data:`_OPTIONAL`; signed
    positions; dampers and anti-roll bars >= 0; everything else > 0), or None without the section."""
    if section not in d:
        return None
    ck.keys(section, d[section], tuple(k for k in car_type._fields if k not in _OPTIONAL))
    vals = {}
    for k, v in d[section].items():
        if k in _SIGNED:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                ck.fail(section, k, f"must be a finite number ({_SIGNED[k]}), got {v!r}")
            vals[k] = float(v)
        else:
            vals[k] = ck.number(section, k, v, positive=not k.startswith(("ct_", "arb_")))
    car = car_type(**vals)
    try:
        car.check()  # what the fields cannot say alone (e.g. a seat outside the body's footprint)
    except ValueError as e:
        ck.fail(section, None, str(e))
    return car


def _half_car(ck: _Checker, d) -> HalfCar | None:
    return _section_car(ck, d, "half_car", HalfCar)


def _full_car(ck: _Checker, d) -> FullCar | None:
    return _section_car(ck, d, "full_car", FullCar)


def _front_axle(h) -> QuarterCar:
    """The quarter car of a half car's front axle (sprung mass mb·b/(a + b)), or of a full car's front-left
    corner (half of it)."""
    share = h.mb * h.b / (h.a + h.b) / (2 if isinstance(h, FullCar) else 1)
    return QuarterCar(share, h.mw_front, h.ks_front, h.cb_front, h.kt_front, h.ct_front)


def _car(ck: _Checker, d) -> QuarterCar:
    if "car" not in d and "half_car" in d:
        return _front_axle(_half_car(ck, d))
    if "car" not in d and "full_car" in d:
        return _front_axle(_full_car(ck, d))
    if "car" not in d:
        ck.fail("", None, "missing section [car] (mb, mw, ks, cb, kt, optional ct)")
    ck.keys("car", d["car"], _REQUIRED_CAR)
    vals = {k: ck.number("car", k, v, positive=k != "ct") for k, v in d["car"].items()}
    return QuarterCar(**vals)


def _tmd(ck: _Checker, d, car: QuarterCar) -> dict:
    t = d.get("tmd", {})
    ck.keys("tmd", t)
    vals = {k: ck.number("tmd", k, v) for k, v in t.items()}
    if "mu" in vals and "m" in vals:
        ck.fail("tmd", "m", "give mu or m, not both")
    if "m" in vals:
        vals["mu"] = vals.pop("m") / float(car.mb)
    if "mu" in vals and not vals["mu"] < 10:
        ck.fail("tmd", "mu" if "mu" in t else "m", f"mass ratio must be < 10, got {vals['mu']!r}")
    return vals


def _road(ck: _Checker, d) -> dict:
    r = d.get("road", {})
    ck.keys("road", r)
    out = {}
    for k, v in r.items():
        if k == "class":
            if not isinstance(v, str) or v.strip().upper() not in ISO8608_GD0:
                ck.fail("road", k, f"must be an ISO 8608 class A-H, got {v!r}")
            out[k] = v.strip().upper()
        else:
            out[k] = ck.number("road", k, v)
    if "class" in out and "gd0" in out:
        ck.fail("road", "gd0", "give class or gd0, not both")
    return out


def _identified(ck: _Checker, d) -> Identified | None:
    """The ``[identified]`` section, checked against the car section it names."""
    if "identified" not in d:
        return None
    t = d["identified"]
    ck.keys("identified", t, SCHEMA_KEYS["identified"])
    sec = t["section"]
    if sec not in ("car", "half_car", "full_car") or sec not in d:
        ck.fail("identified", "section", f"must name a car section of this file (car, half_car, full_car), got {sec!r}")
    names = t["parameters"]
    if (not isinstance(names, list) or not names or len(set(names)) != len(names)
            or not all(isinstance(n, str) and n in d[sec] for n in names)):
        ck.fail("identified", "parameters", f"must be distinct fields given in [{sec}], got {names!r}")
    k = len(names)
    se, corr, ident = t["se_log"], t["correlation"], t["identifiable"]
    if not isinstance(se, list) or len(se) != k:
        ck.fail("identified", "se_log", f"must be a list of {k} standard errors, got {se!r}")
    se = tuple(math.inf if isinstance(v, float) and v == math.inf else ck.number("identified", "se_log", v) for v in se)
    if (not isinstance(corr, list) or len(corr) != k
            or not all(isinstance(r, list) and len(r) == k and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                                   for x in r) for r in corr)):
        ck.fail("identified", "correlation", f"must be a {k} x {k} list of lists of numbers")
    R = [[float(x) for x in r] for r in corr]
    for i in range(k):
        for j in range(k):
            defined = math.isfinite(se[i]) and math.isfinite(se[j])
            x = R[i][j]
            if defined and (not math.isfinite(x) or abs(x) > 1 + 1e-9 or abs(x - R[j][i]) > 1e-9
                            or (i == j and abs(x - 1) > 1e-9)):
                ck.fail("identified", "correlation", f"must be symmetric with unit diagonal and entries in [-1, 1] "
                        f"where the standard errors are finite, got {x!r} at [{i}][{j}]")
    if not isinstance(ident, list) or len(ident) != k or not all(isinstance(b, bool) for b in ident):
        ck.fail("identified", "identifiable", f"must be a list of {k} true/false, got {ident!r}")
    if not isinstance(t["log"], str):
        ck.fail("identified", "log", f"must be a string, got {t['log']!r}")
    return Identified(t["log"], sec, tuple(names), se, tuple(tuple(float(x) for x in r) for r in corr), tuple(ident))


def _strings(ck: _Checker, key: str, v) -> list:
    if isinstance(v, str):
        return [p.strip() for p in v.split(",") if p.strip()]
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        ck.fail("study", key, f"must be a string or a list of strings, got {v!r}")
    return list(v)


def _study(ck: _Checker, d) -> dict:
    s = d.get("study", {})
    ck.keys("study", s)
    out = {}
    for k, v in s.items():
        try:
            if k == "tune":
                out[k] = canonical_tune(_strings(ck, k, v), True)
            elif k == "objective":
                if not isinstance(v, (str, Mapping)):
                    ck.fail("study", k, f"must be a metric name or a table of weights, got {v!r}")
                parse_objective(dict(v) if isinstance(v, Mapping) else v)
                out[k] = dict(v) if isinstance(v, Mapping) else v
            elif k == "constraints":
                out[k] = [str(Constraint.parse(c)) for c in _strings(ck, k, v) if c.strip().lower() != "none"]
            elif k == "bounds":
                out[k] = _bounds(ck, v)
            elif k in ("starts", "seed"):
                out[k] = ck.integer("study", k, v, 1, MAX_STARTS, "MAX_STARTS") if k == "starts" else \
                    ck.integer("study", k, v, 0)
            elif k == "baselines":
                out[k] = ",".join(_strings(ck, k, v)) or "none"
        except ValueError as e:
            if str(e).startswith(ck.source):
                raise
            ck.fail("study", k, str(e))
    return out


def _bounds(ck: _Checker, v) -> dict:
    if not isinstance(v, Mapping):
        ck.fail("study", "bounds", f"must be a table {{name = [lo, hi]}}, got {v!r}")
    out = {}
    for name, b in v.items():
        shown = f"study.bounds.{name}"
        if name not in QUARTER_CAR_VARIABLES:
            ck.fail("study", name, f"bounds name must be one of {', '.join(QUARTER_CAR_VARIABLES)}", shown)
        if not isinstance(b, list) or len(b) != 2:
            ck.fail("study", name, f"bound must be [lo, hi], got {b!r}", shown)
        lo, hi = (ck.number("study", name, x, shown=shown) for x in b)
        if not hi > lo:
            ck.fail("study", name, f"bound needs hi > lo, got {b!r}", shown)
        out[name] = (lo, hi)
    return out


def parse_vehicle(data: Mapping, source: str = "<vehicle>", text: str = "", overrides: tuple = ()) -> Vehicle:
    """Check a vehicle's parsed contents (the TOML/JSON document as a dict) and resolve it.

    Args:
        data: the document: ``{"car": {...}, "tmd": {...}, ...}``.
        source: the file (or label) named in error messages.
        text: the file's text, to find the line of a bad key (optional).
        overrides: recorded in :attr:`Vehicle.overrides`.

    Returns:
        :class:`Vehicle`.

    Raises:
        ValueError: ``SOURCE[:LINE]: section.key: problem`` for the first bad key.
    """
    ck = _Checker(source, text)
    if not isinstance(data, Mapping):
        ck.fail("", None, f"data must hold a table (object) at the top level, got {type(data).__name__}")
    ck.keys("", data)
    for k in ("name", "description"):
        if k in data and not isinstance(data[k], str):
            ck.fail("", k, f"must be a string, got {data[k]!r}")
    car = _car(ck, data)
    stem = os.path.splitext(os.path.basename(source.split(":", 1)[-1]))[0]
    return Vehicle(name=data.get("name", stem), car=car, tmd=_tmd(ck, data, car), road=_road(ck, data),
                   study=_study(ck, data), source=source, description=data.get("description", ""),
                   overrides=tuple(overrides), half_car=_half_car(ck, data), full_car=_full_car(ck, data),
                   identified=_identified(ck, data))


def _parse_text(text: str, source: str, fmt: str) -> dict:
    try:
        if fmt == "json":
            return json.loads(text)
        return tomllib.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{source}:{e.lineno}: not valid JSON: {e.msg} (column {e.colno})") from None
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(e))
        where = f"{source}:{m.group(1)}" if m else source
        raise ValueError(f"{where}: not valid TOML: {str(e).split(' (at line')[0]}") from None


def _override_value(text: str):
    """``"30000"`` -> 30000, ``"[1, 2]"`` -> [1, 2], ``'"C"'`` or ``C`` -> "C" (TOML value syntax, else a string)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def apply_overrides(data: Mapping, overrides) -> dict:
    """A copy of a vehicle document with ``"section.key=value"`` overrides applied.

    The value is read as a TOML value (``30000``, ``2.5``, ``"C"``, ``["k_tmd", "ks"]``); anything
    that is not valid TOML is taken as a string (``--set road.class=D``).

    Raises:
        ValueError: ``--set TEXT: problem`` for a malformed override or an unknown key.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"data must be a mapping (a parsed vehicle document), got {type(data).__name__}")
    if isinstance(overrides, (str, bytes)) or not isinstance(overrides, (tuple, list)):
        raise ValueError(f"overrides must be a tuple or list of 'section.key=value' strings, got {overrides!r}"[:300])
    out = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()}
    for text in overrides:
        m = re.fullmatch(r"\s*([A-Za-z_]+)\.([A-Za-z_0-9]+)\s*=(.*)", str(text), re.S)
        if not m:
            raise ValueError(f"--set {text}: expected SECTION.KEY=VALUE, e.g. car.ks=30000")
        section, key, value = m.group(1), m.group(2), m.group(3)
        if section not in SCHEMA_KEYS or section == "":
            raise ValueError(f"--set {text}: unknown section {section!r} (allowed: car, tmd, road, study)")
        if key not in SCHEMA_KEYS[section]:
            raise ValueError(f"--set {text}: unknown key {section}.{key} (allowed: {', '.join(SCHEMA_KEYS[section])})")
        table = dict(out.get(section, {}))
        table[key] = _override_value(value)
        if section == "tmd" and key in ("mu", "m"):  # one replaces the other
            table.pop("m" if key == "mu" else "mu", None)
        if section == "road" and key in ("class", "gd0"):
            table.pop("gd0" if key == "class" else "class", None)
        out[section] = table
    return out


def load_vehicle(name_or_path: str | None = None, overrides=()) -> Vehicle:
    """Load a named vehicle (:func:`vehicle_names`) or a ``.toml`` / ``.json`` vehicle file.

    Args:
        name_or_path: a name (``"golden_car"``), a path, or ``None`` for ``"paper_car"``.
        overrides: ``"section.key=value"`` strings applied after reading (``--set``).

    Returns:
        :class:`Vehicle`.

    Raises:
        ValueError: naming the file (and line) or the override, and the key.
    """
    if name_or_path is not None and not isinstance(name_or_path, (str, os.PathLike)):
        raise ValueError(f"name_or_path must be a vehicle name, a path or None, got {name_or_path!r}"[:300])
    text, source, fmt = _read_source("paper_car" if name_or_path is None else name_or_path)
    data = _parse_text(text, source, fmt)
    base = parse_vehicle(data, source, text)  # the file alone: errors blame the file
    overrides = tuple(overrides or ())
    if not overrides:
        return base
    merged = apply_overrides(data, overrides)
    try:
        return parse_vehicle(merged, source, "", overrides)._replace(name=base.name)
    except ValueError as e:
        raise ValueError(f"--set {' --set '.join(overrides)}: {str(e).split(': ', 1)[1]}") from None


def vehicle_json(vehicle: Vehicle) -> dict:
    """The resolved vehicle as JSON-able data (echoed by the CLIs' JSON output)."""
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle must be a Vehicle (load_vehicle / parse_vehicle), got {type(vehicle).__name__}")
    return {
        "name": vehicle.name, "source": vehicle.source, "description": vehicle.description,
        "overrides": list(vehicle.overrides), "car": {k: float(v) for k, v in vehicle.car._asdict().items()},
        "half_car": None if vehicle.half_car is None else {k: float(v) for k, v in vehicle.half_car._asdict().items()},
        "full_car": None if vehicle.full_car is None else {k: float(v) for k, v in vehicle.full_car._asdict().items()},
        "tmd": dict(vehicle.tmd), "road": dict(vehicle.road),
        "identified": None if vehicle.identified is None else
        {k: (list(map(list, v)) if k == "correlation" else list(v) if isinstance(v, tuple) else v)
         for k, v in vehicle.identified._asdict().items()},
        "study": {k: (list(v) if isinstance(v, tuple) else ({n: list(b) for n, b in v.items()} if k == "bounds" else v))
                  for k, v in vehicle.study.items()},
    }


def field_unit(name: str) -> str:
    """The SI unit of a car field of any family: ``"kg"``, ``"kg*m^2"``, ``"N/m"``, ``"N*s/m"``, ``"1/m"`` or ``"m"``."""
    if name.startswith("m"):
        return "kg"
    if name in ("iy", "ix"):
        return "kg*m^2"
    if name == "coherence_nc":
        return "1/m"
    if name.startswith(("arb_", "k")):
        return "N/m"
    if name.startswith("c"):
        return "N*s/m"
    return "m"


def car_text(car) -> str:
    """``mb 250 kg, mw 37.5 kg, ks 15825 N/m, ...``: any family's car, each field with its SI unit."""
    return ", ".join(f"{k} {float(v):g} {field_unit(k)}" for k, v in car._asdict().items())


def vehicle_car(vehicle: Vehicle, car_type: type):
    """The vehicle's car of type ``car_type`` (its ``[car]``, ``[half_car]`` or ``[full_car]`` section), or None."""
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle must be a Vehicle (load_vehicle / parse_vehicle), got {type(vehicle).__name__}")
    for c in (vehicle.car, vehicle.half_car, vehicle.full_car):
        if isinstance(c, car_type):
            return c
    return None


def vehicle_text(vehicle: Vehicle, car=None) -> str:
    """One line: ``golden_car (package:golden_car): mb 250 kg, mw 37.5 kg, ks 15825 N/m, ...`` (``car``: the
    vehicle's car shown, default its quarter car)."""
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle must be a Vehicle (load_vehicle / parse_vehicle), got {type(vehicle).__name__}")
    ov = f"; --set {', '.join(vehicle.overrides)}" if vehicle.overrides else ""
    return f"{vehicle.name} ({vehicle.source}): {car_text(vehicle.car if car is None else car)}{ov}"


