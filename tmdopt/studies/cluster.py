"""Run :func:`tmdopt.sweep` on a local "cluster": processes on this machine joined by ``jax.distributed``.

This is the multi-process path of :mod:`tmdopt.sweep` (the one a multi-host run takes), run on
one machine so that it can be tested and timed: ``processes`` Python processes, each with
``devices`` forced CPU devices (``XLA_FLAGS=--xla_force_host_platform_device_count``), joined by
``jax.distributed.initialize`` on the loopback address, with JAX's gloo CPU collectives
(``jax_cpu_collectives_implementation = "gloo"``). Every process evaluates the shards of its own
devices and gathers the full result; process 0 writes it. With ``processes=1`` it is a single
process with ``devices`` forced CPU devices (no ``jax.distributed``).

On a real cluster start one process per host yourself (see :mod:`tmdopt.sweep`); on CPU hosts set
``jax.config.update("jax_cpu_collectives_implementation", "gloo")`` before
``jax.distributed.initialize``, since JAX's CPU backend has no cross-process collectives
otherwise.

The worker is ``python -m tmdopt.cluster SPEC.npz OUT.npz PROCESS_ID PROCESSES PORT``.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np

from tmdopt.core import checks

SPEC_FIELDS = ("m", "k", "c", "payloads", "gd0", "speed")
"""Arrays of a sweep spec: TMD mass / stiffness / damping per design (kg, N/m, N·s/m), payloads (kg),
and per road the ISO 8608 Gd(n0) (m³) and speed (m/s); waviness 2, n0 0.1 cycles/m, the paper car."""


def sweep_spec(n_designs: int, n_payloads: int, n_roads: int, seed: int = 0) -> dict:
    """A reproducible random sweep on the paper car: ``{field: array}`` (see :data:`SPEC_FIELDS`)."""
    for name, v in (("n_designs", n_designs), ("n_payloads", n_payloads), ("n_roads", n_roads)):
        checks.integer(name, v, 1)
    checks.integer("seed", seed, 0)
    rng = np.random.default_rng(seed)
    return {"m": np.full(n_designs, 66.4), "k": rng.uniform(1e3, 6e3, n_designs), "c": rng.uniform(20.0, 400.0, n_designs),
            "payloads": np.linspace(-30.0, 120.0, n_payloads), "gd0": np.geomspace(16e-6, 1024e-6, n_roads),
            "speed": np.linspace(10.0, 30.0, n_roads)}


def sweep_of_spec(spec: dict, chunk_size: int = 8192):
    """``tmdopt.sweep`` of a spec in this process; returns the :class:`~tmdopt.models.analysis.Metrics`."""
    from tmdopt.models.quarter_car import TMD, QuarterCar
    from tmdopt.roads.psd import RoadPSD
    from tmdopt.studies.sweep import sweep

    designs = TMD(spec["m"], spec["k"], spec["c"])
    roads = RoadPSD(spec["gd0"], spec["speed"], 2.0, 0.1)
    return sweep(QuarterCar.paper(), designs, spec["payloads"], roads, chunk_size=chunk_size)


_WORKER = "import sys; from tmdopt.studies.cluster import run_worker; sys.exit(run_worker(sys.argv[1:]))"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def forced_devices_flags(flags: str, devices: int) -> str:
    """``XLA_FLAGS`` for a process with ``devices`` forced CPU devices that compiles as this one does: ``flags`` (this
    process's) with any device count replaced, so that a sharded result is bit for bit the one-process one."""
    keep = [f for f in str(flags).split() if not f.startswith("--xla_force_host_platform_device_count")]
    return " ".join(keep + [f"--xla_force_host_platform_device_count={int(devices)}"])


def local_sweep(spec: dict, processes: int = 2, devices: int = 2, chunk_size: int = 8192, timeout: float = 300.0) -> dict:
    """Run the sweep of ``spec`` in ``processes`` local processes with ``devices`` CPU devices each.

    Args:
        spec: see :func:`sweep_spec`.
        processes: number of processes (1: no ``jax.distributed``).
        devices: forced CPU devices per process.
        chunk_size: points per device per chunk.
        timeout: s, for the whole run.

    Returns:
        ``{"ok": bool, "result": (3, n_d, n_p, n_r) array or None (acc, sws, dtl stacked),
        "sweep_s": the slowest process's time inside ``tmdopt.sweep`` (s), "wall_s": launch to
        finish (s), "error": None or the last lines of the failing process's stderr}``.
    """
    if not isinstance(spec, dict) or not all(k in spec for k in ("m", "k", "c", "payloads", "gd0", "speed")):
        raise ValueError(f"spec must be a dict from sweep_spec, got {type(spec).__name__}")
    checks.integer("processes", processes, 1, 64, "64 local processes")
    checks.integer("devices", devices, 1, 64, "64 devices")
    checks.integer("chunk_size", chunk_size, 1)
    checks.positive("timeout", timeout)
    with tempfile.TemporaryDirectory(prefix="tmdopt-cluster-") as tmp:
        spec_path, out_path = os.path.join(tmp, "spec.npz"), os.path.join(tmp, "out.npz")
        np.savez(spec_path, **{f: np.asarray(spec[f]) for f in SPEC_FIELDS}, chunk_size=chunk_size)
        env = dict(os.environ, XLA_FLAGS=forced_devices_flags(os.environ.get("XLA_FLAGS", ""), devices), TMDOPT_CACHE="0")
        port = str(_free_port())
        t0 = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-c", _WORKER, spec_path, out_path, str(i), str(processes), port],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
                 for i in range(processes)]
        outs = []
        for p in procs:
            try:
                outs.append(p.communicate(timeout=timeout))
            except subprocess.TimeoutExpired:
                for q in procs:
                    q.kill()
                return {"ok": False, "result": None, "sweep_s": None, "wall_s": time.perf_counter() - t0,
                        "error": f"timed out after {timeout} s"}
        wall = time.perf_counter() - t0
        failed = [(p, o) for p, o in zip(procs, outs) if p.returncode != 0]
        if failed:
            err = "\n".join(failed[0][1][1].strip().splitlines()[-6:])
            return {"ok": False, "result": None, "sweep_s": None, "wall_s": wall, "error": err}
        times = [float(line.split()[1]) for _, (so, _) in zip(procs, outs) for line in so.splitlines()
                 if line.startswith("sweep_s ")]
        with np.load(out_path) as f:
            result = f["result"]
        return {"ok": True, "result": result, "sweep_s": max(times), "wall_s": wall, "error": None}


def run_worker(argv) -> int:
    """One process of :func:`local_sweep` (run in a fresh interpreter): ``argv`` = spec path, output path,
    process id, number of processes, coordinator port. Returns the exit code."""
    spec_path, out_path, pid, n = argv[0], argv[1], int(argv[2]), int(argv[3])
    port = argv[4]
    import jax

    if n > 1:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
        jax.distributed.initialize(coordinator_address=f"127.0.0.1:{port}", num_processes=n, process_id=pid)
    with np.load(spec_path) as f:
        spec = {k: f[k] for k in SPEC_FIELDS}
        chunk = int(f["chunk_size"])
    sweep_of_spec(spec, chunk)  # compile (and warm) first: the timing below is the sweep alone
    t0 = time.perf_counter()
    res = sweep_of_spec(spec, chunk)
    print(f"sweep_s {time.perf_counter() - t0!r}", flush=True)
    if pid == 0:
        from tmdopt.core.fileio import atomic_write

        atomic_write(out_path, lambda tmp: np.savez(tmp, result=np.stack(res)))
    if n > 1:
        jax.distributed.shutdown()
    return 0
