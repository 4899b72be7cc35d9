"""A third vehicle family written only here: a body on its tire with a seat, and a TMD on the body.

It supplies what is its own (types, plant through the one builder, vocabulary, bounds, starts,
formula, how tuned values apply, a seat retune and a seat skyhook damper as its baselines) as a
:class:`tmdopt.models.families.Family`; the one stack tunes it (:func:`tmdopt.optimize`,
:class:`tmdopt.OptimizeResult`), holds it against its baselines (:func:`tmdopt.baselines`), reports it
(the table, the JSON) and runs it from the command line (``--model bouncer``) with no other code. The
optimum is checked against an independent brute force: hand-written state-space matrices, scipy's
Lyapunov solver, a dense grid over the TMD's frequency and damping ratio.
"""

import dataclasses
import json
import math
from typing import NamedTuple

import numpy as np
import pytest
import scipy.linalg as sla

import tmdopt
from tmdopt.core import checks
from tmdopt.core.sequences import halton
from tmdopt.cli.optimize import main
from tmdopt.devices.baselines import baseline_names
from tmdopt.models.devices import Device, Retune
from tmdopt.models.families import FAMILIES, Family, family_of, register
from tmdopt.models.plant import Plant, excitation_of, metric_vector, metrics_dict
from tmdopt.models.quarter_car import attach_tmd
from tmdopt.reports.report import baselines_json, table
from tmdopt.systems.builder import GROUND, ROAD, Damper, Mass, Model, Spring, acc, force, rel, replace

METRICS = ("seat_acc", "dtl", "stroke")


class Bouncer(NamedTuple):
    """A body ``mb`` (kg) on a tire (``kt`` N/m, ``ct`` N·s/m) carrying a seat ``ms`` on ``ks``, ``cs``."""

    mb: float = 400.0
    kt: float = 40000.0
    ct: float = 400.0
    ms: float = 80.0
    ks: float = 50000.0
    cs: float = 800.0

    def check(self):
        for f in self._fields:
            checks.positive(f"Bouncer.{f}", getattr(self, f), scalar=True)


def _model(with_tmd: bool) -> Model:
    base = Model(masses=(Mass("body", "mb"), Mass("seat", "ms")),
                 springs=(Spring("tire_spring", "body", ROAD, "kt"), Spring("seat_spring", "seat", "body", "ks")),
                 dampers=(Damper("tire_damper", "body", ROAD, "ct"), Damper("seat_damper", "seat", "body", "cs")))
    return attach_tmd(base, "body") if with_tmd else base


def _plant(n: int) -> Plant:
    outs = (acc("seat"), force("tire_spring")) + ((rel("tmd", "body"),) if n else ())
    return Plant(_model(bool(n)), outs, METRICS[: 2 + bool(n)], metrics=METRICS, scale_as=(("stroke", "dtl"),))


def _params(car, tmd):
    p = {k: float(v) for k, v in car._asdict().items()}
    if tmd is not None:
        p.update(m_tmd=float(tmd.m), k_tmd=float(tmd.k), c_tmd=float(tmd.c))
    return p


def _bounds(car, m):
    wb = math.sqrt(car.kt / car.mb)
    return {"k_tmd": (m * (2 * math.pi * 0.1) ** 2, m * (2 * math.pi * 30.0) ** 2),
            "c_tmd": (1e-3 * 2 * m * wb, 20.0 * 2 * m * wb), "ks": (car.ks / 4, car.ks * 4), "cs": (car.cs / 4, car.cs * 4)}


def _formula(mu, car):
    f, zeta = tmdopt.den_hartog(mu)
    return tmdopt.tmd_from_ratios(mu, f, zeta, car.mb, car.kt)


def _starts(n, car, m, tune, seed, bounds):
    h = halton(n, len(tune), seed)
    lo = np.log([bounds[v][0] for v in tune])
    hi = np.log([bounds[v][1] for v in tune])
    X = np.exp(lo + (hi - lo) * (1e-3 + (1 - 2e-3) * h))
    first = {"ks": car.ks, "cs": car.cs}
    if m is not None:
        t = _formula(m / car.mb, car)
        first.update(k_tmd=float(t.k), c_tmd=float(t.c))
    X[0] = [first[v] for v in tune]
    return X


def _skyhook_model() -> Model:
    base = _model(False)
    return replace(base, dampers=base.dampers + (Damper("seat_skyhook", "seat", GROUND, "c_sky"),))


def _skyhook_plant() -> Plant:
    return Plant(_skyhook_model(), (acc("seat"), force("tire_spring")), METRICS[:2], metrics=METRICS,
                 scale_as=(("stroke", "dtl"),))


