"""Large sweeps of exact ride metrics (designs × payloads × roads), sharded over devices.

:func:`sweep` evaluates the H2 metrics (or the ISO 2631-1 weighted ones) of every
combination of TMD design, payload (mass added to the body) and road on the
full grid ``(n_designs, n_payloads, n_roads)``. The grid is flattened and
processed in chunks; each chunk is one ``jax.Array`` sharded along a 1-D
:class:`jax.sharding.Mesh` over the devices (``NamedSharding(mesh,
PartitionSpec("points"))``), so every device evaluates ``chunk_size`` points of
the chunk with the same compiled program. Because each device always sees the
same shard shape, the results are bitwise identical on one device and on
several (the tests check this on 4 forced CPU devices). A progress bar (tqdm)
goes to stderr when it is a terminal (``progress=None``) or when asked.

Memory: the host never builds the full grid of inputs, only one chunk of
``chunk_size × n_devices`` points at a time; the output arrays of
``n_designs·n_payloads·n_roads`` float64 per metric are the only large objects.

Several devices on one machine
    Nothing to do: ``sweep`` uses ``jax.devices()`` (all GPUs, or
    ``XLA_FLAGS=--xla_force_host_platform_device_count=N`` CPU devices, which
    must be set before JAX is imported).

Several machines (multi-host / multi-process)
    Start the same script once per process and call, before any other JAX
    call::

        import jax
        jax.distributed.initialize(
            coordinator_address="10.0.0.1:1234",  # host:port of process 0
            num_processes=4,
            process_id=int(os.environ["RANK"]),    # 0 .. num_processes-1
        )
        import tmdopt
        res = tmdopt.sweep(car, designs, payloads, roads)  # same arguments on every process

    (On SLURM, Cloud TPU pods and other clusters JAX can detect the three
    arguments: ``jax.distributed.initialize()``.) ``jax.devices()`` then lists
    the devices of *all* processes and the mesh spans them. Each process builds
    only the shards of its own devices from the (deterministic) grid with
    ``jax.make_array_from_callback``, and the results are gathered back to
    every process with ``jax.experimental.multihost_utils.process_allgather``,
    so every process returns the full result. Every process must pass the same
    arguments. On CPU hosts JAX needs its gloo collectives for the gather:
    ``jax.config.update("jax_cpu_collectives_implementation", "gloo")`` before
    ``jax.distributed.initialize``. :mod:`tmdopt.studies.cluster` runs this path with
    several processes on one machine (loopback address); the tests check that
    2 processes × 2 CPU devices give the one-process result bit for bit.
"""

from __future__ import annotations

import functools

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from tmdopt.core import checks
from tmdopt.core.progress import counter
from tmdopt.models.analysis import Metrics
from tmdopt.models.comfort import WkMetrics, wk_metrics_unchecked
from tmdopt.systems.h2 import road_h2_squared, safe_sqrt
from tmdopt.models.quarter_car import TMD, QuarterCar, quarter_car_model, quarter_car_outputs, quarter_car_params
from tmdopt.roads.psd import RoadPSD

SWEEP_METRICS = ("h2", "wk")
"""Metric sets of :func:`sweep`: ``"h2"`` (acc, sws, dtl) or ``"wk"`` (adds the ISO 2631-1 ``wk_acc``)."""


def _h2_point(car, tmd, road):
    # the closed-form coefficients of tmdopt.h2_metrics (elementwise; ~30x cheaper per point than
    # Faddeev-LeVerrier on the state space under vmap)
    var = road_h2_squared(quarter_car_model(True), quarter_car_params(car, tmd), quarter_car_outputs(True)[:3])
    return Metrics(*safe_sqrt(var * road.velocity_intensity))


def _point(metric, car, tmd, road):
    return _h2_point(car, tmd, road) if metric == "h2" else wk_metrics_unchecked(car, tmd, road)


def _as_1d(name: str, x) -> np.ndarray:
    checks.real(name, x)
    a = np.asarray(x, dtype=np.float64)
    if a.ndim > 1:
        raise ValueError(f"{name} must be a scalar or 1-D, got shape {a.shape}")
    return a.reshape(-1)


def _fields_1d(tree, prefix: str):
    cols = {f: _as_1d(f"{prefix}.{f}", v) for f, v in tree._asdict().items()}
    n = max(c.size for c in cols.values())
    for f, c in cols.items():
        if c.size not in (1, n):
            raise ValueError(f"{prefix}.{f} has {c.size} entries, others have {n}")
    return {f: np.broadcast_to(c, (n,)) for f, c in cols.items()}, n


