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
from tmdopt.models.analysis import (Metrics, freq_response, h2_metrics, improvement, output_psd, road_response,
    sine_metrics, spectral_metrics)
from tmdopt.core.batching import broadcast_map
from tmdopt.systems.builder import (
    GROUND, PITCH, ROAD, Damper, Force, Inerter, Mass, Model, Output, Point, RigidBody, Spring, StateSpace, acc, disp,
    force, rel, vel,
)
from tmdopt.systems.h2 import h2_squared, is_stable, solve_lyapunov
from tmdopt.models.quarter_car import (
    SDOF,
    TMD,
    QuarterCar,
    attach_tmd,
    quarter_car_model,
    quarter_car_outputs,
    quarter_car_params,
    quarter_car_state_space,
    sdof_model,
    sdof_params,
)
from tmdopt.roads.psd import ISO8608, ISO8608_GD0, RoadPSD, Sine, iso_class
from tmdopt.models.formulas import den_hartog, paper_k_tmd, paper_tmd, tmd_from_ratios, warburton_h2_force

import warnings as _warnings  # `python -m tmdopt.optimize` after the package imported it: runpy's harmless warning

_warnings.filterwarnings("ignore", message="'tmdopt.optimize' found in sys.modules", category=RuntimeWarning)
from tmdopt.tuning.optimize import (  # noqa: E402  (binds tmdopt.optimize to the function; the module stays in sys.modules)
    Constraint,
    Design,
    OptimizeResult,
    SolveResult,
    SolverOptions,
    constrained_minimize,
    optimize,
)
from tmdopt.models.comfort import (  # noqa: E402
    COMFORT_BANDS, WK, WkMetrics, WkParams, append_wk, comfort_label, weighted_h2_squared, weighted_rms, wk,
    wk_filter, wk_magnitude, wk_metrics, wk_road_response, wk_state_space,
)
from tmdopt.models.presets import (  # noqa: E402
    PlacementMetrics, Seat, SeatMetrics, TwoTMDMetrics, road_rms, seat_metrics, seat_model, seat_outputs,
    seat_params, two_tmd_metrics, two_tmd_model, two_tmd_outputs, two_tmd_params, wheel_tmd_metrics,
    wheel_tmd_model, wheel_tmd_outputs, wheel_tmd_params,
)
from tmdopt.studies.sweep import sweep  # noqa: E402
from tmdopt.systems.h2 import road_h2_squared, road_is_stable, road_transfer  # noqa: E402,F401
from tmdopt.roads.profiles import Harmonics, Profile, from_distance, harmonics, random_profile, sampled_profile, sine_profile, spatial_profile  # noqa: E402,F401
from tmdopt.models.simulate import SimOutput, Simulation, discretize, simulate, simulate_ss  # noqa: E402,F401  (tmdopt.simulate is the function; the module stays in sys.modules)
from tmdopt.models.nonlinear import NonlinearSpring, simulate_nonlinear  # noqa: E402,F401
from tmdopt.roads.spectra import history_psd, welch  # noqa: E402,F401
from tmdopt.studies.robust import Detuning, RobustResult, detuning, payload_masses, robust_optimize  # noqa: E402
from tmdopt.studies.pareto import Front, epsilon_front, nondominated, plot_front, weighted_sum_front  # noqa: E402
from tmdopt.studies.harmonic import harmonic_optimize, peak_response, response_at, sine_story  # noqa: E402

from tmdopt.tuning.optimize import at_bound, distinct_optima, feasible_against, metrics_of, result_of, status_text  # noqa: E402
from tmdopt.tuning.problem import (PASSIVE_CONSTRAINTS, VARIABLES, QuarterCarSetup, Solution, Structure,
    TuningProblem, canonical_tune, default_bounds, design_of, parse_constraints, parse_objective, parse_weights,
    pick_best, prepare, quarter_car_problem, resolve_bounds, solve, start_points, finalize)
from tmdopt.models.plant import (METRICS, SCALE_AS, UNITS, Plant, excitation_of, metric_vector, metrics_dict,
    quarter_car_plant, SPECTRAL_POINTS, spectral_band, quarter_car_metric_vector)