def _apply(car, tmd, p):
    car = car._replace(ks=p.get("ks", car.ks), cs=p.get("cs", car.cs))
    return car, None if tmd is None else tmdopt.TMD(tmd.m, p.get("k_tmd", tmd.k), p.get("c_tmd", tmd.c))


def _metrics(car, tmd, road, *, speed=None, t_start=0.0, band=None, wk=False):
    plant = _plant(tmd is not None)
    return metrics_dict(metric_vector(plant, _params(car, tmd), excitation_of(road), road), False, METRICS)


SEAT_SKYHOOK = Device("seat_skyhook", "seat skyhook", "an ideal skyhook damper on the seat (ks, cs, c_sky tuned)",
                      ("ks", "cs", "c_sky"), plant=_skyhook_plant, params=lambda car, tmd: dict(_params(car, None), c_sky=car.cs),
                      bounds=lambda car, m: {"ks": (car.ks / 4, car.ks * 4), "cs": (car.cs / 4, car.cs * 4),
                                             "c_sky": (1e-3 * car.cs, 20 * car.cs)}, start_from="seat")

BOUNCER = Family(
    name="bouncer", car_type=Bouncer, tmd_type=tmdopt.TMD, example=Bouncer, variables=("k_tmd", "c_tmd", "ks", "cs"), linear=(),
    default_tune=("k_tmd", "c_tmd"), default_objective="seat_acc", metrics=METRICS, units={"seat_acc": "m/s^2", "dtl": "N", "stroke": "m"},
    constraints=("dtl",), passive_metrics=("seat_acc", "dtl"), profile_omits=(), solver={}, default_mu=0.1,
    needs_device=False, default_starts=8,
    plant=_plant, params=_params, device_mass=lambda mu, car: float(mu) * car.mb, formula=_formula,
    default_bounds=_bounds, start_points=_starts,
    apply=_apply, design_metrics=_metrics, companions=lambda car, m: {"rigid_mass": car._replace(mb=car.mb + m)},
    formula_is_start=False, devices={"seat_skyhook": SEAT_SKYHOOK},
    retunes={"seat": Retune("seat", "seat retuned", "no TMD; the seat's spring and damper retuned", ("ks", "cs"))},
)


@pytest.fixture
def bouncer():
    register(BOUNCER)
    yield BOUNCER
    FAMILIES.pop("bouncer")


def _scipy_variances(car, tmd=None):
    """Seat-acceleration and tire-force variances per unit road-velocity intensity, from hand-written
    matrices: states [x_b, x_s, (x_t)] - x_0 and their velocities, input the road velocity."""
    mb, kt, ct, ms, ks, cs = car
    n = 3 if tmd else 2
    K = np.zeros((n, n))
    Cd = np.zeros((n, n))
    M = np.diag([mb, ms] + ([tmd[0]] if tmd else []))
    links = [(0, 1, ks, cs)] + ([(0, 2, tmd[1], tmd[2])] if tmd else [])
    K[0, 0], Cd[0, 0] = kt, ct
    for a, b, k, c in links:
        for (i, j), sgn in (((a, a), 1), ((b, b), 1), ((a, b), -1), ((b, a), -1)):
            K[i, j] += sgn * k
            Cd[i, j] += sgn * c
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ Cd]])
    B = np.concatenate([-np.ones(n), Mi @ np.eye(n)[0] * ct])[:, None]  # z' = v - u; body gets ct u
    C = np.vstack([A[n + 1], np.eye(2 * n)[0] * kt])
    assert B[n + 1, 0] == 0  # no feedthrough to the seat acceleration: finite H2
    P = sla.solve_continuous_lyapunov(A, -B @ B.T)
    return np.diag(C @ P @ C.T)


def test_the_family_is_found_by_its_car(bouncer):
    assert family_of(Bouncer()) is bouncer
    with pytest.raises(ValueError, match="car type Bouncer is already"):
        register(dataclasses.replace(bouncer, name="other"))


