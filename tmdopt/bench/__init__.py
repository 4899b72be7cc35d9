"""The benchmark (an application on top of the library): ``python -m tmdopt.bench``."""
