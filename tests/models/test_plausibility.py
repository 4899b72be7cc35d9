"""Warnings for probable unit mistakes: a car in kN/m, a speed in km/h, an odd waviness, a profile in mm read as
metres; the shipped vehicles raise none; the command prints each as one line and goes on."""

import warnings

import numpy as np
import pytest

import tmdopt
from tmdopt.files.vehicles import load_vehicle, vehicle_names
from tmdopt.models.plausibility import PlausibilityWarning, implausible, warn_implausible


def test_the_shipped_vehicles_and_roads_look_plausible():
    for name in vehicle_names():
        v = load_vehicle(name)
        assert implausible(v.car, tmdopt.ISO8608("C", 20.0)) == []
        if v.half_car is not None:
            assert implausible(v.half_car) == []
    assert implausible(tmdopt.HalfCar.example(), tmdopt.ISO8608("D", 8.0)) == []


@pytest.mark.parametrize("car, road, word", [
    (tmdopt.QuarterCar.paper()._replace(ks=25.0), None, "kN/m"),  # N/m typed as kN/m
    (tmdopt.HalfCar.example()._replace(kt_front=2e9, kt_rear=2e9), None, "Hz"),
    (tmdopt.QuarterCar.paper(), tmdopt.ISO8608("C", 72.0 * 3.6), "km/h"),  # km/h given as m/s, twice over
    (tmdopt.QuarterCar.paper(), tmdopt.RoadPSD(256e-6, 20.0, 20.0), "waviness"),
])
def test_a_probable_unit_mistake_is_a_warning_naming_it(car, road, word):
    msgs = implausible(car, road)
    assert len(msgs) == 1 and word in msgs[0], msgs
    with pytest.warns(PlausibilityWarning, match=word):
        warn_implausible(car, road)


def test_the_tuning_warns_and_goes_on():
    from tmdopt.tuning.optimize import problem_of

    with pytest.warns(PlausibilityWarning, match="speed 300 m/s"):
        problem, setup = problem_of(0.2, road=tmdopt.ISO8608("C", 300.0), starts=1)
    assert setup.speed == 300.0 and problem.x0.shape == (1, 2)


def test_the_command_prints_a_warning_as_one_line(capsys):
    from tmdopt.cli.optimize import main

    assert main(["--speed", "300", "--starts", "1"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("python -m tmdopt.optimize: warning: road: speed 300 m/s"), err


def test_a_profile_without_units_warns_that_metres_were_assumed(tmp_path):
    x = np.arange(0.0, 200.0, 0.05)
    body = "\n".join(f"{a:.3f},{b:.4f}" for a, b in zip(x, 5.0 * np.sin(x)))
    for name, head, warns in (("plain.csv", "", True), ("feet.csv", "distance_ft,elevation_in\n", True),
                              ("mm.csv", "distance_m,elevation_mm\n", False)):
        f = tmp_path / name
        f.write_text(head + body)
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            tmdopt.load_profile(str(f))
        got = [str(m.message) for m in w if "read as metres" in str(m.message)]
        assert bool(got) == warns, (name, got)
        if warns:
            assert "almost surely millimetres" in got[0] and "units='mm'" in got[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tmdopt.load_profile(str(tmp_path / "plain.csv"), units="mm")  # stated: no warning
