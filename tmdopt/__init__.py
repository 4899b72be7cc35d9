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
from tmdopt.analysis import (
    Metrics,
    broadcast_map,
    freq_response,
    h2_metrics,
    improvement,
    output_psd,
    road_response,
    sine_metrics,
    spectral_metrics,
)
from tmdopt.builder import GROUND, ROAD, Damper, Force, Mass, Model, Output, Spring, StateSpace, acc, disp, force, rel, vel
from tmdopt.h2 import h2_squared, is_stable, solve_lyapunov
from tmdopt.models import (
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
from tmdopt.roads import ISO8608, ISO8608_GD0, RoadPSD, Sine
from tmdopt.tuning import den_hartog, paper_k_tmd, paper_tmd, tmd_from_ratios, warburton_h2_force

import warnings as _warnings  # `python -m tmdopt.optimize` after the package imported it: runpy's harmless warning

_warnings.filterwarnings("ignore", message="'tmdopt.optimize' found in sys.modules", category=RuntimeWarning)
from tmdopt.optimize import (  # noqa: E402  (binds tmdopt.optimize to the function; the module stays in sys.modules)
    Constraint,
    Design,
    OptimizeResult,
    SolveResult,
    SolverOptions,
    constrained_minimize,
    optimize,
)
from tmdopt.comfort import (  # noqa: E402
    COMFORT_BANDS, WK, WkMetrics, WkParams, append_wk, comfort_label, weighted_h2_squared, weighted_rms, wk,
    wk_filter, wk_magnitude, wk_metrics, wk_road_response, wk_state_space,
)
from tmdopt.presets import (  # noqa: E402
    PlacementMetrics, Seat, SeatMetrics, TwoTMDMetrics, road_rms, seat_metrics, seat_model, seat_outputs,
    seat_params, two_tmd_metrics, two_tmd_model, two_tmd_outputs, two_tmd_params, wheel_tmd_metrics,
    wheel_tmd_model, wheel_tmd_outputs, wheel_tmd_params,
)
from tmdopt.sweep import sweep  # noqa: E402
from tmdopt.h2 import road_h2_squared  # noqa: E402,F401
from tmdopt.profiles import Harmonics, Profile, from_distance, harmonics, random_profile, sampled_profile, sine_profile, spatial_profile  # noqa: E402,F401
from tmdopt.simulate import SimOutput, Simulation, discretize, simulate, simulate_ss  # noqa: E402,F401  (tmdopt.simulate is the function; the module stays in sys.modules)
from tmdopt.nonlinear import NonlinearSpring, simulate_nonlinear  # noqa: E402,F401
from tmdopt.spectra import history_psd, welch  # noqa: E402,F401
from tmdopt.robust import Detuning, RobustResult, detuning, payload_masses, robust_optimize  # noqa: E402
from tmdopt.pareto import Front, epsilon_front, nondominated, plot_front, weighted_sum_front  # noqa: E402
from tmdopt.harmonic import harmonic_optimize, peak_response, response_at, sine_story  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "GROUND", "ISO8608", "ISO8608_GD0", "ROAD", "SDOF", "TMD", "Damper", "Force", "Mass", "Metrics",
    "Model", "Output", "QuarterCar", "RoadPSD", "Sine", "Spring", "StateSpace", "acc", "attach_tmd",
    "broadcast_map", "den_hartog", "disp", "force", "freq_response", "h2_metrics", "h2_squared",
    "improvement", "is_stable", "output_psd", "paper_k_tmd", "paper_tmd", "quarter_car_model",
    "quarter_car_outputs", "quarter_car_params", "quarter_car_state_space", "rel", "road_response",
    "sdof_model", "sdof_params", "sine_metrics", "solve_lyapunov", "spectral_metrics",
    "tmd_from_ratios", "vel", "warburton_h2_force",
]
