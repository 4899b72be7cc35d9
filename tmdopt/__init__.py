"""tmdopt: differentiable quarter-car + tuned-mass-damper analysis and tuning in JAX.

Importing tmdopt enables float64 in JAX (see :mod:`tmdopt.config`, the one
place where that is set).

Quick start::

    import tmdopt
    car = tmdopt.QuarterCar.paper()
    tmd = tmdopt.paper_tmd(0.2, car)          # TMD(m=66.4, k≈3819, c≈100.7)
    road = tmdopt.ISO8608("C", speed=20.0)    # Gd(n0) = 256e-6 m³
    m = tmdopt.h2_metrics(car, tmd, road)     # Metrics(acc, sws, dtl): RMS in m/s², m, N
    p = tmdopt.h2_metrics(car, None, road)    # passive car
"""

from tmdopt import config  # noqa: F401  (must come first: enables float64)
from tmdopt.models.quarter_car import QuarterCar, SDOF, TMD
from tmdopt.models.half_car import half_car_metrics, HalfCar, HalfCarTMD
from tmdopt.models.full_car import full_car_metrics, FullCar, FullCarTMD
from tmdopt.models.presets import Seat, seat_metrics
from tmdopt.files.vehicles import load_vehicle, Vehicle, vehicle_names
from tmdopt.roads.psd import ISO8608, iso_class, RoadPSD, Sine
from tmdopt.roads.profiles import Profile, random_profile, sampled_profile, sine_profile
from tmdopt.roads.measured import fit_iso8608, load_profile, measured_profile, profile_psd
from tmdopt.roads.spectra import history_psd, welch
from tmdopt.models.analysis import (
    freq_response, h2_metrics, improvement, Metrics, output_psd, road_response, sine_metrics, spectral_metrics,
)
from tmdopt.models.comfort import comfort_label, wk_metrics
from tmdopt.models.formulas import den_hartog, paper_tmd, tmd_from_ratios, warburton_h2_force
from tmdopt.tuning.spec import Constraint
from tmdopt.tuning.solver import SolverOptions
from tmdopt.tuning.optimize import optimize, OptimizeResult
from tmdopt.models.plant import metrics_of
from tmdopt.devices.catalog import tune_device
from tmdopt.devices.lq import lq_limit
from tmdopt.devices.baselines import Baseline, baselines
from tmdopt.studies.robust import robust_optimize
from tmdopt.studies.pareto import epsilon_front
from tmdopt.studies.harmonic import harmonic_optimize
from tmdopt.studies.sweep import sweep
from tmdopt.models.simulate import simulate, Simulation
from tmdopt.systems.simulate import simulate_ss
from tmdopt.models.nonlinear import NonlinearSpring, SemiActiveSkyhook, simulate_nonlinear, simulate_semi_active
from tmdopt.systems.builder import (
    acc, AntiRollBar, Damper, disp, Force, force, Inerter, Mass, Model, Point, rel, RigidBody, Spring, StateSpace, vel,
)
from tmdopt.systems.h2 import h2_squared
from tmdopt.core.compile_cache import enable_compile_cache
from tmdopt.core.compile_cache import enable_from_env as _enable_from_env

__version__ = "0.1.0"

_enable_from_env()  # TMDOPT_CACHE=1: the persistent compilation cache for library use too (see tmdopt.core.compile_cache)

__all__ = [
    'acc', 'AntiRollBar', 'Baseline', 'baselines', 'comfort_label', 'Constraint', 'Damper', 'den_hartog', 'disp',
    'enable_compile_cache', 'epsilon_front', 'fit_iso8608', 'Force', 'force', 'freq_response', 'h2_metrics',
    'full_car_metrics', 'FullCar', 'FullCarTMD', 'h2_squared', 'half_car_metrics', 'HalfCar', 'HalfCarTMD',
    'harmonic_optimize', 'history_psd', 'improvement', 'Inerter', 'ISO8608', 'iso_class', 'load_profile',
    'load_vehicle', 'lq_limit', 'Mass', 'measured_profile', 'Metrics', 'metrics_of', 'Model', 'NonlinearSpring',
    'optimize', 'OptimizeResult', 'output_psd', 'paper_tmd', 'Point',
    'Profile', 'profile_psd', 'QuarterCar', 'random_profile', 'rel', 'RigidBody', 'road_response', 'RoadPSD',
    'robust_optimize', 'sampled_profile', 'SDOF', 'Seat', 'seat_metrics', 'SemiActiveSkyhook', 'simulate',
    'simulate_nonlinear', 'simulate_semi_active', 'simulate_ss', 'Simulation', 'Sine', 'sine_metrics',
    'sine_profile', 'SolverOptions', 'spectral_metrics', 'Spring', 'StateSpace', 'sweep', 'TMD',
    'tmd_from_ratios', 'tune_device', 'Vehicle', 'vehicle_names', 'vel', 'warburton_h2_force', 'welch',
    'wk_metrics',
]
