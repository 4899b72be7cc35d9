"""Every public callable of ``tmdopt.__all__`` against a table of bad arguments.

Each entry of :data:`BAD` calls one public function with one bad argument and names the text the
ValueError must contain (the argument's name). :func:`test_every_public_callable_is_covered` fails
for a public callable that is neither in the table nor in :data:`EXEMPT` (with the reason), so a new
public function without input checks fails the suite.
"""

import re
import tomllib
from importlib import resources

import numpy as np
import pytest

import tmdopt
from tmdopt import (
    TMD, ISO8608, Constraint, NonlinearSpring, QuarterCar, RoadPSD, Seat, Sine, SolverOptions, StateSpace,
)
import tmdopt.core.compile_cache
import tmdopt.devices.baselines
import tmdopt.devices.catalog
import tmdopt.devices.lq
import tmdopt.files.vehicles
import tmdopt.files.write
import tmdopt.identification.example
import tmdopt.identification.spectral
import tmdopt.identification.uncertainty
import tmdopt.models.comfort
import tmdopt.models.formulas
import tmdopt.models.half_car
import tmdopt.models.full_car_devices
import tmdopt.models.half_car_devices
import tmdopt.models.quarter_car_devices
import tmdopt.reports.report
import tmdopt.tuning.undetermined
import tmdopt.models.plant
import tmdopt.models.presets
import tmdopt.models.quarter_car
import tmdopt.roads.measured
import tmdopt.roads.profiles
import tmdopt.studies.cluster
import tmdopt.studies.harmonic
import tmdopt.studies.pareto
import tmdopt.studies.robust
import tmdopt.systems.discretization
import tmdopt.systems.riccati
import tmdopt.models.families
import tmdopt.tuning.optimize
import tmdopt.tuning.problem

CAR = QuarterCar.paper()
T = TMD(66.4, 3819.4, 100.7)
ROAD = ISO8608("C", 20.0)
X = np.zeros(200)
SS = tmdopt.models.quarter_car.quarter_car_state_space(CAR, T)
PROF = tmdopt.sampled_profile(np.zeros(50), 1e-3)
HC = tmdopt.HalfCar()
HT = tmdopt.HalfCarTMD(66.4, 3819.4, 100.7)
FC = tmdopt.FullCar()
_FC_LQ_REFS = ("seat_acc", "pitch_acc", "roll_acc") + tuple(f"{m}_{c}" for m in ("sws", "dtl") for c in tmdopt.models.full_car.CORNERS)
_D = np.arange(400) * 0.5
MP = tmdopt.measured_profile(_D, 1e-3 * np.sin(_D))
MPSD = tmdopt.profile_psd(MP, band=(0.011, 0.9))
LAW = tmdopt.SemiActiveSkyhook(1000.0, 100.0, 3000.0)
QP = tmdopt.models.plant.quarter_car_plant(True)
QPARAMS = dict(tmdopt.models.quarter_car.quarter_car_params(CAR, T))

# name -> [(call, text the ValueError names)]
_VEHICLE = tomllib.loads((resources.files("tmdopt") / "data" / "vehicles" / "paper_car.toml").read_text(encoding="utf-8"))

