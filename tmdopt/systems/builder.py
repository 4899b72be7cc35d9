"""Lumped-parameter model builder: masses, springs, dampers -> M, C, K -> state space.

A :class:`Model` is the *static* topology: which masses exist, which nodes each
spring and damper connects, which nodes take a point force. The *numbers* live
in a separate parameter pytree (a ``dict`` mapping parameter names to scalars
or arrays), so every function of the numbers can be ``jit``-ed, ``vmap``-ed and
differentiated with respect to any parameter while the topology stays a
hashable, static Python object.

Conventions
-----------
* Node coordinates are vertical displacements ``x_i`` (m), positive up, measured
  from static equilibrium (gravity drops out of a linear model).
* A spring ``Spring(name, a, b, param)`` exerts ``k * (x_a - x_b)`` (N) pulling
  node ``a`` towards ``b``: Newton's law on node ``a`` gets ``-k (x_a - x_b)``
  and on node ``b`` gets ``+k (x_a - x_b)``. Dampers likewise with velocities.
  Its *element force output* is ``k (x_a - x_b)``; e.g. the tire spring between
  ``wheel`` and ``road`` gives the dynamic tire load ``K_t (x_w - x_0)``.
* ``b`` may be :data:`GROUND` (fixed, the inertial reference) or a road (by default the one
  :data:`ROAD`, a prescribed base motion ``x_0(t)``; a model may declare several roads, e.g. the
  front and rear wheel tracks of a half car, in ``Model.roads``).
* An :class:`Inerter` ``Inerter(name, a, b, param)`` exerts ``b (x_a'' - x_b'')`` (N, ``b`` in kg):
  it enters the mass matrix (``M += b (e_a - e_b)(e_a - e_b)ᵀ``). An inerter to a road is
  rejected (it would feed the road *acceleration* through, infinite on a random road).
* A :class:`RigidBody` has two degrees of freedom: heave at its centre of gravity (node ``name``,
  m) and pitch (node ``name + "_pitch"``, rad, positive nose up); with a roll inertia, a third:
  roll (node ``name + "_roll"``, rad, positive left side up). A :class:`Point` is a location
  on a rigid body at signed distance ``d = params[offset]`` (m, positive forward) from its centre
  of gravity and, on a rolling body, lateral distance ``y = params[lateral]`` (m, positive to the
  left), with small-angle vertical displacement ``x = x_cg + d θ + y φ`` (axes x forward, y left,
  z up); springs, dampers, inerters, forces and outputs may attach to points as to nodes, and ``d``
  and ``y`` are parameters like any other (differentiable: a TMD's position on a body can be tuned).
* An :class:`AntiRollBar` is a spring on the *difference* of two relative displacements (two
  suspension deflections, left and right): force ``k ((x_a1 - x_b1) - (x_a2 - x_b2))`` (N), ``k``
  (N/m) its rate at one wheel with the other held.
* State vector ``[z; v]`` with ``z_i = x_i - x_0`` (displacement relative to the
  road) and ``v_i = dx_i/dt`` (absolute velocity). Without a road, ``z = x``. With
  several roads, ``z = x - Σ_k s_k x_0k``, where ``s_k`` is the static displacement of every
  degree of freedom when road ``k`` alone rises by 1 m (``K s_k = Kr_k``; for one road and no
  rigid body ``s = 1``): the deviation from static equilibrium, finite on a random road.
  The model must be statically determinate with respect to its roads (each ``s_k`` a force-free,
  rigid motion, as for a half car on two axles); :meth:`Model.check_params` checks it, unless the
  model is declared ``indeterminate`` (e.g. a body on four wheels: a warped road stretches the
  springs statically). An indeterminate model's displacement and force outputs then also depend on
  the road *displacements* ``x_0``: ``y = C x + D u + R x_0`` with ``R`` from :meth:`Model.road_rows`
  (zero for every rigid road motion), which the caller supplies (e.g. from a road model's states).
* Inputs ``u = [v_0, F_1, ..., F_m]``: the road *velocity* ``v_0 = dx_0/dt``
  (m/s) of each road the model uses (in ``Model.roads`` order), then the point forces
  (N) in declaration order. Using road velocity as the input is what makes the ISO 8608 road with
  waviness 2 an exact white-noise input, and it turns a piecewise-linear road
  profile into a piecewise-constant input (exact zero-order-hold
  discretization, see :mod:`tmdopt.simulate`).

Why road-relative coordinates: the road displacement of an ISO 8608 road is a
random walk (infinite variance), while everything the rider feels is
translation invariant. A model that has a road *and* a spring to fixed ground
is therefore rejected: it has no finite-variance response to a random road.

The paper's equations (1), (2), (6) and (7) have sign and index errors (Eq. 1
uses the wheel's acceleration label for the body, Eq. 6 has negative diagonal
damping, Eq. 7 couples the tire spring to the TMD coordinate). This builder
assembles M, C, K from Newton's law element by element instead, and the tests
compare it with an independent hand-written assembly.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping, NamedTuple

import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.core.linalg import gauss_solve

GROUND = "ground"
ROAD = "road"
PITCH = "_pitch"
"""Suffix of a rigid body's pitch node: body ``"body"`` pitches as node ``"body_pitch"`` (rad)."""

