"""Reporting of tuning results: the comparison table, the JSON encoding, the transmissibility figure.

One vocabulary (:data:`tmdopt.problem.METRICS`): Python keys ``acc, sws, dtl, stroke, wk_acc``;
JSON keys ``<name>_rms`` (``acc_rms``, ..., ``stroke_rms``) in every metrics object, the
TMD's frequency and damping ratio ``tmd_freq_hz`` and ``tmd_zeta``. :data:`SCHEMA` is the
version of the JSON written by the CLIs (README says what changed).
"""

from __future__ import annotations

import numpy as np

from tmdopt.fileio import atomic_write
from tmdopt.optimize import Design, OptimizeResult, distinct_optima, feasible_against

__all__ = ["SCHEMA", "baseline_json", "design_json", "fmt", "json_metrics", "plot_designs", "result_json", "table"]

SCHEMA = 2
"""Version of the JSON documents (``"schema"`` key). 2: every metrics object uses ``<name>_rms``
keys (also ``optima[].metrics``), the TMD stroke moved into ``metrics`` as ``stroke_rms``, the TMD
frequency is ``tmd_freq_hz`` / ``tmd_zeta`` everywhere."""


def json_metrics(metrics: dict) -> dict:
    """``{name: value}`` -> ``{name_rms: value}``."""
    return {f"{k}_rms": float(v) for k, v in metrics.items()}


def design_json(design: Design, with_stroke: bool = True) -> dict:
    """``{"params", "metrics" (``<name>_rms``), "tmd_freq_hz", "tmd_zeta"}`` of one design."""
    car, tmd = design.car, design.tmd
    params = {"ks": float(car.ks), "cb": float(car.cb)}
    if tmd is not None:
        params = {"m_tmd": float(tmd.m), "k_tmd": float(tmd.k), "c_tmd": float(tmd.c), **params}
    m = dict(design.metrics)
    if tmd is None or not with_stroke:
        m.pop("stroke", None)
    out = {"params": params, "metrics": json_metrics(m)}
    if tmd is not None and with_stroke:
        out["tmd_freq_hz"] = float(tmd.freq_hz)
        out["tmd_zeta"] = float(tmd.zeta)
    return out


def baseline_json(design: Design, constraints, label: str) -> dict:
    """A fixed baseline design with its feasibility against ``((Constraint, bound), ...)``."""
    out = design_json(design)
    out["params"] = {"mb": float(design.car.mb), **out["params"]}
    ok, g = feasible_against(design, constraints)
    out.update(description=label, feasible=ok, constraint_margin={k: float(v) for k, v in g.items()})
    return out


def result_json(r: OptimizeResult) -> dict:
    """An :class:`~tmdopt.optimize.OptimizeResult`: best design, status, constraints, distinct optima."""
    out = design_json(r.design)
    optima = []
    for d in distinct_optima(r):
        d = dict(d)
        d["metrics"] = json_metrics(d["metrics"])
        optima.append(d)
    out.update(
        converged=r.converged, feasible=r.feasible, iterations=r.iterations, history=r.history,
        status=r.status, objective=r.objective, inner_iterations=r.inner_iterations,
        tuned=list(r.tune), at_bound=list(r.at_bound), best_start=r.best_index,
        constraints={str(c): {"bound": b, "value": r.design.metrics[c.metric], "active": bool(r.design.metrics[c.metric] >= b * (1 - 1e-6))}
                     for c, b in r.constraints},
        starts={"count": int(len(r.starts["objective"])), "converged": int(np.sum(r.starts["converged"])),
                "feasible": int(np.sum(r.starts["feasible"])), "optima": optima},
    )
    return out


def fmt(v, spec):
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    return format(0.0 if float(format(v, spec)) == 0 else v, spec)  # no "-0.00"


def table(cols: list, names: list, constraints=()) -> str:
    """Rows of the comparison table for designs ``cols`` (Design or None) titled ``names``."""
    ref = cols[0].metrics

    def pct(d, key):
        return None if d is cols[0] else 100.0 * (1.0 - d.metrics[key] / ref[key])

    rows = [
        ("K_TMD (N/m)", [None if d.tmd is None else float(d.tmd.k) for d in cols], ".1f"),
        ("C_TMD (N*s/m)", [None if d.tmd is None else float(d.tmd.c) for d in cols], ".2f"),
        ("K_s (N/m)", [float(d.car.ks) for d in cols], ".1f"),
        ("C_b (N*s/m)", [float(d.car.cb) for d in cols], ".1f"),
        ("TMD frequency (Hz)", [None if d.tmd is None else float(d.tmd.freq_hz) for d in cols], ".4f"),
        ("TMD damping ratio", [None if d.tmd is None else float(d.tmd.zeta) for d in cols], ".4f"),
        ("acc RMS (m/s^2)", [d.metrics["acc"] for d in cols], ".4f"),
        ("  acc improvement (%)", [pct(d, "acc") for d in cols], ".2f"),
        ("SWS RMS (mm)", [1e3 * d.metrics["sws"] for d in cols], ".4f"),
        ("  SWS improvement (%)", [pct(d, "sws") for d in cols], ".2f"),
        ("DTL RMS (N)", [d.metrics["dtl"] for d in cols], ".2f"),
        ("  DTL improvement (%)", [pct(d, "dtl") for d in cols], ".2f"),
        ("TMD stroke RMS (mm)", [None if d.tmd is None else 1e3 * d.metrics["stroke"] for d in cols], ".3f"),
    ]
    if all("wk_acc" in d.metrics for d in cols):
        rows[9:9] = [("a_w RMS, ISO 2631 Wk", [d.metrics["wk_acc"] for d in cols], ".4f"),
                     ("  a_w improvement (%)", [pct(d, "wk_acc") for d in cols], ".2f")]
    if any(float(d.car.mb) != float(cols[0].car.mb) for d in cols):
        rows.insert(2, ("M_b (kg)", [float(d.car.mb) for d in cols], ".1f"))
    if constraints:
        rows.append(("meets constraints", [None if d is cols[0] else ("yes" if feasible_against(d, constraints)[0] else "NO")
                                           for d in cols], "s"))
    w = max(12, *(len(n) + 1 for n in names))
    lines = [f"{'':<22}" + "".join(f"{n:>{w}}" for n in names)]
    for label, vals, spec in rows:
        lines.append(f"{label:<22}" + "".join(f"{fmt(v, spec):>{w}}" for v in vals))
    return "\n".join(lines)


def plot_designs(path: str, designs: list, names: list) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tmdopt.analysis import road_response

    f = np.logspace(np.log10(0.3), np.log10(30.0), 400)
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.2))
    for d, n in zip(designs, names):
        H = road_response(d.car, d.tmd, f)
        axes[0].loglog(f, np.abs(np.asarray(H.acc)), label=n)
        axes[1].loglog(f, np.abs(np.asarray(H.sws)), label=n)
    axes[0].set(xlabel="frequency (Hz)", ylabel="|acc / x0| (1/s^2)", title="body acceleration")
    axes[1].set(xlabel="frequency (Hz)", ylabel="|SWS / x0|", title="suspension working space")
    for a in axes:
        a.grid(True, which="both", lw=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=80, format="png"))
    plt.close(fig)


