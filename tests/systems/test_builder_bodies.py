"""Builder: rigid bodies (heave + pitch), points at parameter offsets, several roads and inerters,
against hand assembly and against an independent frequency-domain solve in absolute coordinates."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tmdopt
from tmdopt.systems.builder import Damper, Inerter, Mass, Model, Point, RigidBody, Spring, acc, disp, force, rel, vel
import tmdopt.models.quarter_car

ROADS = ("road_front", "road_rear")


def half_car(inerter: bool = False) -> Model:
    """Body (heave, pitch), two wheels on their own roads, a TMD at point s, optional inerter at the front."""
    return Model(
        masses=(Mass("wheel_front", "mwf"), Mass("wheel_rear", "mwr"), Mass("tmd", "mt")),
        bodies=(RigidBody("body", "M", "I"),),
        points=(Point("front", "body", "xf"), Point("rear", "body", "xr"), Point("tmd_at", "body", "s")),
        springs=(Spring("susp_f", "front", "wheel_front", "ksf"), Spring("susp_r", "rear", "wheel_rear", "ksr"),
                 Spring("tire_f", "wheel_front", "road_front", "ktf"), Spring("tire_r", "wheel_rear", "road_rear", "ktr"),
                 Spring("tmd_spring", "tmd", "tmd_at", "kt")),
        dampers=(Damper("damp_f", "front", "wheel_front", "cf"), Damper("damp_r", "rear", "wheel_rear", "cr"),
                 Damper("tire_df", "wheel_front", "road_front", "ctf"), Damper("tmd_damper", "tmd", "tmd_at", "ct")),
        inerters=(Inerter("inerter_f", "front", "wheel_front", "bf"),) if inerter else (),
        roads=ROADS,
    )


params_st = st.fixed_dictionaries(dict(
    M=st.floats(500, 2000), I=st.floats(500, 4000), mwf=st.floats(20, 80), mwr=st.floats(20, 80),
    mt=st.floats(5, 100), xf=st.floats(0.8, 1.6), xr=st.floats(-1.8, -0.9), s=st.floats(-2.0, 2.0),
    ksf=st.floats(1e4, 6e4), ksr=st.floats(1e4, 6e4), ktf=st.floats(1e5, 3e5), ktr=st.floats(1e5, 3e5),
    kt=st.floats(1e3, 3e4), cf=st.floats(500, 4000), cr=st.floats(500, 4000), ctf=st.floats(0, 300),
    ct=st.floats(10, 1000), bf=st.floats(0, 200)))


def hand_mck(p, inerter):
    """Newton's law by hand: x = [x_wf, x_wr, x_t, z, θ]; body point at d moves z + d θ."""
    def T(d):
        return np.array([0, 0, 0, 1.0, d])
    e = np.eye(5)
    M = np.diag([p["mwf"], p["mwr"], p["mt"], p["M"], p["I"]])
    if inerter:
        r = T(p["xf"]) - e[0]
        M = M + p["bf"] * np.outer(r, r)
    K = np.zeros((5, 5)); C = np.zeros((5, 5)); Kr = np.zeros((5, 2)); Cr = np.zeros((5, 2))
    for k, r in ((p["ksf"], T(p["xf"]) - e[0]), (p["ksr"], T(p["xr"]) - e[1]), (p["kt"], e[2] - T(p["s"])),
                 (p["ktf"], e[0]), (p["ktr"], e[1])):
        K += k * np.outer(r, r)
    for c, r in ((p["cf"], T(p["xf"]) - e[0]), (p["cr"], T(p["xr"]) - e[1]), (p["ct"], e[2] - T(p["s"])),
                 (p["ctf"], e[0])):
        C += c * np.outer(r, r)
    Kr[0, 0], Kr[1, 1], Cr[0, 0] = p["ktf"], p["ktr"], p["ctf"]
    return M, C, K, Kr, Cr


@given(params_st, st.booleans())
def test_half_car_matrices_match_hand_assembly(p, inerter):
    model = half_car(inerter)
    mats = model.matrices(p)
    for got, want in zip(mats[:5], hand_mck(p, inerter)):
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-13, atol=1e-9)