BAD = {
    "h2_metrics": [(lambda: tmdopt.h2_metrics(None, T, ROAD), "car"), (lambda: tmdopt.h2_metrics(CAR, (1.0, 2.0, 3.0), ROAD), "tmd"),
                   (lambda: tmdopt.h2_metrics(CAR, T, Sine()), "road"), (lambda: tmdopt.h2_metrics(CAR._replace(ks="1"), T, ROAD), "QuarterCar.ks"),
                   (lambda: tmdopt.h2_metrics(CAR, T, ROAD, method="x"), "method"),
                   (lambda: tmdopt.h2_metrics(CAR._replace(ks=1e4 + 1j), T, ROAD), "QuarterCar.ks")],
    "sine_metrics": [(lambda: tmdopt.sine_metrics(CAR, T, ROAD), "sine"), (lambda: tmdopt.sine_metrics(CAR, T, Sine(0.06, np.nan)), "sine.freq")],
    "spectral_metrics": [(lambda: tmdopt.spectral_metrics(CAR, T, ROAD, f_max=np.inf), "f_max"),
                         (lambda: tmdopt.spectral_metrics(CAR, T, ROAD, num=1), "num"),
                         (lambda: tmdopt.spectral_metrics(CAR, T, ROAD, num=2.5), "num")],
    "output_psd": [(lambda: tmdopt.output_psd(CAR, T, ROAD, [np.nan]), "freqs_hz"), (lambda: tmdopt.output_psd(CAR, T, Sine(), [1.0]), "road")],
    "road_response": [(lambda: tmdopt.road_response(CAR, T, [-1.0]), "freqs_hz"), (lambda: tmdopt.road_response(CAR, T, "1"), "freqs_hz")],
    "improvement": [(lambda: tmdopt.improvement(None, None), "reference"),
                    (lambda: tmdopt.improvement(tmdopt.Metrics(0.0, 0.0, 0.0), tmdopt.Metrics(1.0, 1.0, 1.0)), "reference.acc"),
                    (lambda: tmdopt.improvement(tmdopt.Metrics(1.0, -1.0, 1.0), tmdopt.Metrics(1.0, 1.0, 1.0)), "reference.sws")],
    "simulate": [(lambda: tmdopt.simulate(CAR, T, ROAD), "road"), (lambda: tmdopt.simulate(None, T, X), "car"),
                 (lambda: tmdopt.simulate(CAR, T, X, dt=-1.0), "dt"), (lambda: tmdopt.simulate(CAR, T, X + 0j), "x0"),
                 (lambda: tmdopt.simulate(CAR, T, Sine(), duration=1e12), "MAX_SAMPLES"),
                 (lambda: tmdopt.simulate(CAR, T, Sine(0.06, 600.0), duration=1.0), "sine.freq")],
    "simulate_nonlinear": [(lambda: tmdopt.simulate_nonlinear(CAR, T, X, spring=(0, 0, 0)), "spring"),
                           (lambda: tmdopt.simulate_nonlinear(CAR, T, X, substeps=True), "substeps"),
                           (lambda: tmdopt.simulate_nonlinear(CAR, T, X, NonlinearSpring(0.0, 0.01, 1e9)), "dt"),
                           (lambda: tmdopt.simulate_nonlinear(CAR, T, ROAD), "road")],
    "simulate_ss": [(lambda: tmdopt.simulate_ss((1, 2), X, 1e-3), "ss"), (lambda: tmdopt.simulate_ss(SS, X + 1j, 1e-3), "u")],
    "sampled_profile": [(lambda: tmdopt.sampled_profile(ROAD, 1e-3), "x0"), (lambda: tmdopt.sampled_profile(X, 0.0), "dt")],
    "from_distance": [(lambda: tmdopt.roads.profiles.from_distance(X, 0.1, -1.0), "speed"), (lambda: tmdopt.roads.profiles.from_distance(X + 1j, 0.1, 1.0), "z"),
                      (lambda: tmdopt.roads.profiles.from_distance(np.zeros(10), 1e9, 1.0, 1e-3), "MAX_SAMPLES")],
    "sine_profile": [(lambda: tmdopt.sine_profile(ROAD, 1.0), "sine"), (lambda: tmdopt.sine_profile(Sine(), 1e12), "MAX_SAMPLES")],
    "random_profile": [(lambda: tmdopt.random_profile(0, Sine()), "road"), (lambda: tmdopt.random_profile(0, ROAD, length=1e15), "MAX_SAMPLES"),
                       (lambda: tmdopt.random_profile(0, ROAD, dt=np.nan), "dt")],
    "spatial_profile": [(lambda: tmdopt.roads.profiles.spatial_profile(0, ROAD, num=0), "num"), (lambda: tmdopt.roads.profiles.spatial_profile(0, ROAD, dx=-1.0), "dx")],
    "harmonics": [(lambda: tmdopt.roads.profiles.harmonics(ROAD, length=-1.0), "length"), (lambda: tmdopt.roads.profiles.harmonics(RoadPSD([1e-4], 20.0)), "road.gd0")],
    "ISO8608": [(lambda: tmdopt.ISO8608("Z", 20.0), "road_class"), (lambda: tmdopt.ISO8608("C", 20.0, waviness="2"), "waviness"),
                (lambda: tmdopt.ISO8608("C", None), "speed"), (lambda: tmdopt.ISO8608(3, 20.0), "road_class"),
                (lambda: tmdopt.ISO8608("C", 20.0, bound="x"), "bound")],
    "QuarterCar": [(lambda: QuarterCar(mb="332").check(), "QuarterCar.mb"), (lambda: QuarterCar(kt=[1.0]).check(), "QuarterCar.kt"),
                   (lambda: QuarterCar(ct=-1.0).check(), "QuarterCar.ct")],
    "TMD": [(lambda: TMD(1.0, None, 1.0).check(), "TMD.k"), (lambda: TMD(1.0, 1.0, 1j).check(), "TMD.c")],
    "RoadPSD": [(lambda: RoadPSD([1e-4], 20.0).check(), "road.gd0"), (lambda: RoadPSD(1e-4, 0.0).check(), "road.speed")],
    "Sine": [(lambda: Sine("a").check(), "sine.amplitude"), (lambda: Sine(0.1, -2.0).check(), "sine.freq")],
    "SDOF": [(lambda: tmdopt.SDOF(m="1").check(), "SDOF.m")],
    "Seat": [(lambda: Seat(-1.0, 1.0, 1.0).check(), "Seat.m")],
    "NonlinearSpring": [(lambda: NonlinearSpring(gap=0.0).check(), "spring.gap"), (lambda: NonlinearSpring(k3="1").check(), "spring.k3")],
    "Constraint": [(lambda: Constraint("x").check(), "metric"), (lambda: Constraint("sws", -1.0).check(), "bound")],
    "tmd_from_ratios": [(lambda: tmdopt.tmd_from_ratios(-0.2, 1.0, 0.1, 332.0, 25000.0), "mu"),
                        (lambda: tmdopt.tmd_from_ratios(0.2, 1.0, np.nan, 332.0, 25000.0), "zeta"),
                        (lambda: tmdopt.tmd_from_ratios(0.2, 1.0, 0.1, 0.0, 25000.0), "m_primary"),
                        (lambda: tmdopt.tmd_from_ratios(0.2, 1.0, 0.1, 332.0, "1"), "k_primary")],
    "paper_k_tmd": [(lambda: tmdopt.models.formulas.paper_k_tmd(np.nan, 25000.0), "mu"), (lambda: tmdopt.models.formulas.paper_k_tmd(0.2, -1.0), "ks")],
    "paper_tmd": [(lambda: tmdopt.paper_tmd(0.0), "mu"), (lambda: tmdopt.paper_tmd(0.2, delta=np.inf), "delta"),
                  (lambda: tmdopt.paper_tmd(0.2, car=(1, 2)), "car")],
    "warburton_h2_force": [(lambda: tmdopt.warburton_h2_force(-1.0), "mu")],
    "den_hartog": [(lambda: tmdopt.den_hartog("0.1"), "mu")],
    "optimize": [(lambda: tmdopt.optimize(seed=1.5), "seed"), (lambda: tmdopt.optimize(starts=True), "starts"),
                 (lambda: tmdopt.optimize(np.nan, HC), "mu"), (lambda: tmdopt.optimize(0.1, HC, tune=("foo",)), "foo"),
                 (lambda: tmdopt.optimize(0.0, HC), "mu"),
                 (lambda: tmdopt.optimize(starts=10**9), "starts"), (lambda: tmdopt.optimize(bounds={"k_tmd": 5.0}), "bounds"),
                 (lambda: tmdopt.optimize(x0=np.zeros((0, 2))), "x0"), (lambda: tmdopt.optimize(constraints=(1.0,)), "constraints"),
                 (lambda: tmdopt.optimize(bounds={"ks": (1e4, 2e4)}), "bounds['ks']"),
                 (lambda: tmdopt.optimize(car=CAR._replace(ks=np.array([2e4, 3e4]))), "car.ks"),
                 (lambda: tmdopt.optimize(road=ISO8608("C", np.array([10.0, 20.0]))), "road.speed"),
                 (lambda: tmdopt.optimize(objective="acc=1e308,sws=1e308"), "MAX_WEIGHT"),
                 (lambda: tmdopt.optimize(road=ROAD._replace(speed="20")), "road.speed"),
                 (lambda: tmdopt.optimize(mu="x"), "mu"),
                 (lambda: tmdopt.optimize(road=tmdopt.sampled_profile(np.zeros(100), 0.01),
                                          bounds={"k_tmd": (1e6, 2e6), "c_tmd": (10.0, 100.0)}), "dt"),
                 (lambda: tmdopt.optimize(road=tmdopt.sampled_profile(np.zeros(100), 1e-3),
                                          bounds={"k_tmd": None, "c_tmd": (10.0, 100.0)}), "bounds")],
    "problem_of": [(lambda: tmdopt.tuning.optimize.problem_of(tmd=(1, 2, 3)), "tmd"), (lambda: tmdopt.tuning.optimize.problem_of(car=None, mu=-1), "mu"),
                   (lambda: tmdopt.tuning.optimize.problem_of(family="half_car", mu=-0.1), "mu"), (lambda: tmdopt.tuning.optimize.problem_of(car="x"), "car"),
                   (lambda: tmdopt.tuning.optimize.problem_of(family="half_car", starts=0), "starts"), (lambda: tmdopt.tuning.optimize.problem_of(family="full"), "model")],
    "robust_optimize": [(lambda: tmdopt.robust_optimize(masses=[]), "masses"), (lambda: tmdopt.robust_optimize(mode="x"), "mode"),
                        (lambda: tmdopt.robust_optimize(pweights="a"), "pweights"),
                        (lambda: tmdopt.robust_optimize(parameters={"k_tmd": [1.0]}), "parameters: 'k_tmd' is tuned"),
                        (lambda: tmdopt.robust_optimize(parameters={"kx": [1.0]}), "parameters: 'kx'"),
                        (lambda: tmdopt.robust_optimize(parameters={"ks": [1.0, np.nan]}), "parameters['ks']"),
                        (lambda: tmdopt.robust_optimize(parameters={"ks": [1.0, 2.0], "cb": [1.0]}), "same number"),
                        (lambda: tmdopt.robust_optimize(masses=[300.0], parameters={"ks": [1.0]}), "masses or parameters"),
                        (lambda: tmdopt.robust_optimize(compare=[{"k_tmd": 1.0}]), "compare"),
                        (lambda: tmdopt.robust_optimize(compare=[{"k_tmd": -1.0, "c_tmd": 1.0}]), "compare['k_tmd']")],
    "parameter_samples": [(lambda: tmdopt.identification.uncertainty.parameter_samples(None), "source"),
                          (lambda: tmdopt.identification.uncertainty.parameter_samples(tmdopt.files.vehicles.load_vehicle()),
                           "no [identified] section"),
                          (lambda: tmdopt.identification.uncertainty.parameter_samples(None, n=0), "n")],
    "vehicle_file_text": [(lambda: tmdopt.files.write.vehicle_file_text("x", None), "car")],
    "likelihood": [(lambda: tmdopt.identification.spectral.likelihood(None, CAR), "log"),
                   (lambda: tmdopt.identification.spectral.likelihood(
                       tmdopt.identification.drive_log({"body_acc": np.sin(np.arange(4000.0))}, fs=200.0, speed=20.0,
                                                       sensors=tmdopt.models.families.QUARTER_CAR.sensors), CAR, ()),
                    "free")],
    "example_channels": [(lambda: tmdopt.identification.example.example_channels(duration=-1.0), "duration"),
                         (lambda: tmdopt.identification.example.example_channels(fs=0.0), "fs")],
    "detuning": [(lambda: tmdopt.studies.robust.detuning(CAR, None, ROAD), "tmds"), (lambda: tmdopt.studies.robust.detuning(CAR, [T], ROAD, masses=[]), "masses"),
                 (lambda: tmdopt.studies.robust.detuning(None, [T]), "car")],
    "payload_masses": [(lambda: tmdopt.studies.robust.payload_masses(CAR, 0.4), "payload"), (lambda: tmdopt.studies.robust.payload_masses(CAR, samples=2.0), "samples")],
    "quarter_car_start_points": [(lambda: tmdopt.models.families.quarter_car_start_points(10**9, CAR, 66.4, ("k_tmd",)), "starts"),
                     (lambda: tmdopt.models.families.quarter_car_start_points(4, CAR, 66.4, ("k_tmd",), seed=-1), "seed")],
    "parse_objective": [(lambda: tmdopt.tuning.spec.parse_objective("acc=1e308,sws=1e308"), "MAX_WEIGHT"), (lambda: tmdopt.tuning.spec.parse_objective({"x": 1}), "objective"),
                        (lambda: tmdopt.tuning.spec.parse_objective({"acc": -1}), "objective weight acc")],
    "parse_weights": [(lambda: tmdopt.tuning.spec.parse_weights("acc=x"), "objective weight"), (lambda: tmdopt.tuning.spec.parse_weights("foo"), "objective metric"),
                      (lambda: tmdopt.tuning.spec.parse_weights("acc=1,acc=2"), "given twice"), (lambda: tmdopt.tuning.spec.parse_weights("acc,ACC"), "given twice")],
    "parse_constraints": [(lambda: tmdopt.tuning.spec.parse_constraints([1.0]), "constraints"), (lambda: tmdopt.tuning.spec.parse_constraints("sws<x"), "constraint")],
    "canonical_tune": [(lambda: tmdopt.tuning.spec.canonical_tune("foo"), "tune"), (lambda: tmdopt.tuning.spec.canonical_tune(()), "tune")],
    "resolve_bounds": [(lambda: tmdopt.tuning.spec.resolve_bounds(5, ("k_tmd",), {"k_tmd": (1.0, 2.0)}), "bounds"),
                       (lambda: tmdopt.tuning.spec.resolve_bounds({"k_tmd": (2.0, 1.0)}, ("k_tmd",), {"k_tmd": (1.0, 2.0)}), "bounds['k_tmd']")],
    "excitation_of": [(lambda: tmdopt.models.plant.excitation_of(None), "road"), (lambda: tmdopt.models.plant.excitation_of(X), "road")],
    "spectral_band": [(lambda: tmdopt.models.plant.spectral_band(ROAD, (1.0, np.inf)), "band"), (lambda: tmdopt.models.plant.spectral_band(ROAD, (-1.0, 2.0)), "band")],
    "check_profile_step": [(lambda: tmdopt.tuning.problem.check_profile_step(tmdopt.models.plant.quarter_car_plant(True), dict(tmdopt.models.quarter_car.quarter_car_params(CAR, T)),
                                                              ("k_tmd",), {"k_tmd": None}, np.ones((1, 1)), 1e-3), "bounds")],
    "metrics_of": [(lambda: tmdopt.metrics_of(CAR, T, None), "road"), (lambda: tmdopt.metrics_of(CAR, 5, ROAD), "tmd"),
                   (lambda: tmdopt.metrics_of(CAR, T, PROF, wk=True), "wk_acc")],
    "solve": [(lambda: tmdopt.tuning.problem.solve(tmdopt.tuning.optimize.problem_of(starts=1)[0], options=None), "options")],
    "weighted_sum_front": [(lambda: tmdopt.studies.pareto.weighted_sum_front([]), "weights")],
    "epsilon_front": [(lambda: tmdopt.epsilon_front([]), "eps")],
    "nondominated": [(lambda: tmdopt.studies.pareto.nondominated("x"), "points"), (lambda: tmdopt.studies.pareto.nondominated(np.zeros((10**5, 2))), "MAX_FRONT_POINTS")],
    "harmonic_optimize": [(lambda: tmdopt.harmonic_optimize(objective="x"), "objective")],
    "peak_response": [(lambda: tmdopt.studies.harmonic.peak_response(CAR, T, output="x"), "output"), (lambda: tmdopt.studies.harmonic.peak_response(CAR, T, num=10**9), "MAX_POINTS"),
                      (lambda: tmdopt.studies.harmonic.peak_response(None, T), "car"), (lambda: tmdopt.studies.harmonic.peak_response(CAR, T, f_max=np.inf), "f_max")],
    "response_at": [(lambda: tmdopt.studies.harmonic.response_at(CAR, T, -1.0), "freq_hz")],
    "sine_story": [(lambda: tmdopt.studies.harmonic.sine_story(CAR, {"a": T}, duration=-1.0), "duration")],
    "baselines": [(lambda: tmdopt.baselines(which="x"), "baseline")],
    "parse_baselines": [(lambda: tmdopt.devices.baselines.parse_baselines("x"), "baseline")],
    "without_stroke": [(lambda: tmdopt.devices.baselines.without_stroke("x"), "objective metric")],
    "sweep": [(lambda: tmdopt.sweep(CAR, T, [1.0], ROAD, metric="x"), "metric")],
    "wk_metrics": [(lambda: tmdopt.wk_metrics(CAR, T, Sine()), "road")],
    "seat_metrics": [(lambda: tmdopt.seat_metrics(CAR, T, Seat(-1.0, 1.0, 1.0), ROAD), "Seat.m")],
    "two_tmd_metrics": [(lambda: tmdopt.models.presets.two_tmd_metrics(CAR, T, TMD(-1.0, 1.0, 1.0), ROAD), "TMD.m")],
    "wheel_tmd_metrics": [(lambda: tmdopt.models.presets.wheel_tmd_metrics(CAR, TMD(-1.0, 1.0, 1.0), ROAD), "TMD.m")],
    "road_rms": [(lambda: tmdopt.models.presets.road_rms(tmdopt.models.quarter_car.quarter_car_model(False), dict(CAR._asdict(), mb=-1.0),
                                          tmdopt.models.quarter_car.quarter_car_outputs(False), ROAD), "mb")],
    "comfort_label": [(lambda: tmdopt.comfort_label(-1.0), "aw")],
    "wk_magnitude": [(lambda: tmdopt.models.comfort.wk_magnitude([-1.0]), "freqs")],
    "wk_filter": [(lambda: tmdopt.models.comfort.wk_filter(X, -1.0), "dt")],
    "weighted_rms": [(lambda: tmdopt.models.comfort.weighted_rms(X, 1e-3, discard=-1.0), "discard")],
    "wk_road_response": [(lambda: tmdopt.models.comfort.wk_road_response(CAR, T, X, -1.0), "dt")],
    "welch": [(lambda: tmdopt.welch(X, -1.0), "fs")],
    "history_psd": [(lambda: tmdopt.history_psd(tmdopt.Metrics(X, X, X), -1.0), "dt")],
    "check_options": [(lambda: tmdopt.systems.discretization.check_options(1e-3, 100, 0.0, "x", 1, 1), "method"),
                      (lambda: tmdopt.systems.discretization.check_options(1e-3, 100, 0.0, "scan", 1.5, 1), "block")],
    "check_output_size": [(lambda: tmdopt.systems.discretization.check_output_size((10**6,), 10**6, 3, True), "MAX_OUTPUT")],
    "check_dt": [(lambda: tmdopt.systems.discretization.check_dt(tmdopt.models.quarter_car.quarter_car_state_matrix, (CAR, T), 1.0), "dt")],
    "check_design": [(lambda: tmdopt.models.quarter_car.check_design(CAR, None, tmd_required=True), "tmd"), (lambda: tmdopt.models.quarter_car.check_design("car", None), "car")],
    "grid_shape": [(lambda: tmdopt.systems.discretization.grid_shape((T._replace(k=np.ones(3)),), 0, np.zeros((2, 10)), 1), "batch")],
    "road_samples": [(lambda: tmdopt.systems.discretization.road_samples(ROAD, None, None), "road"), (lambda: tmdopt.systems.discretization.road_samples(Sine(), None, None), "duration"),
                     (lambda: tmdopt.systems.discretization.road_samples({"x0": X}, None, None), "road")],
    "attach_tmd": [(lambda: tmdopt.models.quarter_car.attach_tmd(tmdopt.models.quarter_car.quarter_car_model(False), "nowhere"), "host")],
    "sdof_model": [(lambda: tmdopt.models.quarter_car.sdof_model("x"), "excitation")],
    "Plant": [(lambda: tmdopt.models.plant.Plant(tmdopt.models.quarter_car.quarter_car_model(False), (tmdopt.acc("body"),), ("x",)), "names")],
    "Model": [(lambda: tmdopt.Model(masses=(tmdopt.Mass("a", "m"),), springs=(tmdopt.Spring("s", "a", "nowhere", "k"),)), "nowhere")],
    "prepare": [(lambda: tmdopt.tuning.problem.prepare(tmdopt.models.plant.quarter_car_plant(False), dict(CAR._asdict()), ROAD, reference=tmdopt.models.plant.quarter_car_plant(False),
                                        reference_params=dict(CAR._asdict()), tune=("foo",), defaults={}, x0=[[1.0]]), "foo")],
    # half car (half_car.py, half_car_tuning.py)
    "HalfCar": [(lambda: tmdopt.HalfCar(mb="1").check(), "HalfCar.mb"), (lambda: tmdopt.HalfCar(a=-1.0).check(), "HalfCar.a"),
                (lambda: tmdopt.HalfCar(x_seat=np.nan).check(), "HalfCar.x_seat")],
    "HalfCarTMD": [(lambda: tmdopt.HalfCarTMD(-1.0, 1.0, 1.0).check(), "TMD.m"),
                   (lambda: tmdopt.HalfCarTMD(1.0, 1.0, 1.0, np.nan).check(), "HalfCarTMD.s")],
    "half_car_metrics": [(lambda: tmdopt.half_car_metrics(None, ROAD), "car"), (lambda: tmdopt.half_car_metrics(HC._replace(mb=-1.0), ROAD), "HalfCar.mb"),
                         (lambda: tmdopt.half_car_metrics(HC, ROAD, tmds=(T,)), "tmds"), (lambda: tmdopt.half_car_metrics(HC, None), "road"),
                         (lambda: tmdopt.half_car_metrics(HC, Sine(), speed=-1.0), "speed"),
                         (lambda: tmdopt.half_car_metrics(HC, ROAD, speed=np.nan), "speed"),
                         (lambda: tmdopt.half_car_metrics(HC, ISO8608("C", 20.0, waviness=2.5), band="x"), "band")],
    # full car (full_car.py)
    "FullCar": [(lambda: tmdopt.FullCar(ix=-1.0).check(), "FullCar.ix"), (lambda: tmdopt.FullCar(kt_rear=0.0).heave_equivalent(), "FullCar.kt_rear"), (lambda: tmdopt.FullCar(track_front=0.0).check(), "FullCar.track_front"),
                (lambda: tmdopt.FullCar(arb_rear=np.nan).check(), "FullCar.arb_rear"), (lambda: tmdopt.FullCar(y_seat=5.0).check(), "seat at")],
    "FullCarTMD": [(lambda: tmdopt.FullCarTMD(-1.0, 1.0, 1.0).check(), "FullCarTMD.m"),
                   (lambda: tmdopt.FullCarTMD(1.0, 1.0, 1.0, 0.0, np.inf).check(), "FullCarTMD.y")],
    "full_car_metrics": [(lambda: tmdopt.full_car_metrics(None, ROAD), "car"), (lambda: tmdopt.full_car_metrics(FC, None), "road"),
                         (lambda: tmdopt.full_car_metrics(FC, ROAD, tmds=(T,)), "tmds"),
                         (lambda: tmdopt.full_car_metrics(FC, ROAD, tmdopt.FullCarTMD(10.0, 1e3, 50.0, 9.0, 0.0)), "tmd at"),
                         (lambda: tmdopt.full_car_metrics(FC, Sine(), speed=-1.0), "speed"),
                         (lambda: tmdopt.full_car_metrics(FC, ROAD, mode="x"), "mode"),
                         (lambda: tmdopt.full_car_metrics(FC, ROAD, wk="x"), "wk")],
    "half_car_params": [(lambda: tmdopt.models.half_car.half_car_params(CAR), "car"), (lambda: tmdopt.models.half_car.half_car_params(HC, tmds=[HT, HT, HT]), "tmds"),
                        (lambda: tmdopt.models.half_car.half_car_params(HC, tmds=(HT._replace(k=np.nan),)), "TMD.k")],
    "half_car_simulate": [(lambda: tmdopt.models.half_car.half_car_simulate(HC, np.zeros(100), 20.0), "profile"),
                          (lambda: tmdopt.models.half_car.half_car_simulate(HC, PROF, -1.0), "speed"), (lambda: tmdopt.models.half_car.half_car_simulate(None, PROF, 20.0), "car"),
                          (lambda: tmdopt.models.half_car.half_car_simulate(HC, PROF, 20.0, history="x"), "history")],
    "speed_sweep": [(lambda: tmdopt.tuning.optimize.speed_sweep([-1.0], car=HC), "speeds"), (lambda: tmdopt.tuning.optimize.speed_sweep("x", car=HC), "speeds"),
                    (lambda: tmdopt.tuning.optimize.speed_sweep([10.0], car=HC, road_class="Z"), "road_class")],
    "half_car_start_points": [(lambda: tmdopt.models.families.half_car_start_points(10**9, HC, 66.4, ("k_tmd",)), "MAX_POINTS"),
                              (lambda: tmdopt.models.families.half_car_start_points(4, HC, -1.0, ("k_tmd",)), "m_tmd")],
    "half_car_default_bounds": [(lambda: tmdopt.models.families.half_car_default_bounds(HC, -1.0), "m_tmd"), (lambda: tmdopt.models.families.half_car_default_bounds(None, 1.0), "car")],
    "heave_equivalent": [(lambda: tmdopt.models.families.heave_equivalent(CAR), "car"), (lambda: tmdopt.models.families.heave_equivalent(HC._replace(b=0.0)), "HalfCar.b")],
    "family_of": [(lambda: tmdopt.models.families.family_of(3.0), "car"), (lambda: tmdopt.models.families.family_of("tricycle"), "model")],
    "half_car_model": [(lambda: tmdopt.models.half_car.half_car_model(3), "n_tmd")],
    "half_car_outputs": [(lambda: tmdopt.models.half_car.half_car_outputs(-1), "n_tmd")],
    "half_car_plant": [(lambda: tmdopt.models.half_car.half_car_plant(1.5), "n_tmd")],
    # baselines of any family (devices/baselines.py)
    "baseline_names": [(lambda: tmdopt.devices.baselines.baseline_names(3.0), "car")],
    "baseline_labels": [(lambda: tmdopt.devices.baselines.baseline_labels("tricycle"), "model")],
    "check_baseline_road": [(lambda: tmdopt.devices.baselines.check_baseline_road(HC, Sine()), "road"),
                            (lambda: tmdopt.devices.baselines.check_baseline_road(3.0, ROAD), "car")],
    "device_names": [(lambda: tmdopt.devices.catalog.device_names(3.0), "car")],
    "device_of": [(lambda: tmdopt.devices.catalog.device_of("rigid", HC), "name")],
    "state_feedback": [(lambda: tmdopt.devices.lq.state_feedback(None), "result")],
    "plant_of": [(lambda: tmdopt.tuning.optimize.plant_of(None), "design")],
    "baselines_json": [(lambda: tmdopt.reports.report.baselines_json({"a": 1}, ()), "baseline")],
    "vehicle_car": [(lambda: tmdopt.files.vehicles.vehicle_car(CAR, tmdopt.HalfCar), "vehicle")],
    "half_car_device_bounds": [(lambda: tmdopt.models.half_car_devices.half_car_device_bounds("rigid", HC), "name"),
                               (lambda: tmdopt.models.half_car_devices.half_car_device_bounds("tmdi", HC, m_tmd=-1.0), "m_tmd"), (lambda: tmdopt.models.half_car_devices.half_car_device_bounds("isd", CAR), "car")],
    "half_car_device_model": [(lambda: tmdopt.models.half_car_devices.half_car_device_model("rigid"), "name"), (lambda: tmdopt.models.half_car_devices.half_car_device_model([1]), "name")],
    "half_car_device_plant": [(lambda: tmdopt.models.half_car_devices.half_car_device_plant(None), "name")],
    # (half_car_device_params: a TMD only for the TMDI)
    "half_car_device_params": [(lambda: tmdopt.models.half_car_devices.half_car_device_params("isd", None), "car"),
                               (lambda: tmdopt.models.half_car_devices.half_car_device_params("isd", HC, b_tmdi=1.0), "b_tmdi"),
                               (lambda: tmdopt.models.half_car_devices.half_car_device_params("isd", HC, b_isd_front="x"), "b_isd_front"),
                               (lambda: tmdopt.models.half_car_devices.half_car_device_params("isd", HC, HT), "tmd"),
                               (lambda: tmdopt.models.half_car_devices.half_car_device_params("tmdi", HC, T), "tmd")],
    "half_car_lq_params": [(lambda: tmdopt.models.half_car_devices.half_car_lq_params(HC, {"acc": 1.0}), "reference"),
                           (lambda: tmdopt.models.half_car_devices.half_car_lq_params(HC, dict.fromkeys(("seat_acc", "pitch_acc", "sws_front", "sws_rear", "dtl_front", "dtl_rear"), 1.0), q_dtl_rear=np.nan), "q_dtl_rear"),
                           (lambda: tmdopt.models.half_car_devices.half_car_lq_params(None, dict.fromkeys(("seat_acc", "pitch_acc", "sws_front", "sws_rear", "dtl_front", "dtl_rear"), 1.0)), "car")],
    "full_car_device_bounds": [(lambda: tmdopt.models.full_car_devices.full_car_device_bounds("rigid", FC), "name"),
                               (lambda: tmdopt.models.full_car_devices.full_car_device_bounds("tmdi", FC, m_tmd=-1.0), "m_tmd"),
                               (lambda: tmdopt.models.full_car_devices.full_car_device_bounds("isd", HC), "car")],
    "full_car_device_model": [(lambda: tmdopt.models.full_car_devices.full_car_device_model("rigid"), "name")],
    "full_car_device_plant": [(lambda: tmdopt.models.full_car_devices.full_car_device_plant(None), "name")],
    "full_car_device_params": [(lambda: tmdopt.models.full_car_devices.full_car_device_params("isd", HC), "car"),
                               (lambda: tmdopt.models.full_car_devices.full_car_device_params("isd", FC, b_tmdi=1.0), "b_tmdi"),
                               (lambda: tmdopt.models.full_car_devices.full_car_device_params("skyhook", FC, c_sky_rear="x"), "c_sky_rear"),
                               (lambda: tmdopt.models.full_car_devices.full_car_device_params("tmdi", FC, HT), "tmd")],
    "full_car_lq_params": [(lambda: tmdopt.models.full_car_devices.full_car_lq_params(FC, {"seat_acc": 1.0}), "reference"),
                           (lambda: tmdopt.models.full_car_devices.full_car_lq_params(FC, dict.fromkeys(_FC_LQ_REFS, 1.0), q_force=np.nan), "q_force"),
                           (lambda: tmdopt.models.full_car_devices.full_car_lq_params(FC, dict(dict.fromkeys(_FC_LQ_REFS, 1.0), roll_acc=0.0)), "roll_acc")],
    "feasible_against": [(lambda: tmdopt.tuning.optimize.feasible_against(None, ()), "design"), (lambda: tmdopt.tuning.optimize.feasible_against({}, [("sws", 1.0)]), "constraints")],
    "constraint_margins": [(lambda: tmdopt.tuning.spec.constraint_margins([1.0], ()), "metrics"), (lambda: tmdopt.tuning.spec.constraint_margins({}, [("sws", 1.0)]), "constraints"),
                           (lambda: tmdopt.tuning.spec.constraint_margins({}, (), tol=-1e-6), "tol"), (lambda: tmdopt.tuning.spec.constraint_margins({}, (), tol=np.nan), "tol")],
    "parse_names": [(lambda: tmdopt.devices.baselines.parse_names("c", ("a", "b"), "things"), "things"), (lambda: tmdopt.devices.baselines.parse_names(3, ("a",)), "baselines")],
    # measured profiles (measured.py)
    "measured_profile": [(lambda: tmdopt.measured_profile(_D, _D[:-1]), "elevation"), (lambda: tmdopt.measured_profile(_D[::-1], _D), "distance"),
                         (lambda: tmdopt.measured_profile(_D, _D, units="x"), "units"), (lambda: tmdopt.measured_profile(_D, _D + np.nan), "elevation")],
    "load_profile": [(lambda: tmdopt.load_profile("/nonexistent/x.csv"), "/nonexistent/x.csv: no such file"), (lambda: tmdopt.load_profile(5), "path"),
                     (lambda: tmdopt.load_profile("/nonexistent/x.csv", units="furlong"), "units")],
    "profile_psd": [(lambda: tmdopt.profile_psd(None), "profile"), (lambda: tmdopt.profile_psd(MP, band=(np.nan, 1.0)), "band"),
                    (lambda: tmdopt.profile_psd(MP, segment=-1.0), "segment")],
    "fit_iso8608": [(lambda: tmdopt.fit_iso8608(None), "psd"), (lambda: tmdopt.fit_iso8608(MPSD, band=(1.0, 0.1)), "band"),
                    (lambda: tmdopt.fit_iso8608(MPSD, waviness=np.nan), "waviness")],
    "time_profile": [(lambda: tmdopt.roads.measured.time_profile(MP, -1.0), "speed"), (lambda: tmdopt.roads.measured.time_profile(MP, 20.0, dt=np.nan), "dt"),
                     (lambda: tmdopt.roads.measured.time_profile(None, 20.0), "profile")],
    "third_octave": [(lambda: tmdopt.roads.measured.third_octave([1.0, 2.0], [1.0]), "psd"), (lambda: tmdopt.roads.measured.third_octave("x", [1.0]), "n")],
    "plot_profile_psd": [(lambda: tmdopt.roads.measured.plot_profile_psd("unused.png", None), "psd"), (lambda: tmdopt.roads.measured.plot_profile_psd(5, MPSD), "path")],
    # vehicle files (vehicles.py)
    "load_vehicle": [(lambda: tmdopt.load_vehicle("no_such_car"), "no_such_car"), (lambda: tmdopt.load_vehicle(5), "name_or_path"),
                     (lambda: tmdopt.load_vehicle("paper_car", overrides=("car.mb=-1",)), "car.mb")],
    "parse_vehicle": [(lambda: tmdopt.files.vehicles.parse_vehicle("x"), "data"),
                      (lambda: tmdopt.files.vehicles.parse_vehicle(dict(_VEHICLE, car=dict(_VEHICLE["car"], mb=-1.0))), "car.mb"),
                      (lambda: tmdopt.files.vehicles.parse_vehicle(dict(_VEHICLE, car=dict(_VEHICLE["car"], mb="heavy"))), "car.mb")],
    "apply_overrides": [(lambda: tmdopt.files.vehicles.apply_overrides({}, ("nokey",)), "--set nokey"), (lambda: tmdopt.files.vehicles.apply_overrides("x", ()), "data"),
                        (lambda: tmdopt.files.vehicles.apply_overrides({}, 5), "overrides")],
    "vehicle_json": [(lambda: tmdopt.files.vehicles.vehicle_json(None), "vehicle")],
    "vehicle_text": [(lambda: tmdopt.files.vehicles.vehicle_text(CAR), "vehicle")],
    # LQ limit, devices, Riccati, semi-active (lq.py, devices.py, riccati.py, nonlinear.py)
    "lq_limit": [(lambda: tmdopt.lq_limit(starts=0), "starts"), (lambda: tmdopt.lq_limit(road=Sine()), "road"),
                 (lambda: tmdopt.lq_limit(car=CAR._replace(mb=-1.0)), "QuarterCar.mb"), (lambda: tmdopt.lq_limit(constraints=(1.0,)), "constraints")],
    "lq_params": [(lambda: tmdopt.models.quarter_car_devices.lq_params(CAR, {"acc": 1.0, "sws": 1.0, "dtl": 1.0}, q_sws=-1.0), "q_sws"),
                  (lambda: tmdopt.models.quarter_car_devices.lq_params(None, {}), "car"), (lambda: tmdopt.models.quarter_car_devices.lq_params(CAR, {}), "reference")],
    "tune_device": [(lambda: tmdopt.tune_device("nothing"), "name"), (lambda: tmdopt.tune_device("isd", mu=-1.0), "mu"),
                    (lambda: tmdopt.tune_device("isd", starts=0), "starts")],
    "device_params": [(lambda: tmdopt.models.quarter_car_devices.device_params("nothing", CAR), "name"),
                      (lambda: tmdopt.models.quarter_car_devices.device_params("tmdi", CAR, T._replace(m=np.nan)), "TMD.m"),
                      (lambda: tmdopt.models.quarter_car_devices.device_params("isd", CAR, T), "tmd"),
                      (lambda: tmdopt.models.quarter_car_devices.device_params("isd", CAR, b_isd="x"), "b_isd"),
                      (lambda: tmdopt.models.quarter_car_devices.device_params("isd", None), "car")],
    "device_bounds": [(lambda: tmdopt.models.quarter_car_devices.device_bounds("nothing", CAR, 1.0), "name"),
                      (lambda: tmdopt.models.quarter_car_devices.device_bounds("isd", CAR, -1.0), "m_tmd")],
    "device_model": [(lambda: tmdopt.models.quarter_car_devices.device_model("nothing"), "name")],
    "device_outputs": [(lambda: tmdopt.models.quarter_car_devices.device_outputs("nothing"), "name")],
    "device_plant": [(lambda: tmdopt.models.quarter_car_devices.device_plant(None), "name")],
    "solve_care": [(lambda: tmdopt.systems.riccati.solve_care(np.eye(2), np.ones((2, 1)), np.eye(2), -np.eye(1)), "R"),
                   (lambda: tmdopt.systems.riccati.solve_care(np.eye(2), np.ones((3, 1)), np.eye(2), np.eye(1)), "A"),
                   (lambda: tmdopt.systems.riccati.solve_care(np.eye(2) * np.nan, np.ones((2, 1)), np.eye(2), np.eye(1)), "A"),
                   (lambda: tmdopt.systems.riccati.solve_care(np.eye(2), "x", np.eye(2), np.eye(1)), "B")],
    "SemiActiveSkyhook": [(lambda: tmdopt.SemiActiveSkyhook(-1.0, 0.0, 1.0).check(), "law.c_sky"),
                          (lambda: tmdopt.SemiActiveSkyhook(1.0, 2.0, 1.0).check(), "law.c_max")],
    "simulate_semi_active": [(lambda: tmdopt.simulate_semi_active(CAR, T, X, (1, 2, 3), 1e-3), "law"),
                             (lambda: tmdopt.simulate_semi_active(CAR, T, X, LAW._replace(c_sky=-1.0), 1e-3), "law.c_sky"),
                             (lambda: tmdopt.simulate_semi_active(CAR, T, X, LAW, -1.0), "dt"),
                             (lambda: tmdopt.simulate_semi_active(CAR, T, X, LAW, 1e-3, substeps=0), "substeps")],
    # quarter-car helpers of models.py, problem.py, baselines.py, roads.py
    "invariant_points": [(lambda: tmdopt.models.quarter_car.invariant_points(None), "car"), (lambda: tmdopt.models.quarter_car.invariant_points(CAR._replace(mb=-1.0)), "QuarterCar.mb")],
    "iso_class": [(lambda: tmdopt.iso_class(-1.0), "gd0"), (lambda: tmdopt.iso_class("x"), "gd0"), (lambda: tmdopt.iso_class(np.nan), "gd0")],
    "share_of_limit": [(lambda: tmdopt.devices.baselines.share_of_limit("x", 1.0, 0.5), "passive"), (lambda: tmdopt.devices.baselines.share_of_limit(1.0, [0.8, 0.7], 0.5), "value"),
                       (lambda: tmdopt.devices.baselines.share_of_limit(1.0, 0.8, -0.5), "limit")],
    "tune_plant": [(lambda: tmdopt.tuning.optimize.tune_plant(None, QPARAMS, tune=("k_tmd",), bounds={"k_tmd": (1.0, 2.0)}), "plant"),
                   (lambda: tmdopt.tuning.optimize.tune_plant(QP, QPARAMS, tune=("k_tmd",), bounds={}), "k_tmd"),
                   (lambda: tmdopt.tuning.optimize.tune_plant(QP, QPARAMS, car=HC, tune=("k_tmd",), bounds={"k_tmd": (1.0, 2.0)}), "metric vocabulary"),
                   (lambda: tmdopt.tuning.optimize.tune_plant(QP, QPARAMS, ROAD, tune=("k_tmd",), bounds={"k_tmd": (1.0, 2.0)}, starts=0), "starts")],
    "box_start_points": [(lambda: tmdopt.tuning.starts.box_start_points(10**9, ("k",), {"k": (1.0, 2.0)}), "MAX_STARTS"),
                         (lambda: tmdopt.tuning.starts.box_start_points(4, ("k",), {}), "bounds"),
                         (lambda: tmdopt.tuning.starts.box_start_points(4, ("k",), {"k": (1.0, 2.0)}, seed=-1), "seed")],
    "halton": [(lambda: tmdopt.core.sequences.halton(-1, 2, 0), "n"), (lambda: tmdopt.core.sequences.halton(4, 17, 0), "dims"), (lambda: tmdopt.core.sequences.halton(4, 2, 1.5), "seed")],
    "road_transmissibility": [(lambda: tmdopt.models.plant.road_transmissibility(QP, QPARAMS, [-1.0]), "f"),
                              (lambda: tmdopt.models.plant.road_transmissibility(None, QPARAMS, [1.0]), "plant")],
}

