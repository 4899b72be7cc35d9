"""Warnings for values that are physical but almost surely a unit mistake (a car in kN/m, a speed in km/h).

:func:`implausible` lists what looks wrong about a car (of any family) and a road; :func:`warn_implausible`
emits each as a :class:`PlausibilityWarning` (a ``UserWarning``: filter it with :mod:`warnings` if the values
are meant). Nothing is refused: a warning says which unit was assumed and how to state another.

The ranges are wide on purpose (a road vehicle's body modes lie near 1–2 Hz and its wheel hop near 10–15 Hz;
ISO 8608 roads have waviness near 2, fits between about 1.5 and 3.5):

* the car's spring-mass frequencies ``sqrt(k/m)/2π`` (its stiffness and mass fields, lowest and highest):
  :data:`MODE_RANGE` Hz;
* speed: :data:`SPEED_RANGE` m/s;
* waviness: :data:`WAVINESS_RANGE`.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from tmdopt.core import checks
from tmdopt.models.families import family_of

__all__ = ["MODE_RANGE", "PlausibilityWarning", "SPEED_RANGE", "WAVINESS_RANGE", "implausible", "warn_implausible"]

MODE_RANGE = (0.2, 100.0)
"""Spring-mass frequencies (Hz) outside which a road vehicle's values are almost surely a unit mistake."""

SPEED_RANGE = (0.5, 90.0)
"""Speeds (m/s) outside which a road vehicle's speed is almost surely a unit mistake (90 m/s = 324 km/h)."""

WAVINESS_RANGE = (1.0, 4.0)
"""ISO 8608 waviness outside which a road's spectrum is almost surely mistyped."""


class PlausibilityWarning(UserWarning):
    """A physical value that is almost surely a unit mistake."""


def implausible(car, road=None) -> list:
    """What looks like a unit mistake about ``car`` (any family; concrete values) and ``road``, in words.

    Returns:
        a list of one-line messages (empty: nothing looks wrong; traced values are not judged).
    """
    out = []
    if car is not None and not checks.traced(car):
        family_of(car)  # a car of a registered family
        f = _mode_span(car)
        if f is not None and (f[0] < MODE_RANGE[0] or f[1] > MODE_RANGE[1]):
            out.append(f"car: its spring-mass frequencies span {f[0]:.3g}-{f[1]:.3g} Hz, outside a road vehicle's "
                       f"{MODE_RANGE[0]:g}-{MODE_RANGE[1]:g} Hz: are its values in SI (kg, N/m, N*s/m)? A stiffness in "
                       "kN/m gives modes 30 times too low")
    speed = getattr(road, "speed", None)
    if speed is not None and not checks.traced(speed) and np.ndim(speed) == 0:
        v = float(speed)
        if math.isfinite(v) and not SPEED_RANGE[0] <= v <= SPEED_RANGE[1]:
            out.append(f"road: speed {v:g} m/s is outside a road vehicle's {SPEED_RANGE[0]:g}-{SPEED_RANGE[1]:g} m/s: "
                       f"speeds are in m/s (km/h / 3.6)")
    wav = getattr(road, "waviness", None)
    if wav is not None and not checks.traced(wav) and np.ndim(wav) == 0:
        x = float(wav)
        if math.isfinite(x) and not WAVINESS_RANGE[0] <= x <= WAVINESS_RANGE[1]:
            out.append(f"road: waviness {x:g} is outside ISO 8608's usual {WAVINESS_RANGE[0]:g}-{WAVINESS_RANGE[1]:g} "
                       "(2 for the classic classes)")
    return out


def _mode_span(car):
    """``(lowest, highest)`` spring-mass frequency ``sqrt(k/m)/2π`` over the car's stiffnesses (fields ``k…``) and
    masses (``m…``), Hz: a bound of where its modes lie, from its fields alone (no model, no JAX); None
    without both."""
    vals = {k: float(v) for k, v in car._asdict().items() if np.ndim(v) == 0}
    ks = [v for k, v in vals.items() if k.startswith("k") and v > 0 and math.isfinite(v)]
    ms = [v for k, v in vals.items() if k.startswith("m") and v > 0 and math.isfinite(v)]
    if not ks or not ms:
        return None
    return math.sqrt(min(ks) / max(ms)) / (2 * math.pi), math.sqrt(max(ks) / min(ms)) / (2 * math.pi)


def warn_implausible(car, road=None, stacklevel: int = 3) -> list:
    """Emit each message of :func:`implausible` as a :class:`PlausibilityWarning`; returns them."""
    msgs = implausible(car, road)
    for m in msgs:
        warnings.warn(m, PlausibilityWarning, stacklevel=stacklevel)
    return msgs
