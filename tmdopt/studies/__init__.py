"""Studies over designs: robust, Pareto, harmonic, sweeps."""
