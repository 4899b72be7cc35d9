"""Reporting of tuning results: the comparison table, the JSON encoding, the transmissibility figure.

One vocabulary (:data:`tmdopt.models.plant.METRICS`): Python keys ``acc, sws, dtl, stroke, wk_acc``;
JSON keys ``<name>_rms`` (``acc_rms``, ..., ``stroke_rms``) in every metrics object, the
TMD's frequency and damping ratio ``tmd_freq_hz`` and ``tmd_zeta``. :data:`SCHEMA` is the
version of the JSON written by the CLIs (README says what changed).
"""

from __future__ import annotations

import numpy as np

from tmdopt.core.fileio import atomic_write
from tmdopt.tuning.optimize import Design, OptimizeResult, distinct_optima, feasible_against
from tmdopt.tuning.plants import UNDETERMINED_RTOL, UNDETERMINED_SPREAD

__all__ = ["SCHEMA", "baseline_json", "design_json", "device_json", "fmt", "json_metrics", "plot_designs", "plot_ride_diagram",
           "plot_transmissibility", "result_json", "table", "undetermined_note", "undetermined_of", "undetermined_text"]

SCHEMA = 3
"""Version of the JSON documents (``"schema"`` key). 3: one vocabulary across families: the half
car's ``acc_rms`` is the body's acceleration at the CG (as the quarter car's; 2 called it
``heave_acc_rms``) and ``seat_acc_rms`` the body's at the seat (2: ``acc_rms``); the half car's
default objective is ``seat_acc``; the files are strict JSON: a non-finite value (a diverged or
unavailable one, e.g. the time-domain tuning's ``stroke_rms``) is ``null`` (2 wrote ``Infinity`` /
``NaN``, which strict parsers reject). 2: every metrics object uses ``<name>_rms`` keys (also
``optima[].metrics``), the TMD stroke moved into ``metrics`` as ``stroke_rms``, the TMD frequency is
``tmd_freq_hz`` / ``tmd_zeta`` everywhere."""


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


def undetermined_of(result) -> dict:
    """``{name: (min, max)}`` of :attr:`tmdopt.tuning.plants.PlantResult.undetermined` for a PlantResult or a
    result wrapping one as ``.result`` (:class:`~tmdopt.devices.lq.LQResult`); ``{}`` for any other (a retune,
    ``None``)."""
    for r in (result, getattr(result, "result", None)):
        und = getattr(r, "undetermined", None)
        if isinstance(und, dict):
            return und
    return {}


def _rtol_text() -> str:
    return f"{UNDETERMINED_RTOL:g}".replace("e-0", "e-")  # 1e-9, not 1e-09


def undetermined_note() -> str:
    """The rule of :func:`tmdopt.tuning.plants.undetermined_names` in words (its default tolerances)."""
    return (f"starts that reach the best objective to {_rtol_text()} put them more than "
            f"{round(100 * (UNDETERMINED_SPREAD - 1))} % apart")


def undetermined_text(results) -> str:
    """One line naming the tuned values that equally good starts did not pin down
    (:attr:`tmdopt.tuning.plants.PlantResult.undetermined`), ``""`` if none.

    Args:
        results: ``{label: result}``, each as :func:`undetermined_of` takes it.
    """
    parts = [f"{label}: " + ", ".join(f"{k} {lo:.4g}-{hi:.4g}" for k, (lo, hi) in und.items())
             for label, und in ((label, undetermined_of(r)) for label, r in results.items()) if und]
    if not parts:
        return ""
    return (f"not determined (starts that reach the best objective to {_rtol_text()} put these values over this range; "
            "the printed value is one of them): " + "; ".join(parts))


def device_json(baseline, constraints) -> dict:
    """A tuned device or the LQ limit (a :class:`tmdopt.devices.baselines.Baseline`): its tuned values
    (``params``; the LQ weights for ``lq``, with its gain), metrics, status and feasibility."""
    out = design_json(baseline.design, with_stroke=baseline.design.tmd is not None)
    out["params"] = {**out["params"], **{k: float(v) for k, v in baseline.params.items()}}
    ok, g = feasible_against(baseline.design, constraints)
    out.update(description=baseline.description, feasible=ok, constraint_margin={k: float(v) for k, v in g.items()},
               tuned=list(baseline.params))
    r = baseline.result
    inner = getattr(r, "result", r)  # LQResult wraps the PlantResult of its weight search
    if inner is not None and hasattr(inner, "converged"):
        out.update(converged=bool(inner.converged), at_bound=list(inner.at_bound),
                   multipliers={k: float(v) for k, v in inner.multipliers.items()},
                   undetermined={k: [lo, hi] for k, (lo, hi) in undetermined_of(inner).items()})
    if hasattr(r, "gain"):
        out["weights"] = {k: float(v) for k, v in r.weights.items()}
        out["gain"] = [float(x) for x in np.asarray(r.gain)]
    return out