from tmdopt.tuning.solver import (  # noqa: E402
    FAST_COMPILE, LineSearchStep, LoopState, MultiplierUpdate, lagrangian, line_search_step, max_violation,
    multiplier_update, solve_one,
)
from tmdopt.devices.baselines import BASELINE_DESCRIPTIONS, BASELINE_LABELS, BASELINES, RETUNE, Baseline, baselines, parse_baselines, without_stroke  # noqa: E402
from tmdopt.systems.discretization import (MAX_EIG_DT, METHODS, Discrete, batch_shape, check_dt, check_options,
    design_road_grid, expm, road_samples, road_velocity, spectral_radius, spectral_radius_bound)
from tmdopt.models.quarter_car import quarter_car_state_matrix
from tmdopt.models.simulate import (  # noqa: E402
    COMPACT_BELOW, DEFAULT_BLOCK, DEFAULT_CHUNK, DEFAULT_GRAM_BLOCK, DEFAULT_GRAM_GROUP, DEFAULT_GROUP, SMALL_GRAM_BLOCK, SPLIT_FROM,
    SPLIT_THREADS,
)
from tmdopt.studies.sweep import SWEEP_METRICS  # noqa: E402
from tmdopt.studies.robust import PAYLOAD, RobustStructure  # noqa: E402
from tmdopt.studies.pareto import FRONT_METRICS  # noqa: E402
from tmdopt.studies.harmonic import OUTPUTS, HarmonicStructure  # noqa: E402
from tmdopt.core.batching import chunked_elementwise  # noqa: E402
from tmdopt.systems.h2 import astrom_integral, gauss_solve, safe_sqrt, time_scale, transfer_coefficients  # noqa: E402
from tmdopt.models.presets import road_rms_unchecked  # noqa: E402
from tmdopt.roads.psd import N0  # noqa: E402
from tmdopt.roads.profiles import DEFAULT_BAND, PAPER_LENGTH  # noqa: E402
from tmdopt.models.comfort import wk_h2_squared, wk_metrics_unchecked  # noqa: E402
from tmdopt.models.nonlinear import nonlinear_quarter_car_model  # noqa: E402
from tmdopt.systems.builder import Matrices  # noqa: E402
from tmdopt.files.vehicles import (  # noqa: E402
    SCHEMA_KEYS, Vehicle, apply_overrides, load_vehicle, parse_vehicle, vehicle_json, vehicle_names, vehicle_text,
)
from tmdopt.tuning.problem import constraint_margins, halton
from tmdopt.models.plant import delayed_profile, road_inputs  # noqa: E402
from tmdopt.systems.h2 import DOUBLINGS, delayed_h2_squared, solve_lyapunov_doubling, solve_lyapunov_many  # noqa: E402
from tmdopt.models.half_car import (  # noqa: E402
    HALF_CAR_METRICS, HALF_CAR_UNITS, HalfCar, HalfCarTMD, half_car_metrics, half_car_model, half_car_outputs,
    half_car_params, half_car_plant, half_car_simulate,
)
from tmdopt.tuning.half_car import (  # noqa: E402
    HALF_CAR_CONSTRAINTS, HALF_CAR_OPTIONS, HALF_CAR_VARIABLES, HalfCarDesign, HalfCarResult, HalfCarSetup, half_car_default_bounds,
    half_car_problem, half_car_speed_sweep, half_car_start_points, heave_equivalent, optimize_half_car,
)
from tmdopt.roads.measured import (  # noqa: E402
    MAX_SAMPLES, MIN_SAMPLES, Iso8608Fit, MeasuredProfile, ProfilePSD, fit_iso8608, load_profile, measured_profile, plot_profile_psd,
    profile_psd, third_octave, time_profile,
)

