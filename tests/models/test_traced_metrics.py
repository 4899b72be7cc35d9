"""Every family's design metrics (``Family.design_metrics``: the quarter car's ``metrics_of``, the half car's
``half_car_metrics``, the full car's ``full_car_metrics`` on a random road) under a user's jit, grad and vmap, at random designs: the same value as the eager call,
a gradient equal to a central difference, and ``inf`` (never a plausible number) for a non-physical traced
value."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tmdopt
from tmdopt.models.families import FAMILIES

ROADS = {"random": tmdopt.ISO8608("C", 20.0), "sine": tmdopt.Sine(0.02, 1.5)}


@functools.lru_cache(maxsize=None)  # one function per case: the examples share its compilations
def _metric(name, road_name, field):
    fam, road = FAMILIES[name], ROADS[road_name]
    car = fam.example()
    base = fam.formula(fam.default_mu, car)
    speed = None if isinstance(road, tmdopt.RoadPSD) or not fam.plant(0).wheelbase else 20.0

    def f(v):
        return fam.design_metrics(car, base._replace(**{field: v}), road, speed=speed)[fam.default_objective]

    return f, float(getattr(base, field))


@pytest.mark.slow
@pytest.mark.parametrize("name,road", [(n, r) for n in ("quarter_car", "half_car") for r in ("random", "sine")]
                         + [("full_car", "random")])
@settings(max_examples=2, deadline=None)
@given(scale=st.floats(0.6, 1.6), field=st.sampled_from(["k", "c"]))
def test_design_metrics_under_jit_grad_and_vmap(name, road, scale, field):
    f, v0 = _metric(name, road, field)
    v = v0 * scale
    eager = float(f(v))
    assert np.isfinite(eager)
    assert float(jax.jit(f)(v)) == pytest.approx(eager, rel=1e-9)
    h = 1e-4 * v
    fd = (float(f(v + h)) - float(f(v - h))) / (2 * h)
    assert float(jax.grad(f)(v)) == pytest.approx(fd, rel=1e-4, abs=1e-12 * abs(eager / v))
    got = np.asarray(jax.vmap(f)(jnp.array([v, -v, jnp.nan])))
    assert got[0] == pytest.approx(eager, rel=1e-9) and np.isposinf(got[1]) and np.isposinf(got[2])