@given(params_st, st.booleans(), st.floats(0.3, 30.0))
def test_half_car_frequency_response_matches_absolute_coordinates(p, inerter, f):
    """Each road input alone, per unit road velocity, against (K - ω²M + jωC) X = (Kr + jωCr) x0 with
    x0 = v0/(jω), solved in absolute coordinates (no road shapes, no state space)."""
    model = half_car(inerter)
    outs = (acc("body"), acc("body_pitch"), acc("front"), rel("front", "wheel_front"), force("tire_f"),
            force("tire_df"), rel("tmd", "tmd_at"), vel("rear"), force("inerter_f") if inerter else disp("tmd"))
    ss = model.state_space(p, outs)
    assert model.inputs == ("road_front_velocity", "road_rear_velocity")
    w = 2 * np.pi * f
    A, B, C, D = (np.asarray(x) for x in ss)
    H = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
    M, Cm, K, Kr, Cr = hand_mck(p, inerter)
    for k in range(2):
        x0 = 1 / (1j * w)
        X = np.linalg.solve(K - w**2 * M + 1j * w * Cm, (Kr[:, k] + 1j * w * Cr[:, k]) * x0)
        d = lambda dd: X[3] + dd * X[4]  # noqa: E731
        road_ct = p["ctf"] * (X[0] - (x0 if k == 0 else 0)) * 1j * w
        want = [-w**2 * X[3], -w**2 * X[4], -w**2 * d(p["xf"]), d(p["xf"]) - X[0],
                p["ktf"] * (X[0] - (x0 if k == 0 else 0)), road_ct, X[2] - d(p["s"]), 1j * w * d(p["xr"])]
        want.append(p["bf"] * -w**2 * (d(p["xf"]) - X[0]) if inerter else None)
        for i, wv in enumerate(want):
            if wv is None:
                continue  # disp(tmd): relative to the static road shape, no absolute counterpart
            np.testing.assert_allclose(H[i, k], wv, rtol=1e-9, atol=1e-12 * max(1.0, abs(wv)))