def test_one_stack_tunes_a_third_family_and_agrees_with_brute_force(bouncer):
    car, mu, road = Bouncer(), 0.1, tmdopt.ISO8608("C", 20.0)
    r = tmdopt.optimize(mu, car, road, objective="seat_acc", starts=8)
    assert isinstance(r, tmdopt.OptimizeResult) and r.family == "bouncer" and r.feasible and r.converged
    assert set(r.design.metrics) == set(METRICS) and set(r.passive.metrics) == {"seat_acc", "dtl"}
    assert r.rigid_mass is not None and r.rigid_mass.car.mb == pytest.approx(car.mb * (1 + mu))
    m = mu * car.mb
    passive = _scipy_variances(car)
    assert math.sqrt(passive[0] * float(road.velocity_intensity)) == pytest.approx(r.passive.metrics["seat_acc"], rel=1e-8)
    # the tuned design, recomputed independently
    va, vd = _scipy_variances(car, (m, r.params["k_tmd"], r.params["c_tmd"]))
    assert math.sqrt(va / passive[0]) == pytest.approx(r.objective, rel=1e-8)
    assert vd <= passive[1] * (1 + 1e-6)
    # brute force over frequency and damping ratio: nothing feasible on the grid beats the tuning
    wb = math.sqrt(car.kt / car.mb)
    best = np.inf
    for f in np.geomspace(0.5, 1.5, 61) * wb:
        for z in np.geomspace(0.02, 1.0, 61):
            k, c = m * f**2, 2 * z * m * f
            va, vd = _scipy_variances(car, (m, k, c))
            if vd <= passive[1]:
                best = min(best, math.sqrt(va / passive[0]))
    assert r.objective <= best + 1e-9
    assert r.objective > best - 0.01  # the grid is fine enough to come close


@pytest.mark.slow
def test_the_one_stack_holds_it_against_its_baselines_and_reports_it(bouncer):
    """Its baselines (the rigid mass, its own seat retune and seat skyhook, the TMD with the seat retuned),
    each recomputed independently; the table and strict JSON of them."""
    car, mu, road = Bouncer(), 0.1, tmdopt.ISO8608("C", 20.0)
    assert baseline_names(car) == ("rigid", "seat", "tmd_retune", "seat_skyhook")
    r = tmdopt.optimize(mu, car, road, starts=8)
    b = tmdopt.baselines(mu, car, road, starts=8, result=r)
    assert list(b) == ["rigid", "seat", "tmd_retune", "seat_skyhook"]
    passive = _scipy_variances(car)
    seat = b["seat"]
    assert seat.result.feasible and seat.feasible and seat.design.tmd is None
    va, vd = _scipy_variances(car._replace(**seat.params))
    assert math.sqrt(va / passive[0]) == pytest.approx(seat.result.objective, rel=1e-8) and vd <= passive[1] * (1 + 1e-6)
    # the seat skyhook starts from the seat retune with c_sky off, so it contains it (and, pushing on the
    # inertial frame, beats it); TMD + retune contains the TMD
    assert b["seat_skyhook"].result.objective < seat.result.objective
    assert b["seat_skyhook"].feasible
    assert b["tmd_retune"].result.objective <= r.objective * (1 + 1e-7)
    va, _ = _scipy_variances(car._replace(ks=b["tmd_retune"].params["ks"], cs=b["tmd_retune"].params["cs"]),
                             (mu * car.mb, b["tmd_retune"].params["k_tmd"], b["tmd_retune"].params["c_tmd"]))
    assert math.sqrt(va / passive[0]) == pytest.approx(b["tmd_retune"].result.objective, rel=1e-8)
    assert b["rigid"].design.car.mb == pytest.approx(car.mb * (1 + mu)) and b["rigid"].result is None
    text = table([r.passive, r.formula, r.design] + [x.design for x in b.values()],
                 ["passive", "formula", "learned"] + [x.label for x in b.values()], r.constraints)
    assert "seat_acc (m/s^2)" in text and "seat skyhook" in text and "meets constraints" in text
    j = json.loads(json.dumps(baselines_json(b, r.constraints), allow_nan=False))
    assert j["seat"]["params"]["ks"] == pytest.approx(seat.params["ks"]) and j["seat_skyhook"]["tuned"] == ["ks", "cs", "c_sky"]


@pytest.mark.slow
def test_the_one_command_runs_it(bouncer, tmp_path, capsys):
    out, png = tmp_path / "b.json", tmp_path / "b.png"
    assert main(["--model", "bouncer", "--starts", "4", "--baselines", "all", "--json", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "bouncer + TMD" in text and "seat skyhook" in text and "TMD+retune" in text
    j = json.loads(out.read_text())
    assert j["config"]["model"] == "bouncer" and list(j["baselines"]) == ["rigid", "seat", "tmd_retune", "seat_skyhook"]
    assert j["learned"]["tuned"] == ["k_tmd", "c_tmd"] and png.stat().st_size > 1000
    assert main(["--model", "bouncer", "--baselines", "lq"]) == 2  # it describes no active suspension
    assert "lq" in capsys.readouterr().err
    assert main(["--model", "bouncer", "--road-file", "x.csv"]) == 2  # the time-domain comparison needs acc, sws, dtl
    assert "--road-file compares acc, sws and dtl" in capsys.readouterr().err
