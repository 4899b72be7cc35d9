"""The one tuning stack's contract for every family: defaults per family, a Family object or a name,
one design of floats, inputs that enter or are refused, distinct optima in the family's vocabulary."""

import json

import numpy as np
import pytest

import tmdopt
from tmdopt.models.families import HALF_CAR, QUARTER_CAR, family_of, register
from tmdopt.models.half_car import HALF_CAR_METRICS
from tmdopt.tuning.optimize import distinct_optima, feasible_against, problem_of
from tmdopt.tuning.spec import Constraint


def test_family_by_object_name_or_car():
    assert family_of(HALF_CAR) is HALF_CAR and family_of("half_car") is HALF_CAR
    assert family_of(tmdopt.QuarterCar()) is QUARTER_CAR
    _, setup = problem_of(family=HALF_CAR, starts=2)
    assert setup.family is HALF_CAR and isinstance(setup.car, tmdopt.HalfCar)


def test_defaults_are_the_familys():
    _, q = problem_of(starts=2)
    _, h = problem_of(car=tmdopt.HalfCar.example(), starts=2)
    assert q.tmd.m == pytest.approx(0.2 * q.car.mb) and h.tmd.m == pytest.approx(0.1 * h.car.mb)
    pq, _ = problem_of(starts=2)
    assert pq.x0.shape[0] == 2


def test_the_base_design_is_python_floats_and_serialises():
    r = tmdopt.optimize(0.2, tune=("k_tmd",), starts=2)
    assert all(type(v) is float for v in r.design.tmd)
    json.dumps(r.design.tmd._asdict())


def test_inputs_that_do_not_enter_are_refused_or_not_reported():
    with pytest.raises(ValueError, match="tmd is given but mu = 0"):
        problem_of(0.0, tmd=tmdopt.TMD(10.0, 1000.0, 10.0), tune=("ks",), starts=1)
    _, setup = problem_of(0.2, road=tmdopt.Sine(), speed=20.0, starts=1)
    assert setup.speed is None  # the quarter car has no wheelbase: no speed enters
    _, setup = problem_of(0.1, tmdopt.HalfCar.example(), tmdopt.Sine(), speed=20.0, starts=1)
    assert setup.speed == 20.0


def test_register_refuses_a_second_family_under_a_taken_name():
    import dataclasses

    with pytest.raises(ValueError, match="already another family"):
        register(dataclasses.replace(HALF_CAR, car_type=tuple))
    assert family_of("half_car") is HALF_CAR


def test_feasible_against_constraints_are_checked_and_read_once():
    d = tmdopt.tuning.optimize.Design(tmdopt.QuarterCar(), None, {"acc": 1.0, "sws": 0.01, "dtl": 800.0})
    with pytest.raises(ValueError, match="constraints"):
        feasible_against(d, None)
    pairs = [(Constraint("sws"), 0.02), (Constraint("dtl"), 700.0)]
    assert feasible_against(d, (p for p in pairs)) == feasible_against(d, pairs)
    assert feasible_against(d, pairs)[0] is False


def test_distinct_optima_of_a_half_car_use_its_vocabulary_and_its_position():
    r = tmdopt.optimize(0.1, tmdopt.HalfCar.example(), starts=6)
    opt = distinct_optima(r)
    assert sum(o["count"] for o in opt) == 6
    assert all(set(o["metrics"]) <= set(HALF_CAR_METRICS) for o in opt)
    best = opt[0]
    assert best["objective"] == pytest.approx(r.objective) and best["params"]["s_tmd"] == pytest.approx(r.params["s_tmd"])
    assert not any(np.isnan(v) for o in opt for v in o["params"].values())