_KERNEL = ("jit-level kernel: takes (possibly traced) arrays from the checked entry points and is documented as "
           "unchecked; validating traced values is impossible and concrete checks would cost per-call time")
_RECORD = "result / record NamedTuple built by tmdopt itself (its producers validate the inputs)"
_STATIC = "static problem structure (a jit cache key) built by prepare/front ends, which validate"
_BUILDER = "builder vocabulary (node / element names); validated when a Model or state space is built (see 'Model')"
_PURE = "a constant-like constructor without arguments to validate (or only booleans / node names checked by the builder)"

EXEMPT = {
    **{n: _KERNEL for n in (
        "astrom_integral", "gauss_solve", "log_abs_det", "safe_sqrt", "solve_lyapunov", "time_scale", "transfer_coefficients", "lagrangian",
        "line_search_step", "multiplier_update", "max_violation", "solve_one", "road_h2_squared", "road_rms_unchecked",
        "wk_metrics_unchecked", "wk_h2_squared", "expm", "discretize", "spectral_radius", "spectral_radius_bound",
        "quarter_car_state_matrix", "road_velocity", "batch_shape", "broadcast_map", "chunked_elementwise", "design_road_grid",
        "is_stable", "characteristic_polynomial", "hurwitz", "h2_squared", "freq_response", "wk", "metric_vector", "quarter_car_metric_vector", "weighted_h2_squared",
        "append_wk", "wk_state_space", "constrained_minimize", "valid_design", "empty_simulation", "mask_simulation",
        "quarter_car_params", "quarter_car_state_space", "sdof_params", "seat_params", "two_tmd_params", "wheel_tmd_params",
        "finalize", "pick_best", "metrics_dict", "design_of", "quarter_car_default_bounds", "result_of", "register", "at_bound", "distinct_optima",
        "plot_front", "seat_model", "seat_outputs", "two_tmd_model", "two_tmd_outputs",
        "wheel_tmd_model", "wheel_tmd_outputs",
        "solve_lyapunov_doubling", "solve_lyapunov_many", "delayed_h2_squared", "matrix_sign", "care_residual", "lq_gain",
        "lq_gain_of", "lq_closed_loop", "road_inputs", "delayed_profile", "half_car_lq_gain", "half_car_lq_closed_loop", "output_weighted_gain",
        "half_car_without_joint_positions", "full_car_lq_gain", "full_car_lq_closed_loop", "full_car_without_joint_positions")},
    **{n: _RECORD for n in (
        "Baseline", "Design", "Detuning", "Discrete", "Front", "Harmonics", "LineSearchStep", "LoopState", "Matrices", "Metrics",
        "MultiplierUpdate", "OptimizeResult", "PlacementMetrics", "Setup", "RobustResult", "SeatMetrics", "SimOutput",
        "Simulation", "Solution", "SolveResult", "TuningProblem", "TwoTMDMetrics", "WkMetrics", "Profile", "StateSpace",
        "SolverOptions", "WkParams",
        "Iso8608Fit", "MeasuredProfile", "Device", "Retune", "Active",
        "ProfilePSD", "Vehicle")},
    **{n: _STATIC for n in ("Structure", "RobustStructure", "HarmonicStructure")},
    **{n: _BUILDER for n in ("acc", "disp", "vel", "rel", "force", "Mass", "Spring", "Damper", "Force", "Output",
                             "Inerter", "Point", "RigidBody", "AntiRollBar")},
    **{n: _PURE for n in ("quarter_car_model", "quarter_car_outputs", "quarter_car_plant", "nonlinear_quarter_car_model",
                          "active_quarter_car_model", "lq_plant", "vehicle_names")},
}

