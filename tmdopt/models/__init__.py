"""Vehicle models and their metrics: quarter car, half car, presets, comfort, simulation."""