Params = Mapping[str, "jnp.ndarray | float"]


class Mass(NamedTuple):
    """A point mass at ``node`` whose value (kg) is ``params[param]``."""

    node: str
    param: str


ROLL = "_roll"
"""Suffix of a rigid body's roll node (a body with a roll inertia): ``"body_roll"`` (rad, left side up)."""


class RigidBody(NamedTuple):
    """A rigid body: heave at its centre of gravity (node ``name``), pitch (node ``name + PITCH``) and,
    with ``roll_inertia``, roll (node ``name + ROLL``).

    ``params[mass]`` is its mass (kg), ``params[inertia]`` its pitch moment of inertia about
    the centre of gravity (kg·m²), ``params[roll_inertia]`` its roll moment of inertia (kg·m²; ``""``:
    the body does not roll).
    """

    name: str
    mass: str
    inertia: str
    roll_inertia: str = ""

    @property
    def dofs(self) -> tuple:
        """The body's degree-of-freedom node names: heave, pitch[, roll]."""
        return (self.name, self.name + PITCH) + ((self.name + ROLL,) if self.roll_inertia else ())


class Point(NamedTuple):
    """Location ``name`` on rigid body ``body`` at signed distance ``params[offset]`` (m, positive
    forward) from its centre of gravity and, on a rolling body, ``params[lateral]`` (m, positive to the
    left; ``""``: on the centre line): vertical displacement ``x_cg + d θ + y φ`` (small angles)."""

    name: str
    body: str
    offset: str
    lateral: str = ""


class Spring(NamedTuple):
    """Linear spring between nodes ``a`` and ``b`` (N/m from ``params[param]``)."""

    name: str
    a: str
    b: str
    param: str


class Damper(NamedTuple):
    """Linear viscous damper between ``a`` and ``b`` (N·s/m from ``params[param]``)."""

    name: str
    a: str
    b: str
    param: str


class AntiRollBar(NamedTuple):
    """A spring on the difference of two relative displacements: force ``k ((x_a1 - x_b1) - (x_a2 - x_b2))``
    (N) with ``k = params[param]`` (N/m, >= 0: 0 is no bar), pushing the two pairs towards equal deflection.

    For an axle's anti-roll bar, ``(a1, b1)`` is the left suspension (body point, wheel), ``(a2, b2)`` the
    right: ``k`` is the bar's rate at one wheel with the other held. No end may be a road or ground.
    """

    name: str
    a1: str
    b1: str
    a2: str
    b2: str
    param: str


class Inerter(NamedTuple):
    """Ideal inerter between ``a`` and ``b``: force ``b (x_a'' - x_b'')`` with ``b = params[param]`` (kg).

    ``b`` may be :data:`GROUND` (the inertial reference: an added mass); not a road.
    """

    name: str
    a: str
    b: str
    param: str


class Force(NamedTuple):
    """A point-force input named ``name`` acting upward on ``node`` (N)."""

    name: str
    node: str


class Output(NamedTuple):
    """An output selector; build it with :func:`disp`, :func:`rel`, :func:`vel`,
    :func:`acc` or :func:`force`."""

    kind: str
    a: str
    b: str = ""


def disp(node: str) -> Output:
    """Displacement of ``node`` relative to the road (absolute if no road), m."""
    return Output("disp", node)


def rel(a: str, b: str) -> Output:
    """Relative displacement ``x_a - x_b``, m (e.g. suspension working space)."""
    return Output("rel", a, b)


def vel(node: str) -> Output:
    """Absolute velocity of ``node``, m/s."""
    return Output("vel", node)


def acc(node: str) -> Output:
    """Absolute acceleration of ``node``, m/s²."""
    return Output("acc", node)


