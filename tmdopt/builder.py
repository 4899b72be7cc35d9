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
* ``b`` may be :data:`GROUND` (fixed) or :data:`ROAD` (a prescribed base motion
  ``x_0(t)``).
* State vector ``[z; v]`` with ``z_i = x_i - x_0`` (displacement relative to the
  road) and ``v_i = dx_i/dt`` (absolute velocity). Without a road, ``z = x``.
* Inputs ``u = [v_0, F_1, ..., F_m]``: the road *velocity* ``v_0 = dx_0/dt``
  (m/s) when the model has a road, then the point forces (N) in declaration
  order. Using road velocity as the input is what makes the ISO 8608 road with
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

from dataclasses import dataclass
from typing import Mapping, NamedTuple

import jax.numpy as jnp
import numpy as np

from tmdopt import checks

GROUND = "ground"
ROAD = "road"
_RESERVED = (GROUND, ROAD)

Params = Mapping[str, "jnp.ndarray | float"]


class Mass(NamedTuple):
    """A point mass at ``node`` whose value (kg) is ``params[param]``."""

    node: str
    param: str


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
    """Force of a spring or damper element, ``k (x_a - x_b)`` or ``c (v_a - v_b)``, N."""
    return Output("force", element)


class Matrices(NamedTuple):
    """Second-order matrices of ``M x'' + C x' + K x = Kr x0 + Cr x0' + Bf F``.

    Shapes: ``M, C, K`` (n, n); ``Kr, Cr`` (n,); ``Bf`` (n, m).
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


@dataclass(frozen=True)
class Model:
    """Static topology of a lumped-parameter model (hashable; safe as a jit static arg).

    Args:
        masses: the point masses; their nodes are the degrees of freedom, in order.
        springs: linear springs between nodes, :data:`GROUND` or :data:`ROAD`.
        dampers: linear dampers between nodes, :data:`GROUND` or :data:`ROAD`.
        forces: point-force inputs.

    Raises:
        ValueError: on duplicate or unknown nodes / element names, an element
            between a node and itself, or a model that has both a road input
            and a spring to fixed ground (no finite random-road response).
    """

    masses: tuple[Mass, ...]
    springs: tuple[Spring, ...] = ()
    dampers: tuple[Damper, ...] = ()
    forces: tuple[Force, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "masses", tuple(Mass(*m) for m in self.masses))
        object.__setattr__(self, "springs", tuple(Spring(*s) for s in self.springs))
        object.__setattr__(self, "dampers", tuple(Damper(*d) for d in self.dampers))
        object.__setattr__(self, "forces", tuple(Force(*f) for f in self.forces))
        nodes = [m.node for m in self.masses]
        if not nodes:
            raise ValueError("Model needs at least one mass")
        if len(set(nodes)) != len(nodes):
            raise ValueError(f"duplicate mass node in {nodes}")
        for n in nodes:
            if n in _RESERVED:
                raise ValueError(f"node name {n!r} is reserved")
        names = [e.name for e in self.springs + self.dampers]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate element name in {names}")
        for e in self.springs + self.dampers:
            if e.a not in nodes:
                raise ValueError(f"element {e.name!r}: node a={e.a!r} is not a mass node")
            if e.b not in nodes and e.b not in _RESERVED:
                raise ValueError(f"element {e.name!r}: node b={e.b!r} is unknown")
            if e.a == e.b:
                raise ValueError(f"element {e.name!r} connects node {e.a!r} to itself")
        for f in self.forces:
            if f.node not in nodes:
                raise ValueError(f"force {f.name!r}: node {f.node!r} is not a mass node")
        if self.has_road and any(s.b == GROUND for s in self.springs):
            raise ValueError(
                "a model with a road input cannot also have a spring to fixed ground "
                "(its response to a random road has infinite variance)"
            )

    # ------------------------------------------------------------------ topology
    @property
    def nodes(self) -> tuple[str, ...]:
        """Degree-of-freedom node names, in state order."""
        return tuple(m.node for m in self.masses)

    @property
    def n_dof(self) -> int:
        return len(self.masses)

    @property
    def has_road(self) -> bool:
        return any(e.b == ROAD for e in self.springs + self.dampers)

    @property
    def inputs(self) -> tuple[str, ...]:
        """Input names in order: ``"road_velocity"`` (if any road) then forces."""
        return (("road_velocity",) if self.has_road else ()) + tuple(f.name for f in self.forces)

    @property
    def param_names(self) -> tuple[str, ...]:
        seen = []
        for e in self.masses + self.springs + self.dampers:
            if e.param not in seen:
                seen.append(e.param)
        return tuple(seen)

    def _index(self, node: str) -> int:
        try:
            return self.nodes.index(node)
        except ValueError:
            raise ValueError(f"unknown node {node!r}; nodes are {self.nodes}") from None

    def element(self, name: str) -> Spring | Damper:
        for e in self.springs + self.dampers:
            if e.name == name:
                return e
        raise ValueError(f"unknown element {name!r}")

    # ------------------------------------------------------------------ numbers
    def check_params(self, params: Params) -> None:
        """Raise ValueError for a missing parameter or a concrete bad value.

        Masses and springs must be finite and > 0, dampers finite and >= 0.
        Traced values (inside ``jit``/``grad``) cannot be inspected and pass.
        """
        for p in self.param_names:
            if p not in params:
                raise ValueError(f"missing parameter {p!r}; model needs {self.param_names}")
        for m in self.masses:
            checks.positive(m.param, params[m.param])
        for s in self.springs:
            checks.positive(s.param, params[s.param])
        for d in self.dampers:
            checks.nonnegative(d.param, params[d.param])

    def stamps(self, elements) -> list:
        """Where each spring / damper enters its matrix: ``[(param, [(i, j, ±1), ...], i_road | None)]``.

        ``K[i, j] += ±param`` for each entry (``(i, i, +1)``, and for an element between two
        nodes also ``(j, j, +1), (i, j, -1), (j, i, -1)``); ``i_road``: the row of the road
        vector the element adds ``param`` to (element to :data:`ROAD`), else ``None``.
        """
        out = []
        for e in elements:
            i = self._index(e.a)
            entries = [(i, i, 1)]
            if e.b in self.nodes:
                j = self._index(e.b)
                entries += [(j, j, 1), (i, j, -1), (j, i, -1)]
            out.append((e.param, entries, i if e.b == ROAD else None))
        return out

    def linear_structure(self) -> dict:
        """The constant numpy ``(M, C, K)`` of each parameter: ``M = Σ_p params[p] M_p`` (likewise C, K).

        The same stamps as :meth:`matrices`, without any JAX operation (cheap at trace time).

        Returns:
            ``{param: (M_p, C_p, K_p)}``, each (n_dof, n_dof) float64.
        """
        n = self.n_dof
        out = {q: tuple(np.zeros((n, n)) for _ in range(3)) for q in self.param_names}
        for m in self.masses:
            out[m.param][0][self._index(m.node), self._index(m.node)] += 1.0
        for which, elements in ((1, self.dampers), (2, self.springs)):
            for param, entries, _ in self.stamps(elements):
                for i, j, sign in entries:
                    out[param][which][i, j] += sign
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
        M = jnp.diag(jnp.stack([p[m.param] for m in self.masses]))

        def stiffness(elements):
            Kmat = jnp.zeros((n, n))
            road = jnp.zeros((n,))
            for param, entries, i_road in self.stamps(elements):
                v = p[param]
                for i, j, sign in entries:
                    Kmat = Kmat.at[i, j].add(v if sign > 0 else -v)
                if i_road is not None:
                    road = road.at[i_road].add(v)
            return Kmat, road

        K, Kr = stiffness(self.springs)
        C, Cr = stiffness(self.dampers)
        Bf = np.zeros((n, len(self.forces)))
        for k, f in enumerate(self.forces):
            Bf[self._index(f.node), k] = 1.0
        return Matrices(M, C, K, Kr, Cr, jnp.asarray(Bf))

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
        minv = 1.0 / jnp.diag(mats.M)
        I = jnp.eye(n)
        A = jnp.block([[jnp.zeros((n, n)), I], [-minv[:, None] * mats.K, -minv[:, None] * mats.C]])
        cols = []
        if self.has_road:
            cols.append(jnp.concatenate([-jnp.ones(n), minv * mats.Cr])[:, None])
        if self.forces:
            cols.append(jnp.concatenate([jnp.zeros((n, len(self.forces))), minv[:, None] * mats.Bf]))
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

    def _output_row(self, o: Output, A, B, n, n_in, params):
        zc = jnp.zeros(2 * n)
        zd = jnp.zeros(n_in)
        if o.kind == "disp":
            return zc.at[self._index(o.a)].set(1.0), zd
        if o.kind == "rel":
            c = zc.at[self._index(o.a)].add(1.0)
            if o.b in self.nodes:
                c = c.at[self._index(o.b)].add(-1.0)
            elif o.b != ROAD:
                raise ValueError(f"rel output: node b={o.b!r} must be a mass node or 'road'")
            return c, zd
        if o.kind == "vel":
            return zc.at[n + self._index(o.a)].set(1.0), zd
        if o.kind == "acc":
            i = n + self._index(o.a)
            return A[i], B[i]
        if o.kind == "force":
            e = self.element(o.a)
            v = jnp.asarray(params[e.param], dtype=jnp.float64)
            off = n if isinstance(e, Damper) else 0
            c = zc.at[off + self._index(e.a)].add(v)
            d = zd
            if e.b in self.nodes:
                c = c.at[off + self._index(e.b)].add(-v)
            elif e.b == ROAD and isinstance(e, Damper):
                d = zd.at[0].set(-v)  # c (v_a - v_0): road velocity is input 0
            return c, d
        raise ValueError(f"unknown output kind {o.kind!r}")