BAD.update({
    "local_sweep": [(lambda: tmdopt.studies.cluster.local_sweep(tmdopt.studies.cluster.sweep_spec(2, 2, 2), processes=0), "processes"),
                    (lambda: tmdopt.studies.cluster.local_sweep(tmdopt.studies.cluster.sweep_spec(2, 2, 2), devices=1.5), "devices"),
                    (lambda: tmdopt.studies.cluster.local_sweep([1, 2]), "spec")],
    "sweep_spec": [(lambda: tmdopt.studies.cluster.sweep_spec(0, 2, 2), "n_designs"), (lambda: tmdopt.studies.cluster.sweep_spec(2, 2, 2, seed=-1), "seed")],
    "enable_compile_cache": [(lambda: tmdopt.enable_compile_cache(3), "path"), (lambda: tmdopt.enable_compile_cache(None, whole_programs=1), "whole_programs")],
    "cache_dir": [(lambda: tmdopt.core.compile_cache.cache_dir(3.0), "root")],
    "cached_executable": [(lambda: tmdopt.core.compile_cache.cached_executable(abs, "a b", "", (1.0,)), "name"),
                          (lambda: tmdopt.core.compile_cache.cached_executable(abs, "f", None, (1.0,)), "static_key"),
                          (lambda: tmdopt.core.compile_cache.cached_executable(abs, "f", "", (1.0,), path=3), "path")],
    "executable_key": [(lambda: tmdopt.core.compile_cache.executable_key("x/y", "", ()), "name"), (lambda: tmdopt.core.compile_cache.executable_key("f", 3, ()), "static_key")],
    "undetermined_names": [(lambda: tmdopt.tuning.undetermined.undetermined_names("ks", np.ones((2, 1)), np.ones(2), np.ones(2, bool), 0), "tune"),
                           (lambda: tmdopt.tuning.undetermined.undetermined_names(("ks",), np.ones((2, 2)), np.ones(2), np.ones(2, bool), 0), "x"),
                           (lambda: tmdopt.tuning.undetermined.undetermined_names(("ks",), np.ones((2, 1)), np.ones(3), np.ones(2, bool), 0), "f"),
                           (lambda: tmdopt.tuning.undetermined.undetermined_names(("ks",), np.ones((2, 1)), np.ones(2), np.ones(1, bool), 0), "ok"),
                           (lambda: tmdopt.tuning.undetermined.undetermined_names(("ks",), np.ones((2, 1)), np.ones(2), np.ones(2, bool), 2), "best"),
                           (lambda: tmdopt.tuning.undetermined.undetermined_names(("ks",), np.ones((2, 1)), np.ones(2), np.ones(2, bool), 0, rtol=-1.0), "rtol"),
                           (lambda: tmdopt.tuning.undetermined.undetermined_names(("ks",), np.ones((2, 1)), np.ones(2), np.ones(2, bool), 0, spread=0.5), "spread")],
})
EXEMPT.update({
    **{n: _KERNEL for n in ("road_is_stable", "road_transfer", "scalar_call", "host_caller", "sweep_of_spec", "without_joint_position",
                            "profile_step_limit")},
    "VerifiedFileCache": "the cache object JAX calls (get/put of its own keys), installed by enable_compile_cache",
    **{n: _PURE for n in ("cache_info", "cache_root", "cache_setting", "enable_for_cli", "enable_from_env", "forget_executables", "static_text", "status_text")},
})