from tmdopt.systems.riccati import NEWTON_STEPS, SIGN_MAX_ITER, SIGN_TOL, care_residual, lq_gain, matrix_sign, solve_care  # noqa: E402
from tmdopt.devices.lq import LQ_BOUNDS, LQ_VARIABLES, LQResult, active_quarter_car_model, lq_closed_loop, lq_gain_of, lq_limit, lq_params, lq_plant, output_weighted_gain  # noqa: E402
from tmdopt.devices.catalog import (  # noqa: E402
    B_MIN, DEVICE_DESCRIPTIONS, DEVICE_LABELS, DEVICE_TUNE, DEVICES, device_bounds, device_model, device_outputs,
    device_params, device_plant, tune_device, without_joint_position,
)
from tmdopt.models.nonlinear import SemiActiveSkyhook, simulate_semi_active  # noqa: E402
from tmdopt.models.quarter_car import invariant_points  # noqa: E402
from tmdopt.tuning.problem import PlantResult, box_start_points, tune_plant
from tmdopt.models.plant import road_transmissibility  # noqa: E402
from tmdopt.tuning.problem import UNDETERMINED_RTOL, UNDETERMINED_SPREAD, undetermined_names  # noqa: E402
from tmdopt.devices.baselines import design_plant, parse_names, share_of_limit  # noqa: E402
from tmdopt.devices.half_car import (  # noqa: E402
    HALF_CAR_BASELINES, HALF_CAR_BASELINE_DESCRIPTIONS, HALF_CAR_BASELINE_LABELS, HALF_CAR_DEVICE_TUNE, HALF_CAR_LQ_BOUNDS, HALF_CAR_LQ_VARIABLES, HalfCarBaseline, LQ_BODY_CONSTRAINTS, SUSPENSION, half_car_baselines, half_car_baselines_json, half_car_device_bounds, half_car_feasible, half_car_device_model, half_car_device_params, half_car_device_plant, half_car_lq_closed_loop, half_car_lq_gain, half_car_lq_params, parse_half_car_baselines, half_car_without_joint_positions,
)

from tmdopt.models.analysis import MAX_POINTS  # noqa: E402
from tmdopt.models.quarter_car import check_design, valid_design  # noqa: E402
from tmdopt.systems.discretization import MIN_EIG_DT, MAX_OUTPUT, check_output_size, grid_shape  # noqa: E402
from tmdopt.models.simulate import empty_simulation, mask_simulation  # noqa: E402
from tmdopt.roads.profiles import MAX_SAMPLES  # noqa: E402
from tmdopt.models.nonlinear import MAX_SUBSTEPS  # noqa: E402
from tmdopt.tuning.problem import MAX_STARTS, MAX_WEIGHT, check_profile_step, profile_step_limit  # noqa: E402
from tmdopt.studies.robust import MAX_PAYLOAD_SAMPLES  # noqa: E402
from tmdopt.studies.pareto import MAX_FRONT_POINTS  # noqa: E402

__version__ = "0.1.0"

from tmdopt.core.compile_cache import (  # noqa: E402
    CACHE_DIR_ENV, CACHE_ENV, CACHE_MAGIC, CACHE_SUFFIX, VerifiedFileCache, cache_dir, cache_info, cache_root, cache_setting,
    enable_compile_cache, enable_for_cli, enable_from_env, EXECUTABLE_PREFIX, MAX_EXECUTABLES, cached_executable,
    executable_key, forget_executables, static_text,
)

from tmdopt.studies.cluster import SPEC_FIELDS, local_sweep, sweep_of_spec, sweep_spec  # noqa: E402
from tmdopt.core.dispatch import MAX_PACKED, host_caller, scalar_call  # noqa: E402

enable_from_env()  # TMDOPT_CACHE=1: the persistent compilation cache for library use too (see tmdopt.core.compile_cache)