@given(params_st)
def test_road_shapes_are_rigid_and_force_free(p):
    model = half_car()
    S = np.asarray(model.road_shapes(p))
    L = p["xf"] - p["xr"]
    # front road up 1 m: front wheel, front body point up 1, rear stays; TMD follows its point
    np.testing.assert_allclose(S[:, 0], [1, 0, (p["s"] - p["xr"]) / L, -p["xr"] / L, 1 / L], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(S[:, 1], [0, 1, (p["xf"] - p["s"]) / L, p["xf"] / L, -1 / L], rtol=1e-12, atol=1e-12)
    model.check_params(p)


def test_single_road_body_uses_translation():
    """One road, a rigid body: the road shape is the translation (pitch 0), no solve; and a half car whose
    two wheels stand on the same road equals the sum of its two-road inputs."""
    p = dict(M=1200.0, I=2000.0, mwf=40.0, mwr=45.0, mt=30.0, xf=1.2, xr=-1.4, s=0.3, ksf=3e4, ksr=2.5e4,
             ktf=2e5, ktr=2e5, kt=1e4, cf=2000.0, cr=1800.0, ctf=100.0, ct=300.0)
    two = half_car()
    one = tmdopt.systems.builder.replace(two, springs=tuple(s._replace(b="road") if s.b in ROADS else s for s in two.springs),
                                 dampers=tuple(d._replace(b="road") if d.b in ROADS else d for d in two.dampers),
                                 roads=("road",))
    np.testing.assert_array_equal(np.asarray(one.road_shapes(p))[:, 0], [1, 1, 1, 1, 0])
    outs = (acc("body"), rel("front", "wheel_front"), force("tire_r"))
    s1, s2 = one.state_space(p, outs), two.state_space(p, outs)
    f = 1.7
    H = lambda ss: np.asarray(ss.C) @ np.linalg.solve(2j * np.pi * f * np.eye(10) - np.asarray(ss.A), np.asarray(ss.B)) + np.asarray(ss.D)  # noqa: E731,E501
    np.testing.assert_allclose(H(s1)[:, 0], H(s2).sum(axis=1), rtol=1e-10)


def test_gradient_wrt_point_offset_is_finite_difference():
    p = dict(M=1200.0, I=2000.0, mwf=40.0, mwr=45.0, mt=30.0, xf=1.2, xr=-1.4, s=0.3, ksf=3e4, ksr=2.5e4,
             ktf=2e5, ktr=2e5, kt=1e4, cf=2000.0, cr=1800.0, ctf=100.0, ct=300.0)
    model = half_car()

    def h2(s):
        ss = model.state_space({**p, "s": s}, (acc("front"),))
        return tmdopt.h2_squared(ss, 0, method="lyapunov")[0] + tmdopt.h2_squared(ss, 1, method="lyapunov")[0]

    g = jax.grad(h2)(0.3)
    fd = (h2(0.3 + 1e-4) - h2(0.3 - 1e-4)) / 2e-4
    assert float(g) == pytest.approx(float(fd), rel=1e-6)
    assert float(g) != 0.0


@pytest.mark.parametrize("kwargs, match", [
    (dict(masses=(("a", "m"),), inerters=(("i", "a", "road", "b"),), springs=(("s", "a", "road", "k"),)), "inerter"),
    (dict(masses=(("a", "m"),), points=(("p", "nobody", "d"),)), "not a rigid body"),
    (dict(masses=(("a", "m"),), roads=()), "roads"),
    (dict(masses=(("a", "m"),), roads=("r", "r")), "roads"),
    (dict(masses=(("a", "m"),), springs=(("s", "a", "r2", "k"),), roads=("r1",)), "unknown"),
])
def test_bad_topology(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Model(**kwargs)


def test_statically_indeterminate_is_refused():
    """A beam on three supports on three roads: raising one road stresses the springs."""
    m = Model(masses=(), bodies=(RigidBody("beam", "M", "I"),),
              points=(Point("p1", "beam", "d1"), Point("p2", "beam", "d2"), Point("p3", "beam", "d3")),
              springs=(Spring("s1", "p1", "r1", "k"), Spring("s2", "p2", "r2", "k"), Spring("s3", "p3", "r3", "k")),
              roads=("r1", "r2", "r3"))
    with pytest.raises(ValueError, match="statically indeterminate"):
        m.check_params(dict(M=10.0, I=5.0, d1=-1.0, d2=0.0, d3=1.0, k=1e4))


def test_inerter_to_ground_is_added_mass():
    m = Model(masses=(Mass("a", "m"),), springs=(Spring("s", "a", "road", "k"),), inerters=(Inerter("i", "a", "ground", "b"),))
    mats = m.matrices(dict(m=2.0, k=10.0, b=3.0))
    assert float(mats.M[0, 0]) == 5.0
    ss = m.state_space(dict(m=2.0, k=10.0, b=3.0), (force("i"), acc("a")))
    np.testing.assert_allclose(np.asarray(ss.C[0]), 3.0 * np.asarray(ss.C[1]))
    with pytest.raises(ValueError, match="b"):
        m.check_params(dict(m=2.0, k=10.0, b=-1.0))


def test_jit_vmap_over_offsets():
    p = dict(M=1200.0, I=2000.0, mwf=40.0, mwr=45.0, mt=30.0, xf=1.2, xr=-1.4, s=0.3, ksf=3e4, ksr=2.5e4,
             ktf=2e5, ktr=2e5, kt=1e4, cf=2000.0, cr=1800.0, ctf=100.0, ct=300.0)
    model = half_car()
    f = jax.jit(jax.vmap(lambda s: model.state_space({**p, "s": s}, (rel("tmd", "tmd_at"),)).A))
    s = jnp.linspace(-1.0, 1.0, 5)
    got = f(s)
    for i, si in enumerate(np.asarray(s)):
        np.testing.assert_allclose(got[i], model.state_space({**p, "s": float(si)}, (rel("tmd", "tmd_at"),)).A, rtol=1e-13)


@given(st.floats(100, 1000), st.floats(10, 100), st.floats(1e4, 1e5), st.floats(100, 5000), st.floats(1e5, 5e5),
       st.floats(0, 300), st.floats(5, 80), st.floats(1e3, 1e4), st.floats(10, 2000))
def test_quarter_car_is_bit_for_bit_the_diagonal_mass_assembly(mb, mw, ks, cb, kt, ct, mt, kd, cd):
    """The generalised builder keeps the point-mass path: A = [[0, I], [-(1/m) K, -(1/m) C]] and
    B = [-1; (1/m) Cr] entry by entry, exactly (rtol 0), as before rigid bodies and inerters existed."""
    ss = tmdopt.models.quarter_car.quarter_car_state_space(tmdopt.QuarterCar(mb, mw, ks, cb, kt, ct), tmdopt.TMD(mt, kd, cd))
    m = np.array([mb, mw, mt])
    K = np.array([[ks + kd, -ks, -kd], [-ks, ks + kt, 0.0], [-kd, 0.0, kd]])
    C = np.array([[cb + cd, -cb, -cd], [-cb, cb + ct, 0.0], [-cd, 0.0, cd]])
    minv = 1.0 / m
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-(minv[:, None] * K), -(minv[:, None] * C)]])
    B = np.concatenate([-np.ones(3), minv * np.array([0.0, ct, 0.0])])[:, None]
    np.testing.assert_array_equal(np.asarray(ss.A), A)
    np.testing.assert_array_equal(np.asarray(ss.B), B)


def test_joint_needs_an_inerter_and_is_massless():
    with pytest.raises(ValueError, match="joint 'j' has no inerter"):
        Model(masses=(("a", "m"),), springs=(("s", "a", "road", "k"),), joints=("j",))
    m = Model(masses=(("a", "m"),), springs=(("s", "a", "road", "k"),), joints=("j",),
              inerters=(("i", "a", "j", "b"),), dampers=(("d", "j", "road", "c"),))
    assert m.nodes == ("a", "j") and not m.simple
    M = np.asarray(m.matrices(dict(m=2.0, k=10.0, b=3.0, c=1.0)).M)
    np.testing.assert_array_equal(M, [[5.0, -3.0], [-3.0, 3.0]])