CASES = [(name, i) for name, calls in BAD.items() for i in range(len(calls))]


def test_every_public_callable_is_covered():
    public = {n for n in tmdopt.__all__ if callable(getattr(tmdopt, n))}
    missing = sorted(public - set(BAD) - set(EXEMPT))
    assert not missing, f"public callables without a bad-input entry or a justified exemption: {missing}"
    assert not (set(BAD) & set(EXEMPT))
    # the table also covers public functions of the subpackages (tmdopt.tuning.problem.prepare, ...)
    import importlib
    import pkgutil

    modules = [importlib.import_module(m.name) for m in pkgutil.walk_packages(tmdopt.__path__, "tmdopt.")
               if not m.name.endswith("__main__") and m.name not in ("tmdopt.optimize", "tmdopt.road", "tmdopt.validate")]
    anywhere = {n for mod in modules for n in vars(mod) if not n.startswith("_")}
    assert set(BAD) | set(EXEMPT) <= public | anywhere, sorted((set(BAD) | set(EXEMPT)) - public - anywhere)


@pytest.mark.parametrize("name,i", CASES, ids=[f"{n}-{i}" for n, i in CASES])
def test_bad_argument_raises_value_error_naming_it(name, i):
    call, text = BAD[name][i]
    with pytest.raises(ValueError, match=re.escape(text)):
        call()