def force(element: str) -> Output:
    """Force of a spring, damper or inerter element: ``k (x_a - x_b)``, ``c (v_a - v_b)`` or
    ``b (a_a - a_b)``, N."""
    return Output("force", element)


class Matrices(NamedTuple):
    """Second-order matrices of ``M x'' + C x' + K x = Kr x0 + Cr x0' + Bf F``.

    Shapes: ``M, C, K`` (n, n); ``Kr, Cr`` (n,) for a model with one road (or none) and
    (n, r) with r roads (one column per road of ``Model.roads``); ``Bf`` (n, m).
    """

    M: jnp.ndarray
    C: jnp.ndarray
    K: jnp.ndarray
    Kr: jnp.ndarray
    Cr: jnp.ndarray
    Bf: jnp.ndarray


class StateSpace(NamedTuple):
    """First-order model ``x' = A x + B u``, ``y = C x + D u``.

    Shapes: ``A`` (2n, 2n), ``B`` (2n, p), ``C`` (q, 2n), ``D`` (q, p), with n
    degrees of freedom, p inputs and q outputs. Batched models carry extra
    leading axes.
    """

    A: jnp.ndarray
    B: jnp.ndarray
    C: jnp.ndarray
    D: jnp.ndarray


def _as_tuple(kind, items):
    return tuple(kind(*x) for x in items)


