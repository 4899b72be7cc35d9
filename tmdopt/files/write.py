"""Writing vehicle files: a car of any family, its road and what a log said of it, as a TOML file that
:func:`~tmdopt.files.vehicles.load_vehicle` reads back (``tmdopt identify --out``)."""

from __future__ import annotations

import json
import math
import tomllib

from tmdopt.core.fileio import write_text
from tmdopt.files.vehicles import Identified, field_unit, parse_vehicle
from tmdopt.models.full_car import FullCar
from tmdopt.models.half_car import HalfCar
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.roads.psd import RoadPSD

__all__ = ["SECTIONS", "vehicle_file_text", "write_vehicle_file"]

SECTIONS = {QuarterCar: "car", HalfCar: "half_car", FullCar: "full_car"}
"""The vehicle-file section of each family's car type."""


def _value(v) -> str:
    """A TOML value: a float that reads back exactly (``inf``, ``nan`` as TOML spells them), a string, a list."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    x = float(v)
    return "nan" if math.isnan(x) else ("inf" if x == math.inf else "-inf" if x == -math.inf else repr(x))


def vehicle_file_text(name: str, car, *, description: str = "", road: RoadPSD | None = None,
                      identified: Identified | None = None, comments: dict | None = None) -> str:
    """The TOML text of a vehicle file holding ``car`` (its family's section), ``road`` and ``identified``.

    Args:
        name, description: the file's ``name`` and ``description``.
        car: a QuarterCar, HalfCar or FullCar (scalar fields, SI).
        road: written as ``[road]`` (gd0, waviness, speed), or None.
        identified: the ``[identified]`` section, or None (its ``section`` must be the car's).
        comments: ``{field: text}`` appended to a car field's line (e.g. its interval).

    Returns:
        The text; it is read back with :func:`~tmdopt.files.vehicles.parse_vehicle` before it is returned.

    Raises:
        ValueError: a car of no family, or a text that does not read back (naming the key).
    """
    section = SECTIONS.get(type(car))
    if section is None:
        raise ValueError(f"car must be a QuarterCar, HalfCar or FullCar, got {type(car).__name__}")
    comments = comments or {}
    lines = [f"name = {_value(str(name))}", f"description = {_value(str(description))}", "", f"[{section}]"]
    for k, v in car._asdict().items():
        note = f"  # {field_unit(k)}" + (f"; {comments[k]}" if k in comments else "")
        lines.append(f"{k} = {_value(v)}".ljust(32) + note)
    if road is not None:
        lines += ["", "[road]", f"gd0 = {_value(road.gd0)}".ljust(32) + "  # Gd(n0), m^3",
                  f"waviness = {_value(road.waviness)}", f"speed = {_value(road.speed)}".ljust(32) + "  # m/s"]
    if identified is not None:
        lines += ["", "[identified]"] + [f"{k} = {_value(v)}" for k, v in identified._asdict().items()]
    text = "\n".join(lines) + "\n"
    parse_vehicle(tomllib.loads(text), f"{name} (as written)", text)  # what is written reads back
    return text


def write_vehicle_file(path: str, text: str) -> None:
    """Write a vehicle file's text to ``path`` atomically (:func:`tmdopt.core.fileio.write_text`)."""
    write_text(path, text)