# ------------------------------------------------------------------ generic fuzz over the table's functions
GOOD = {"car": CAR, "tmd": T, "road": ROAD, "roads": ROAD, "sine": Sine(), "mu": 0.2, "designs": {"a": T}, "payloads": [1.0],
        "signal": np.zeros(300), "dt": 1e-3, "x": np.zeros(300), "fs": 1000.0, "freqs_hz": [1.0], "tmd1": T, "tmd2": T,
        "history": tmdopt.Metrics(np.zeros(300), np.zeros(300), np.zeros(300)), "road_velocity": np.zeros(300), "aw": 0.5,
        "seat": Seat.example(), "freq_hz": 2.0, "points": np.zeros((3, 2)), "text": "acc", "objective": "acc", "n": 4,
        "m_tmd": 66.4, "tune": ("k_tmd",), "tmds": [T]}
FUZZ_VALUES = (None, "x", 1j, [[1, 2], [3]], -1.0, np.nan, np.inf, True, {}, (), np.ones(3))
HEAVY = {"optimize", "robust_optimize", "baselines", "epsilon_front", "weighted_sum_front", "harmonic_optimize",
         "problem_of", "solve", "prepare", "sweep", "speed_sweep",
         "lq_limit", "tune_device", "tune_plant", "simulate_semi_active"}  # a bad value that is valid (a default) would start a solve