def sweep(car: QuarterCar, designs: TMD, payloads, roads: RoadPSD, metric: str = "h2",
          chunk_size: int = 8192, progress: bool | None = None, devices=None):
    """Exact ride metrics of every (design, payload, road) combination, sharded over devices.

    Args:
        car: the unloaded quarter car (scalar fields).
        designs: :class:`~tmdopt.models.quarter_car.TMD` whose fields are scalars or 1-D arrays
            broadcasting to ``(n_designs,)``.
        payloads: scalar or (n_payloads,) masses added to the body M_b, kg
            (negative removes mass; ``M_b + payload`` must stay > 0), e.g.
            ``car.mb * np.linspace(-0.1, 0.4, 11)``.
        roads: :class:`~tmdopt.roads.psd.RoadPSD` with fields broadcasting to
            ``(n_roads,)`` (waviness 2), e.g. several classes and speeds.
        metric: ``"h2"`` (:class:`~tmdopt.models.analysis.Metrics`: acc, SWS, DTL) or
            ``"wk"`` (:class:`~tmdopt.models.comfort.WkMetrics`: a_w, acc, SWS, DTL).
        chunk_size: points per device per chunk (the compiled batch size).
        progress: show the stderr progress bar (tqdm); ``None``: when stderr is a terminal or progress
            is on (:mod:`tmdopt.core.progress`).
        devices: devices to shard over (default ``jax.devices()``, all processes).

    Returns:
        ``Metrics`` or ``WkMetrics`` of numpy float64 arrays shaped
        ``(n_designs, n_payloads, n_roads)``; ``inf`` marks unstable designs.

    Raises:
        ValueError: non-physical concrete inputs, non-positive loaded mass, bad
            metric, chunk size or device list.
    """
    if metric not in SWEEP_METRICS:
        raise ValueError(f"metric must be one of {SWEEP_METRICS}, got {metric!r}")
    if not isinstance(chunk_size, (int, np.integer)) or isinstance(chunk_size, bool) or chunk_size < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    checks.instance("car", car, QuarterCar)
    checks.instance("designs", designs, TMD)
    checks.instance("roads", roads, RoadPSD)
    car.check()
    for f, v in car._asdict().items():
        if np.ndim(v) != 0:
            raise ValueError(f"car.{f} must be a scalar in sweep (use payloads for mass variation), got shape {np.shape(v)}")
    designs.check()
    roads.check()
    if not np.all(np.asarray(roads.waviness) == 2.0):
        raise ValueError(f"sweep needs road waviness 2 (white road velocity), got {roads.waviness!r}")
    pay = _as_1d("payloads", payloads)
    checks.finite("payloads", pay)
    loaded = float(car.mb) + pay
    if not np.all(loaded > 0):
        raise ValueError(f"payloads must keep M_b + payload > 0, got M_b + payload = {loaded[loaded <= 0][:3].tolist()}")
    dcols, n_d = _fields_1d(designs, "designs")
    rcols, n_r = _fields_1d(roads, "roads")
    n_p = pay.size
    devices = list(jax.devices() if devices is None else devices)
    if not devices:
        raise ValueError("devices must not be empty")

    shape = (n_d, n_p, n_r)
    total = n_d * n_p * n_r
    n_dev = len(devices)
    per_chunk = int(chunk_size) * n_dev
    n_chunks = -(-total // per_chunk)
    mesh = Mesh(np.array(devices), ("points",))
    sharding = NamedSharding(mesh, PartitionSpec("points"))
    kernel = _kernel(metric, tuple(float(v) for v in car), sharding)

    def host_chunk(k):
        idx = np.arange(k * per_chunk, (k + 1) * per_chunk)
        idx = np.minimum(idx, total - 1)  # pad the last chunk with the last point
        i_d, i_p, i_r = np.unravel_index(idx, shape)
        cols = [dcols[f][i_d] for f in dcols] + [pay[i_p]] + [rcols[f][i_r] for f in rcols]
        return np.stack(cols)  # (n_fields, per_chunk)

    def device_chunk(host):
        return jax.make_array_from_callback(host.shape, NamedSharding(mesh, PartitionSpec(None, "points")),
                                            lambda index: host[index])

    def fetch(out):
        if all(a.is_fully_addressable for a in out):
            return [np.asarray(a) for a in out]
        from jax.experimental import multihost_utils

        return [np.asarray(a) for a in multihost_utils.process_allgather(out, tiled=True)]

    fields = WkMetrics._fields if metric == "wk" else Metrics._fields
    result = np.empty((len(fields), total))
    with counter(n_chunks, "sweep", "chunks", progress) as done:
        pending = None
        for k in range(n_chunks + 1):
            current = (k, kernel(device_chunk(host_chunk(k)))) if k < n_chunks else None  # dispatch (async)
            if pending is not None:
                j, out = pending
                vals = fetch(out)
                lo, hi = j * per_chunk, min((j + 1) * per_chunk, total)
                for i, v in enumerate(vals):
                    result[i, lo:hi] = v[: hi - lo]
                done(j + 1)
            pending = current
    out_type = WkMetrics if metric == "wk" else Metrics
    return out_type(*(r.reshape(shape) for r in result))


@functools.lru_cache(maxsize=32)
def _kernel(metric: str, car: tuple, sharding: NamedSharding):
    """Compiled, sharded evaluation of one chunk (cached per metric, car and device set)."""
    base = QuarterCar(*car)

    def one(m, k, c, payload, gd0, speed, waviness, n0):
        loaded = base._replace(mb=base.mb + payload)
        return _point(metric, loaded, TMD(m, k, c), RoadPSD(gd0, speed, waviness, n0))

    return jax.jit(lambda cols: jax.vmap(one)(*cols), out_shardings=sharding)