def baseline_json(design: Design, constraints, label: str) -> dict:
    """A fixed baseline design with its feasibility against ``((Constraint, bound), ...)``."""
    out = design_json(design)
    out["params"] = {"mb": float(design.car.mb), **out["params"]}
    ok, g = feasible_against(design, constraints)
    out.update(description=label, feasible=ok, constraint_margin={k: float(v) for k, v in g.items()})
    return out


def result_json(r: OptimizeResult) -> dict:
    """An :class:`~tmdopt.tuning.optimize.OptimizeResult`: best design, status, constraints, distinct optima."""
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


def table(cols: list, names: list, constraints=(), extra_rows=()) -> str:
    """Rows of the comparison table for designs ``cols`` (Design or None) titled ``names``.

    ``extra_rows``: more ``(label, values per column, format spec)`` rows appended at the end
    (e.g. the share of the LQ limit's improvement)."""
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
    rows += list(extra_rows)
    w = max(12, *(len(n) + 1 for n in names))
    lines = [f"{'':<22}" + "".join(f"{n:>{w}}" for n in names)]
    for label, vals, spec in rows:
        lines.append(f"{label:<22}" + "".join(f"{fmt(v, spec):>{w}}" for v in vals))
    return "\n".join(lines)


def plot_designs(path: str, designs: list, names: list) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tmdopt.models.analysis import road_response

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




def plot_transmissibility(path: str, curves: list, car, f) -> None:
    """|H(f)| per unit road displacement of body acceleration, SWS and DTL for each design, log axes,
    with the quarter car's invariant points (:func:`tmdopt.models.quarter_car.invariant_points`) marked.

    Args:
        path: PNG path (written atomically). curves: ``[(name, H)]`` with H (nf, ≥3) complex
            (acc, SWS, DTL columns; :func:`tmdopt.models.plant.road_transmissibility`).
        car: the quarter car whose invariant points are marked. f: (nf,) Hz.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tmdopt.models.quarter_car import invariant_points

    inv = invariant_points(car)
    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.4))
    titles = ("body acceleration |acc/x0| (1/s^2)", "SWS |(x_b - x_w)/x0|", "DTL |F_t/x0| (N/m)")
    for name, H in curves:
        for j, ax in enumerate(axes):
            ax.loglog(f, np.abs(np.asarray(H)[:, j]), label=name, lw=1.0)
    for ax, key in ((axes[0], "acc"), (axes[1], "sws")):
        fi, v = inv[key]
        ax.plot([fi], [v], "ko", ms=6, mfc="none", label="invariant point")
        ax.annotate(f"{fi:.2f} Hz", (fi, v), textcoords="offset points", xytext=(5, 8), fontsize=7)
    for ax, t in zip(axes, titles):
        ax.set(xlabel="frequency (Hz)", title=t)
        ax.title.set_fontsize(8)
        ax.grid(True, which="both", lw=0.3)
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=80, format="png"))
    plt.close(fig)


def plot_ride_diagram(path: str, rows: list, passive: dict) -> None:
    """Ride diagram: body acceleration vs SWS (marker colour: DTL), every design relative to passive.

    Args:
        path: PNG path. rows: ``[(name, metrics {"acc", "sws", "dtl"})]``. passive: the passive metrics.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    x = [100 * m["sws"] / passive["sws"] for _, m in rows]
    y = [100 * m["acc"] / passive["acc"] for _, m in rows]
    c = [100 * m["dtl"] / passive["dtl"] for _, m in rows]
    sc = ax.scatter(x, y, c=c, cmap="viridis", s=40, edgecolors="k", linewidths=0.5)
    for (name, _), xi, yi in zip(rows, x, y):
        ax.annotate(name, (xi, yi), textcoords="offset points", xytext=(4, 3), fontsize=7)
    ax.axvline(100, color="gray", lw=0.5, ls="--")
    ax.axhline(100, color="gray", lw=0.5, ls="--")
    ax.set(xlabel="SWS RMS (% of passive)", ylabel="body acceleration RMS (% of passive)",
           title="ride diagram (colour: DTL RMS, % of passive)")
    fig.colorbar(sc, ax=ax)
    ax.grid(True, lw=0.3)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=80, format="png"))
    plt.close(fig)