def _public(name: str):
    """The public callable ``name``: at the top level, else the one subpackage module that defines it."""
    import importlib
    import pkgutil

    if name in tmdopt.__all__:
        return getattr(tmdopt, name)
    found = {id(getattr(mod, name)): getattr(mod, name) for mod in (
        importlib.import_module(m.name) for m in pkgutil.walk_packages(tmdopt.__path__, "tmdopt.")
        if not m.name.endswith("__main__") and m.name not in ("tmdopt.optimize", "tmdopt.road", "tmdopt.validate"))
        if callable(getattr(mod, name, None))}
    assert len(found) == 1, f"{name}: {len(found)} definitions"
    return next(iter(found.values()))


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(set(BAD) - HEAVY))
def test_fuzz_one_bad_argument_never_gives_another_exception(name):
    """Each parameter with a known good value, replaced in turn by each of FUZZ_VALUES: the call either
    succeeds (the value happens to be valid) or raises ValueError; never TypeError, AttributeError, ..."""
    import inspect

    f = _public(name)
    try:
        params = [p for p in inspect.signature(f).parameters.values() if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    except (TypeError, ValueError):
        return
    required = [p for p in params if p.default is inspect.Parameter.empty]
    if any(p.name not in GOOD for p in required):
        return
    for p in params:
        if p.name not in GOOD:
            continue
        for bad in FUZZ_VALUES:
            kw = {q.name: GOOD[q.name] for q in required}
            kw[p.name] = bad
            try:
                f(**kw)
            except ValueError:
                pass