@dataclass(frozen=True)
class Model:
    """Static topology of a lumped-parameter model (hashable; safe as a jit static arg).

    Args:
        masses: the point masses; their nodes are degrees of freedom, in order.
        springs: linear springs between locations (nodes, points), :data:`GROUND` or a road.
        dampers: linear dampers between locations, :data:`GROUND` or a road.
        forces: point-force inputs at locations.
        bodies: rigid bodies (two degrees of freedom each, after the masses: heave, pitch).
        points: named locations on rigid bodies.
        inerters: ideal inerters between locations or to :data:`GROUND`.
        roads: the names of the road inputs (default the one :data:`ROAD`).
        joints: massless nodes (degrees of freedom after the masses, before the bodies) whose only
            inertia comes from the inerters attached to them, e.g. the node between an inerter and a
            damper in series. Each joint needs an inerter (else the mass matrix is singular).
        bars: anti-roll bars (:class:`AntiRollBar`), stiffness on the difference of two deflections.
        indeterminate: the model may be statically indeterminate with respect to its roads (see the
            module notes: its outputs then depend on the road displacements, :meth:`road_rows`).

    Raises:
        ValueError: on duplicate or unknown nodes / element names, an element
            between a location and itself, an inerter to a road, or a model that has
            both a road input and a spring to fixed ground (no finite random-road response).
    """

    masses: tuple[Mass, ...]
    springs: tuple[Spring, ...] = ()
    dampers: tuple[Damper, ...] = ()
    forces: tuple[Force, ...] = ()
    bodies: tuple[RigidBody, ...] = ()
    points: tuple[Point, ...] = ()
    inerters: tuple[Inerter, ...] = ()
    roads: tuple[str, ...] = (ROAD,)
    joints: tuple[str, ...] = ()
    bars: tuple[AntiRollBar, ...] = ()
    indeterminate: bool = False

    def __post_init__(self):
        for field, kind in (("masses", Mass), ("springs", Spring), ("dampers", Damper), ("forces", Force),
                            ("bodies", RigidBody), ("points", Point), ("inerters", Inerter), ("bars", AntiRollBar)):
            object.__setattr__(self, field, _as_tuple(kind, getattr(self, field)))
        object.__setattr__(self, "roads", tuple(self.roads))
        object.__setattr__(self, "joints", tuple(self.joints))
        self._check_topology()

    def _check_topology(self):
        nodes = list(self.nodes)
        if not nodes:
            raise ValueError("Model needs at least one mass")
        if len(set(self.roads)) != len(self.roads) or not self.roads or GROUND in self.roads:
            raise ValueError(f"roads must be distinct names other than {GROUND!r}, got {self.roads}")
        locations = nodes + [p.name for p in self.points]
        if len(set(locations)) != len(locations):
            raise ValueError(f"duplicate mass node, body or point name in {locations}")
        for n in locations:
            if n in self.reserved:
                raise ValueError(f"node name {n!r} is reserved")
        for p in self.points:
            if p.body not in [b.name for b in self.bodies]:
                raise ValueError(f"point {p.name!r}: body {p.body!r} is not a rigid body of the model")
            if p.lateral and not next(b for b in self.bodies if b.name == p.body).roll_inertia:
                raise ValueError(f"point {p.name!r}: a lateral offset needs a body that rolls (a roll inertia)")
        for bar in self.bars:
            for end in (bar.a1, bar.b1, bar.a2, bar.b2):
                if end not in locations:
                    raise ValueError(f"anti-roll bar {bar.name!r}: end {end!r} is not a mass node or point")
        elements = self.springs + self.dampers + self.inerters + self.bars
        names = [e.name for e in elements]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate element name in {names}")
        for e in elements:
            if isinstance(e, AntiRollBar):
                continue
            if e.a not in locations:
                raise ValueError(f"element {e.name!r}: node a={e.a!r} is not a mass node or point")
            if e.b not in locations and e.b not in self.reserved:
                raise ValueError(f"element {e.name!r}: node b={e.b!r} is unknown")
            if e.a == e.b:
                raise ValueError(f"element {e.name!r} connects node {e.a!r} to itself")
        for e in self.inerters:
            if e.b in self.roads:
                raise ValueError(f"inerter {e.name!r} to road {e.b!r}: an inerter to a road feeds the road "
                                 "acceleration through (infinite on a random road); connect it to a node or ground")
        for j in self.joints:
            if not any(j in (e.a, e.b) for e in self.inerters):
                raise ValueError(f"joint {j!r} has no inerter: a massless node needs one (its only inertia)")
        for f in self.forces:
            if f.node not in locations:
                raise ValueError(f"force {f.name!r}: node {f.node!r} is not a mass node or point")
        if self.has_road and any(s.b == GROUND for s in self.springs):
            raise ValueError(
                "a model with a road input cannot also have a spring to fixed ground "
                "(its response to a random road has infinite variance)"
            )

    # ------------------------------------------------------------------ topology
    @property
    def reserved(self) -> tuple[str, ...]:
        """Names that are not nodes: :data:`GROUND` and the roads."""
        return (GROUND,) + self.roads

    @property
    def nodes(self) -> tuple[str, ...]:
        """Degree-of-freedom node names, in state order: point masses, joints, then (heave, pitch[, roll]) per body."""
        return tuple(m.node for m in self.masses) + self.joints + tuple(n for b in self.bodies for n in b.dofs)

    @property
    def n_dof(self) -> int:
        return len(self.nodes)

    @property
    def used_roads(self) -> tuple[str, ...]:
        """The roads that some element connects to, in ``roads`` order."""
        ends = {e.b for e in self.springs + self.dampers}
        return tuple(r for r in self.roads if r in ends)

    @property
    def has_road(self) -> bool:
        return bool(self.used_roads)

    @property
    def simple(self) -> bool:
        """Point masses on (at most) one road, no rigid body, no inerter: the closed-form fast paths apply."""
        return not (self.bodies or self.points or self.inerters or self.joints or self.bars) and len(self.used_roads) <= 1

    @property
    def inputs(self) -> tuple[str, ...]:
        """Input names in order: the road velocities (``"road_velocity"`` for the one default road,
        ``"<road>_velocity"`` otherwise), then the forces."""
        roads = self.used_roads
        names = ("road_velocity",) if roads == (ROAD,) else tuple(f"{r}_velocity" for r in roads)
        return names + tuple(f.name for f in self.forces)

    @property
    def param_names(self) -> tuple[str, ...]:
        seen = []
        params = [m.param for m in self.masses]
        params += [x for b in self.bodies for x in (b.mass, b.inertia, b.roll_inertia) if x]
        params += [x for p in self.points for x in (p.offset, p.lateral) if x]
        params += [e.param for e in self.springs + self.dampers + self.inerters + self.bars]
        for p in params:
            if p not in seen:
                seen.append(p)
        return tuple(seen)

    def index(self, node: str) -> int:
        """State index of degree-of-freedom node ``node``."""
        try:
            return self.nodes.index(node)
        except ValueError:
            raise ValueError(f"unknown node {node!r}; nodes are {self.nodes}") from None

    _index = index  # the historical name

    def element(self, name: str) -> Spring | Damper | Inerter | AntiRollBar:
        for e in self.springs + self.dampers + self.inerters + self.bars:
            if e.name == name:
                return e
        raise ValueError(f"unknown element {name!r}")

    def terms(self, location: str, params: Params) -> tuple:
        """Displacement of ``location`` as ``((dof index, coefficient), ...)``; empty for ground and roads.

        A node is ``((i, 1.0),)``; a point on a body ``((heave, 1.0), (pitch, d))`` with ``d`` its offset.
        """
        if location in self.reserved:
            return ()
        for p in self.points:
            if p.name == location:
                out = ((self.index(p.body), 1.0), (self.index(p.body + PITCH), params[p.offset]))
                return out + (((self.index(p.body + ROLL), params[p.lateral]),) if p.lateral else ())
        return ((self.index(location), 1.0),)

    def location_vector(self, location: str, params: Params) -> jnp.ndarray:
        """(n,) row ``T`` with displacement of ``location`` = ``T x`` (zeros for ground and roads)."""
        return jnp.asarray(self._dense(self.terms(location, params), self.n_dof), jnp.float64)

    # ------------------------------------------------------------------ numbers
    def valid_params(self, params: Params):
        """Traced-safe mask of physical parameters (masses and springs finite and > 0, dampers finite
        and >= 0), broadcast over batched values: what :meth:`check_params` checks on concrete values."""
        ok = True
        for names, lo_ok in (([m.param for m in self.masses] + [s.param for s in self.springs], jnp.greater),
                             ([d.param for d in self.dampers + self.bars], jnp.greater_equal)):
            for n in names:
                x = jnp.asarray(params[n])
                ok = ok & jnp.isfinite(x) & lo_ok(x, 0.0)
        return jnp.asarray(ok)

    def check_params(self, params: Params) -> None:
        """Raise ValueError for a missing parameter or a concrete bad value.

        Masses, inertias and springs must be finite and > 0, dampers and inerters finite
        and >= 0, point offsets finite. With several roads, the static displacement under
        each road must be force-free (a statically determinate model, see the module notes).
        Traced values (inside ``jit``/``grad``) cannot be inspected and pass.
        """
        for p in self.param_names:
            if p not in params:
                raise ValueError(f"missing parameter {p!r}; model needs {self.param_names}")
        for name in [m.param for m in self.masses] + [x for b in self.bodies for x in (b.mass, b.inertia, b.roll_inertia) if x]:
            checks.positive(name, params[name])
        for s in self.springs:
            checks.positive(s.param, params[s.param])
        for d in self.dampers + self.inerters + self.bars:
            checks.nonnegative(d.param, params[d.param])
        for p in self.points:
            for x in (p.offset, p.lateral):
                if x:
                    checks.finite(x, params[x])
        if len(self.used_roads) > 1 and not self.indeterminate:
            self._check_determinate(params)

    def _check_determinate(self, params: Params) -> None:
        values = {k: checks.concrete(params[k]) for k in self.param_names}
        if any(v is None or v.ndim for v in values.values()):
            return  # traced or batched: not inspected
        S = np.asarray(self.road_shapes(params))
        for e in self.springs:
            ext = np.asarray(self.element_row(e, params)) @ S
            for k, r in enumerate(self.used_roads):
                ext[k] -= 1.0 if e.b == r else 0.0
            if np.max(np.abs(ext)) > 1e-9 * max(1.0, float(np.max(np.abs(S)))):
                raise ValueError(f"model is statically indeterminate with respect to its roads: spring {e.name!r} "
                                 f"is stretched {ext.tolist()} m when one road rises 1 m")

    def element_row(self, e, params: Params) -> jnp.ndarray:
        """(n,) row ``T_a - T_b`` of an element (``T_a1 - T_b1 - T_a2 + T_b2`` of a bar): its extension is
        ``row · x`` (minus the road, if ``b`` is one)."""
        if isinstance(e, AntiRollBar):
            return (self.location_vector(e.a1, params) - self.location_vector(e.b1, params)
                    - self.location_vector(e.a2, params) + self.location_vector(e.b2, params))
        return self.location_vector(e.a, params) - self.location_vector(e.b, params)

    def _element_terms(self, e, p) -> tuple:
        """``(terms of the element's row, terms of its end a)``: ``((dof, coefficient), ...)`` each."""
        if isinstance(e, AntiRollBar):
            row = (list(self.terms(e.a1, p)) + [(j, -c) for j, c in self.terms(e.b1, p)]
                   + [(j, -c) for j, c in self.terms(e.a2, p)] + list(self.terms(e.b2, p)))
            return row, ()
        ta, tb = self.terms(e.a, p), self.terms(e.b, p)
        return list(ta) + [(j, -c) for j, c in tb], ta

    @staticmethod
    def _dense(terms, size: int, offset: int = 0):
        """``(size,)`` vector with ``Σ coefficient`` at ``offset + dof`` for each ``(dof, coefficient)`` of
        ``terms``: a numpy constant where every coefficient is a number, else one ``jnp.stack`` (no scatter ops:
        the element loops below would otherwise trace one scatter per term into every compiled program)."""
        entries: dict = {}
        for i, c in terms:
            entries[offset + i] = entries[offset + i] + c if offset + i in entries else c
        if all(isinstance(c, (int, float)) for c in entries.values()):
            row = np.zeros(size)
            for i, c in entries.items():
                row[i] = c
            return row
        zero = jnp.zeros((), jnp.float64)
        return jnp.stack([jnp.asarray(entries[i], jnp.float64) if i in entries else zero for i in range(size)])

    @staticmethod
    def _stack(rows):
        """Rows from :meth:`_dense` as one (k, size) array (numpy where all are constants)."""
        if all(isinstance(r, np.ndarray) for r in rows):
            return np.stack(rows)
        return jnp.stack([jnp.asarray(r, jnp.float64) for r in rows])

    def _assemble(self, elements, p, n):
        """Σ value · (T_a − T_b)(T_a − T_b)ᵀ and the road columns Σ value · T_a per road, as two contractions
        over the elements' stacked rows."""
        roads = self.used_roads
        nr = max(len(roads), 1)
        if not elements:
            return jnp.zeros((n, n)), (jnp.zeros(n) if len(roads) <= 1 else jnp.zeros((n, nr)))
        rows, ends, sel = [], [], np.zeros((len(elements), nr))
        for k, e in enumerate(elements):
            row, ta = self._element_terms(e, p)
            rows.append(self._dense(row, n))
            b = getattr(e, "b", None)
            if b in roads:
                sel[k, roads.index(b)] = 1.0
                ends.append(self._dense(ta, n))
            else:
                ends.append(np.zeros(n))
        v = jnp.stack([p[e.param] for e in elements])
        R = self._stack(rows)
        Kmat = jnp.einsum("ei,e,ej->ij", R, v, R)
        road = jnp.einsum("ei,e,ek->ik", self._stack(ends), v, sel)
        return Kmat, (road[:, 0] if len(roads) <= 1 else road)

    def linear_structure(self) -> dict:
        """The constant numpy ``(M, C, K)`` of each parameter: ``M = Σ_p params[p] M_p`` (likewise C, K).

        The same element rows as :meth:`matrices` (``(T_a - T_b)(T_a - T_b)ᵀ`` per element), without any
        JAX operation (cheap at trace time). Only for models whose matrices are linear in the parameters:
        no :class:`Point` (a point's offset multiplies the element values).

        Returns:
            ``{param: (M_p, C_p, K_p)}``, each (n_dof, n_dof) float64.

        Raises:
            ValueError: the model has points.
        """
        if self.points:
            raise ValueError("linear_structure: a model with points (parameter offsets) is not linear in its parameters")
        n = self.n_dof
        out = {q: tuple(np.zeros((n, n)) for _ in range(3)) for q in self.param_names}
        for m in self.masses:
            out[m.param][0][self.index(m.node), self.index(m.node)] += 1.0
        for body in self.bodies:
            out[body.mass][0][self.index(body.name), self.index(body.name)] += 1.0
            out[body.inertia][0][self.index(body.name + PITCH), self.index(body.name + PITCH)] += 1.0
            if body.roll_inertia:
                out[body.roll_inertia][0][self.index(body.name + ROLL), self.index(body.name + ROLL)] += 1.0
        for which, elements in ((0, self.inerters), (1, self.dampers), (2, self.springs + self.bars)):
            for e in elements:
                row = self._dense(self._element_terms(e, {})[0], n)
                out[e.param][which][...] += np.outer(row, row)
        return out

    def matrices(self, params: Params) -> Matrices:
        """Assemble M, C, K and the road / force input vectors from ``params``.

        Args:
            params: mapping parameter name -> scalar (unbatched; use vmap for batches).

        Returns:
            :class:`Matrices` with float64 entries.
        """
        n = self.n_dof
        p = {k: jnp.asarray(params[k], dtype=jnp.float64) for k in self.param_names}
        zero = jnp.zeros((), jnp.float64)
        diag = [p[m.param] for m in self.masses] + [zero] * len(self.joints) + [
            p[x] for b in self.bodies for x in (b.mass, b.inertia, b.roll_inertia) if x]
        M = jnp.diag(jnp.stack(diag))
        if self.inerters:
            M = M + self._assemble(self.inerters, p, n)[0]
        K, Kr = self._assemble(self.springs + self.bars, p, n)
        C, Cr = self._assemble(self.dampers, p, n)
        if any(f.node in [q.name for q in self.points] for f in self.forces):
            Bf = jnp.stack([self.location_vector(f.node, p) for f in self.forces], axis=1)
        else:  # constant: a numpy array
            Bf = np.zeros((n, len(self.forces)))
            for k, f in enumerate(self.forces):
                Bf[self.index(f.node), k] = 1.0
            Bf = jnp.asarray(Bf)
        return Matrices(M, C, K, Kr, Cr, Bf)

    def translation(self) -> np.ndarray:
        """(n,) rigid translation by 1 m: 1 on every heave / point-mass node, 0 on pitch and roll nodes."""
        angles = {n for b in self.bodies for n in b.dofs[1:]}
        return np.array([0.0 if n in angles else 1.0 for n in self.nodes])

    def road_shapes(self, params: Params, mats: Matrices | None = None) -> jnp.ndarray:
        """(n, r) static displacement ``s_k`` of every node when road ``k`` alone rises 1 m (``K s_k = Kr_k``).

        One road: the rigid translation (exact, no solve). Several: a linear solve. A joint that no
        spring holds (e.g. between an inerter and a damper in series) has no static position of its
        own; it is given the shape of the location its first damper or inerter links it to (the
        choice moves only that joint's displacement state, which no element force and no output sees).
        """
        if len(self.used_roads) <= 1:
            return jnp.asarray(self.translation())[:, None]
        mats = self.matrices(params) if mats is None else mats
        held = {n for e in self.springs for n in (e.a, e.b)}
        free = [self.index(j) for j in self.joints if j not in held]
        if not free:
            return gauss_solve(mats.K, mats.Kr)  # not jnp.linalg.solve: see tmdopt.linalg
        keep = jnp.asarray([i for i in range(self.n_dof) if i not in free])
        S = jnp.zeros(mats.Kr.shape, mats.Kr.dtype).at[keep].set(gauss_solve(mats.K[keep][:, keep], mats.Kr[keep]))
        for j in self.joints:
            if j in held:
                continue
            other = next(e.b if e.a == j else e.a for e in self.dampers + self.inerters if j in (e.a, e.b))
            S = S.at[self.index(j)].set(self.location_vector(other, params) @ S)
        return S

    def state_space(self, params: Params, outputs: tuple[Output, ...]) -> StateSpace:
        """First-order state space with state ``[z; v]`` and inputs :attr:`inputs`.

        Args:
            params: mapping parameter name -> scalar.
            outputs: output selectors (:func:`disp`, :func:`rel`, :func:`vel`,
                :func:`acc`, :func:`force`).

        Returns:
            :class:`StateSpace` with ``A`` (2n, 2n), ``B`` (2n, p), ``C`` (q, 2n),
            ``D`` (q, p).
        """
        n = self.n_dof
        mats = self.matrices(params)
        I = jnp.eye(n)
        roads = self.used_roads
        if self.inerters:
            Minv = gauss_solve(mats.M, I)  # not jnp.linalg.inv: see tmdopt.linalg
            mul = lambda X: Minv @ X  # noqa: E731
        else:
            minv = 1.0 / jnp.diag(mats.M)
            mul = lambda X: (minv[:, None] if X.ndim == 2 else minv) * X  # noqa: E731
        A = jnp.block([[jnp.zeros((n, n)), I], [-mul(mats.K), -mul(mats.C)]])
        cols = []
        if len(roads) == 1 and not self.bodies:
            cols.append(jnp.concatenate([-jnp.ones(n), mul(mats.Cr)])[:, None])
        elif roads:
            S = self.road_shapes(params, mats)
            Cr = mats.Cr if mats.Cr.ndim == 2 else mats.Cr[:, None]
            cols.append(jnp.concatenate([-S, mul(Cr)]))
        if self.forces:
            cols.append(jnp.concatenate([jnp.zeros((n, len(self.forces))), mul(mats.Bf)]))
        n_in = len(self.inputs)
        B = jnp.concatenate(cols, axis=1) if cols else jnp.zeros((2 * n, 0))
        Crows, Drows = [], []
        for o in outputs:
            c, d = self._output_row(o, A, B, n, n_in, params)
            Crows.append(c)
            Drows.append(d)
        Cm = jnp.stack(Crows) if Crows else jnp.zeros((0, 2 * n))
        Dm = jnp.stack(Drows) if Drows else jnp.zeros((0, n_in))
        return StateSpace(A, B, Cm, Dm)

    def road_rows(self, params: Params, outputs: tuple[Output, ...]) -> jnp.ndarray:
        """(q, r) matrix ``R`` of an :attr:`indeterminate` model: the outputs' dependence on the road
        displacements ``x_0`` (m, one column per used road), ``y = C x + D u + R x_0``.

        The static stretch of spring and bar forces (:func:`force`) and of relative displacements
        (:func:`rel`) across a spring, under a road shape that is not a rigid motion (a warp); across a
        spring ``R x_0 = 0`` for every rigid road motion, and a determinate model's ``R`` is zero there.
        Accelerations, velocities, damper and inerter forces and :func:`disp` (the deviation from static
        equilibrium) have none. A :func:`rel` output between locations no spring joins is refused (its
        static part would also move with rigid road motions, which the road rows do not carry).

        Raises:
            ValueError: a :func:`rel` output across no spring.
        """
        r = len(self.used_roads)
        S = self.road_shapes(params)
        rows = []
        for o in outputs:
            row = jnp.zeros(r)
            if o.kind == "rel" and not any({o.a, o.b} == {e.a, e.b} for e in self.springs):
                raise ValueError(f"road_rows: rel({o.a!r}, {o.b!r}) is across no spring; an indeterminate model's "
                                 "relative displacements are reported across springs")
            if o.kind in ("rel", "force"):
                e = self.element(o.a) if o.kind == "force" else None
                if e is None or isinstance(e, (Spring, AntiRollBar)):
                    ends = (o.a, o.b) if e is None else (None, None) if isinstance(e, AntiRollBar) else (e.a, e.b)
                    ext = (self.element_row(e, params) if ends[0] is None else
                           self.location_vector(ends[0], params) - self.location_vector(ends[1], params)) @ S
                    if ends[1] in self.used_roads:
                        ext = ext.at[self.used_roads.index(ends[1])].add(-1.0)
                    row = ext if e is None else jnp.asarray(params[e.param], jnp.float64) * ext
            rows.append(row)
        return jnp.stack(rows) if rows else jnp.zeros((0, r))

    def _row(self, location, params, offset, n):
        return jnp.asarray(self._dense(self.terms(location, params), 2 * n, offset), jnp.float64)

    def _output_row(self, o: Output, A, B, n, n_in, params):
        zd = jnp.zeros(n_in)
        if o.kind == "disp":
            return self._row(o.a, params, 0, n), zd
        if o.kind == "rel":
            if o.b not in self.reserved and o.b not in self.nodes + tuple(p.name for p in self.points):
                raise ValueError(f"rel output: node b={o.b!r} must be a mass node, point or road")
            if o.b == GROUND:
                raise ValueError("rel output: node b='ground' is not available (absolute displacement on a road "
                                 "is a random walk); use disp or a road")
            return self._row(o.a, params, 0, n) - self._row(o.b, params, 0, n), zd
        if o.kind == "vel":
            return self._row(o.a, params, n, n), zd
        if o.kind == "acc":
            if o.a in self.nodes:
                i = n + self.index(o.a)
                return A[i], B[i]
            t = self._row(o.a, params, n, n)
            return t @ A, t @ B
        if o.kind == "force":
            return self._force_row(o, A, B, n, n_in, params)
        raise ValueError(f"unknown output kind {o.kind!r}")

    def _force_row(self, o, A, B, n, n_in, params):
        e = self.element(o.a)
        zd = jnp.zeros(n_in)
        v = jnp.asarray(params[e.param], dtype=jnp.float64)
        if isinstance(e, Inerter):
            t = self._row(e.a, params, n, n) - self._row(e.b, params, n, n)
            return v * (t @ A), v * (t @ B)
        if isinstance(e, AntiRollBar):
            return v * jnp.concatenate([self.element_row(e, params), jnp.zeros(n)]), zd
        off = n if isinstance(e, Damper) else 0
        c = v * (self._row(e.a, params, off, n) - self._row(e.b, params, off, n))
        d = zd
        if e.b in self.used_roads and isinstance(e, Damper):
            d = zd.at[self.used_roads.index(e.b)].set(-v)  # c (v_a - v_0k): road velocity k is input k
        return c, d


def replace(model: Model, **changes) -> Model:
    """A copy of ``model`` with some fields replaced (e.g. more masses and elements)."""
    return dataclasses.replace(model, **changes)