__all__ = [
    'acc', 'active_quarter_car_model', 'append_wk', 'apply_overrides', 'astrom_integral', 'at_bound', 'attach_tmd',
    'B_MIN', 'Baseline', 'BASELINE_DESCRIPTIONS', 'BASELINE_LABELS', 'BASELINES', 'baselines', 'batch_shape',
    'box_start_points', 'broadcast_map', 'cache_dir', 'cached_executable', 'CACHE_DIR_ENV', 'CACHE_ENV', 'cache_info', 'CACHE_MAGIC',
    'cache_root', 'cache_setting', 'CACHE_SUFFIX', 'canonical_tune', 'care_residual', 'check_design', 'check_dt',
    'check_options', 'check_output_size', 'check_profile_step', 'chunked_elementwise', 'COMFORT_BANDS',
    'comfort_label', 'COMPACT_BELOW', 'constrained_minimize', 'Constraint', 'constraint_margins', 'Damper', 'DEFAULT_BAND', 'DEFAULT_BLOCK',
    'default_bounds', 'DEFAULT_CHUNK', 'DEFAULT_GRAM_BLOCK', 'DEFAULT_GRAM_GROUP', 'DEFAULT_GROUP',
    'delayed_h2_squared', 'delayed_profile', 'den_hartog', 'Design', 'design_of', 'design_plant', 'design_road_grid',
    'detuning', 'Detuning', 'device_bounds', 'DEVICE_DESCRIPTIONS', 'DEVICE_LABELS', 'device_model', 'device_outputs',
    'device_params', 'device_plant', 'DEVICE_TUNE', 'DEVICES', 'Discrete', 'discretize', 'disp', 'distinct_optima',
    'DOUBLINGS', 'empty_simulation', 'enable_compile_cache', 'enable_for_cli', 'enable_from_env', 'executable_key', 'EXECUTABLE_PREFIX', 'forget_executables', 'epsilon_front',
    'excitation_of', 'expm', 'FAST_COMPILE', 'feasible_against', 'finalize', 'fit_iso8608', 'force', 'Force',
    'freq_response', 'from_distance', 'Front', 'FRONT_METRICS', 'gauss_solve', 'grid_shape', 'GROUND', 'h2_metrics',
    'h2_squared', 'HALF_CAR_BASELINE_DESCRIPTIONS', 'HALF_CAR_BASELINE_LABELS', 'HALF_CAR_BASELINES',
    'half_car_baselines', 'half_car_baselines_json', 'half_car_feasible', 'HALF_CAR_CONSTRAINTS', 'half_car_default_bounds', 'half_car_device_bounds',
    'half_car_device_model', 'half_car_device_params', 'half_car_device_plant', 'HALF_CAR_DEVICE_TUNE',
    'HALF_CAR_LQ_BOUNDS', 'half_car_lq_closed_loop', 'half_car_lq_gain', 'half_car_lq_params', 'half_car_without_joint_positions',
    'HALF_CAR_LQ_VARIABLES', 'half_car_metrics', 'HALF_CAR_METRICS', 'half_car_model', 'HALF_CAR_OPTIONS',
    'half_car_outputs', 'half_car_params', 'half_car_plant', 'half_car_problem', 'half_car_simulate',
    'half_car_speed_sweep', 'half_car_start_points', 'HALF_CAR_UNITS', 'HALF_CAR_VARIABLES', 'HalfCar',
    'HalfCarBaseline', 'HalfCarDesign', 'HalfCarResult', 'HalfCarSetup', 'HalfCarTMD', 'halton', 'harmonic_optimize',
    'harmonics', 'Harmonics', 'HarmonicStructure', 'heave_equivalent', 'history_psd', 'improvement', 'Inerter',
    'invariant_points', 'is_stable', 'ISO8608', 'ISO8608_GD0', 'Iso8608Fit', 'iso_class', 'lagrangian',
    'line_search_step', 'LineSearchStep', 'load_profile', 'load_vehicle', 'local_sweep', 'LoopState',
    'LQ_BODY_CONSTRAINTS', 'LQ_BOUNDS', 'lq_closed_loop', 'lq_gain', 'lq_gain_of', 'lq_limit', 'lq_params',
    'lq_plant', 'LQ_VARIABLES', 'LQResult', 'mask_simulation', 'Mass', 'Matrices', 'matrix_sign', 'MAX_EIG_DT', 'MAX_EXECUTABLES',
    'MAX_FRONT_POINTS', 'MAX_OUTPUT', 'MAX_PACKED', 'MAX_PAYLOAD_SAMPLES', 'MAX_POINTS', 'MAX_SAMPLES', 'MAX_STARTS',
    'MAX_SUBSTEPS', 'max_violation', 'MAX_WEIGHT', 'measured_profile', 'MeasuredProfile', 'METHODS', 'metric_vector',
    'Metrics', 'METRICS', 'metrics_dict', 'metrics_of', 'MIN_EIG_DT', 'MIN_SAMPLES', 'Model', 'multiplier_update',
    'MultiplierUpdate', 'N0', 'NEWTON_STEPS', 'nondominated', 'nonlinear_quarter_car_model', 'NonlinearSpring',
    'optimize', 'optimize_half_car', 'OptimizeResult', 'Output', 'output_psd', 'output_weighted_gain', 'OUTPUTS', 'paper_k_tmd',
    'PAPER_LENGTH', 'paper_tmd', 'parse_baselines', 'parse_constraints', 'parse_half_car_baselines', 'parse_names',
    'parse_objective', 'parse_vehicle', 'parse_weights', 'PASSIVE_CONSTRAINTS', 'PAYLOAD', 'payload_masses',
    'peak_response', 'pick_best', 'PITCH', 'PlacementMetrics', 'Plant', 'PlantResult', 'plot_front',
    'plot_profile_psd', 'Point', 'prepare', 'Profile', 'profile_psd', 'profile_step_limit', 'ProfilePSD',
    'quarter_car_metric_vector', 'quarter_car_model', 'quarter_car_outputs', 'quarter_car_params',
    'quarter_car_plant', 'quarter_car_problem', 'quarter_car_state_matrix', 'quarter_car_state_space', 'QuarterCar',
    'QuarterCarSetup', 'random_profile', 'rel', 'resolve_bounds', 'response_at', 'result_of', 'RETUNE', 'RigidBody',
    'ROAD', 'road_h2_squared', 'road_inputs', 'road_is_stable', 'road_response', 'road_rms', 'road_rms_unchecked',
    'road_samples', 'road_transfer', 'road_transmissibility', 'road_velocity', 'RoadPSD', 'robust_optimize',
    'RobustResult', 'RobustStructure', 'safe_sqrt', 'sampled_profile', 'scalar_call', 'host_caller', 'SCALE_AS', 'SCHEMA_KEYS',
    'SDOF', 'sdof_model', 'sdof_params', 'Seat', 'seat_metrics', 'seat_model', 'seat_outputs', 'seat_params',
    'SeatMetrics', 'SemiActiveSkyhook', 'share_of_limit', 'SIGN_MAX_ITER', 'SIGN_TOL', 'SimOutput', 'simulate',
    'simulate_nonlinear', 'simulate_semi_active', 'simulate_ss', 'Simulation', 'Sine', 'sine_metrics', 'sine_profile',
    'sine_story', 'SMALL_GRAM_BLOCK', 'Solution', 'solve', 'solve_care', 'solve_lyapunov', 'solve_lyapunov_doubling',
    'solve_lyapunov_many', 'solve_one', 'SolveResult', 'SolverOptions', 'static_text', 'spatial_profile', 'SPEC_FIELDS',
    'spectral_band', 'spectral_metrics', 'SPECTRAL_POINTS', 'spectral_radius', 'spectral_radius_bound', 'SPLIT_FROM',
    'SPLIT_THREADS', 'Spring', 'start_points', 'StateSpace', 'status_text', 'Structure', 'SUSPENSION', 'sweep',
    'SWEEP_METRICS', 'sweep_of_spec', 'sweep_spec', 'third_octave', 'time_profile', 'time_scale', 'TMD',
    'tmd_from_ratios', 'transfer_coefficients', 'tune_device', 'tune_plant', 'TuningProblem', 'UNDETERMINED_RTOL', 'UNDETERMINED_SPREAD', 'undetermined_names', 'two_tmd_metrics',
    'two_tmd_model', 'two_tmd_outputs', 'two_tmd_params', 'TwoTMDMetrics', 'UNITS', 'valid_design', 'VARIABLES',
    'Vehicle', 'vehicle_json', 'vehicle_names', 'vehicle_text', 'vel', 'VerifiedFileCache', 'warburton_h2_force',
    'weighted_h2_squared', 'weighted_rms', 'weighted_sum_front', 'welch', 'wheel_tmd_metrics', 'wheel_tmd_model',
    'wheel_tmd_outputs', 'wheel_tmd_params', 'without_joint_position', 'without_stroke', 'wk', 'WK', 'wk_filter',
    'wk_h2_squared', 'wk_magnitude', 'wk_metrics', 'wk_metrics_unchecked', 'wk_road_response', 'wk_state_space',
    'WkMetrics', 'WkParams',
]
