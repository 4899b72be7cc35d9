"""Reporting of tuning results: the comparison table, the JSON encoding, the transmissibility figure.

For every family, in its vocabulary (:attr:`tmdopt.models.families.Family.metrics`; the quarter car's Python
keys ``acc, sws, dtl, stroke, wk_acc``): JSON keys ``<name>_rms`` (``acc_rms``, ..., ``stroke_rms``) in every
metrics object, the TMD's frequency and damping ratio ``tmd_freq_hz`` and ``tmd_zeta``. :data:`SCHEMA` is the
version of the JSON written by the CLIs (README says what changed).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from tmdopt.core.fileio import atomic_write
from tmdopt.models.families import family_of
from tmdopt.tuning.optimize import Design, OptimizeResult, distinct_optima, feasible_against
from tmdopt.tuning.undetermined import UNDETERMINED_RTOL, UNDETERMINED_SPREAD

__all__ = ["FMT_MAX", "SCHEMA", "baseline_json", "baselines_json", "design_json", "fmt", "json_metrics", "plot_designs",
           "plot_plan_view", "plot_ride_diagram", "plot_transmissibility", "result_json", "table", "tmd_ratios", "undetermined_note",
           "undetermined_of", "undetermined_text"]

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


def tmd_ratios(tmd) -> tuple:
    """``(frequency sqrt(k/m)/2π Hz, damping ratio c / 2 sqrt(k m))`` of any family's TMD."""
    m, k, c = float(tmd.m), float(tmd.k), float(tmd.c)
    return math.sqrt(k / m) / (2 * math.pi), c / (2 * math.sqrt(k * m))


def design_json(design: Design, with_stroke: bool = True) -> dict:
    """``{"params", "metrics" (``<name>_rms``), "tmd_freq_hz", "tmd_zeta"}`` of one design of any family
    (``params``: the TMD's mass and the family's variables on the design)."""
    car, tmd = design.car, design.tmd
    fam = family_of(car)
    p = fam.params(car, tmd)
    params = {v: float(p[v]) for v in ("m_tmd",) + tuple(fam.variables) if v in p}
    m = dict(design.metrics)
    if tmd is None or not with_stroke:
        m.pop("stroke", None)
    out = {"params": params, "metrics": json_metrics(m)}
    if tmd is not None and with_stroke:
        out["tmd_freq_hz"], out["tmd_zeta"] = tmd_ratios(tmd)
    return out


def undetermined_of(result) -> dict:
    """``{name: (min, max)}`` of :attr:`tmdopt.tuning.optimize.OptimizeResult.undetermined`; ``{}`` for ``None``
    (a fixed design)."""
    und = getattr(result, "undetermined", None)
    return und if isinstance(und, dict) else {}


def _rtol_text() -> str:
    return f"{UNDETERMINED_RTOL:g}".replace("e-0", "e-")  # 1e-9, not 1e-09


def undetermined_note() -> str:
    """The rule of :func:`tmdopt.tuning.undetermined.undetermined_names` in words (its default tolerances)."""
    return (f"starts that reach the best objective to {_rtol_text()} put them more than "
            f"{round(100 * (UNDETERMINED_SPREAD - 1))} % apart")


def undetermined_text(results) -> str:
    """One line naming the tuned values that equally good starts did not pin down
    (:attr:`tmdopt.tuning.optimize.OptimizeResult.undetermined`), ``""`` if none.

    Args:
        results: ``{label: result}``, each as :func:`undetermined_of` takes it.
    """
    parts = [f"{label}: " + ", ".join(f"{k} {lo:.4g}-{hi:.4g}" for k, (lo, hi) in und.items())
             for label, und in ((label, undetermined_of(r)) for label, r in results.items()) if und]
    if not parts:
        return ""
    return (f"not determined (starts that reach the best objective to {_rtol_text()} put these values over this range; "
            "the printed value is one of them): " + "; ".join(parts))


def baseline_json(baseline, constraints) -> dict:
    """One fair baseline (a :class:`tmdopt.devices.baselines.Baseline`, any family): its design (tuned values
    beside the family's, metrics), description, feasibility against ``((Constraint, bound), ...)``, the
    tuned names, the share of the LQ limit's improvement (null without it), and for a tuned row its status,
    bounds reached, multipliers and undetermined names (the LQ rows also their gain)."""
    d = baseline.design
    out = design_json(d, with_stroke=d.tmd is not None)
    if "mb" in d.car._fields:
        out["params"] = {"mb": float(d.car.mb), **out["params"]}
    out["params"].update({k: float(v) for k, v in baseline.params.items()})
    ok, g = feasible_against(d, tuple((c, b) for c, b in constraints if c.metric in d.metrics))
    out.update(label=baseline.label, description=baseline.description, feasible=ok,
               constraint_margin={k: float(v) for k, v in g.items()}, tuned=list(baseline.params),
               share_of_lq_improvement=None if math.isnan(baseline.share) else float(baseline.share))
    r = baseline.result
    if r is not None:
        out.update(status=r.status, converged=bool(r.converged), objective=float(r.objective), at_bound=list(r.at_bound),
                   multipliers={k: float(v) for k, v in r.multipliers.items()},
                   undetermined={k: [lo, hi] for k, (lo, hi) in undetermined_of(r).items()})
    if baseline.gain is not None:
        out["gain"] = np.asarray(baseline.gain).tolist()
    return out


def baselines_json(bases: dict, constraints) -> dict:
    """``{name: baseline_json}`` of :func:`tmdopt.devices.baselines.baselines`, in its order.

    Raises:
        ValueError: ``bases`` is not a dict of baselines.
    """
    if not isinstance(bases, dict) or not all(hasattr(b, "design") and hasattr(b, "share") for b in bases.values()):
        raise ValueError(f"bases must be the dict of Baseline from tmdopt.devices.baselines.baselines, got {bases!r}"[:300])
    return {name: baseline_json(b, constraints) for name, b in bases.items()}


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


FMT_MAX = 1e9
"""Magnitudes from which :func:`fmt` writes ``%g``-style (5 significant digits) instead of the fixed format."""


def fmt(v, spec):
    """``v`` formatted by ``spec`` for a table (``"-"`` for None; no ``-0.00``; a magnitude of
    :data:`FMT_MAX` or more in 5 significant digits, ``1.5e+300``, not 300 digits)."""
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if math.isfinite(float(v)) and abs(float(v)) >= FMT_MAX and spec[-1:] == "f":
        return format(float(v), ".5g")
    return format(0.0 if float(format(v, spec)) == 0 else v, spec)  # no "-0.00"


def table(cols: list, names: list, constraints=(), extra_rows=()) -> str:
    """Rows of the comparison table for designs ``cols`` (of one family) titled ``names``: the family's
    device and suspension values, the TMD's frequency and damping ratio, each metric with its improvement
    over ``cols[0]`` (the family's :meth:`~tmdopt.models.families.Family.label` says how it is shown).

    ``extra_rows``: more ``(label, values per column, format spec)`` rows appended at the end
    (e.g. the share of the LQ limit's improvement)."""
    fam = family_of(cols[0].car)
    ref = cols[0].metrics

    def pct(d, key):
        return None if d is cols[0] else 100.0 * (1.0 - d.metrics[key] / ref[key])

    params = [fam.params(d.car, d.tmd) for d in cols]
    fixed = fam.params(cols[0].car, None)
    device = [v for v in fam.variables if v not in fixed]
    rows = []
    for v in fam.variables:
        label, scale, spec, _ = fam.label(v)
        rows.append((label, [None if (v in device and d.tmd is None) else scale * float(p[v]) for d, p in zip(cols, params)],
                     spec))
        if device and v == device[-1]:  # M_b after the device's values, when the masses differ
            if all(hasattr(d.car, "mb") for d in cols) and any(float(d.car.mb) != float(cols[0].car.mb) for d in cols):
                rows.append(("M_b (kg)", [float(d.car.mb) for d in cols], ".1f"))
    rows += [("TMD frequency (Hz)", [None if d.tmd is None else tmd_ratios(d.tmd)[0] for d in cols], ".4f"),
             ("TMD damping ratio", [None if d.tmd is None else tmd_ratios(d.tmd)[1] for d in cols], ".4f")]
    shown = [m for m in fam.metrics if m not in ("stroke", "wk_acc")]
    if "acc" in shown and all("wk_acc" in d.metrics for d in cols):
        shown.insert(shown.index("acc") + 1, "wk_acc")
    for m in shown:
        label, scale, spec, short = fam.label(m)
        rows += [(label, [scale * d.metrics[m] for d in cols], spec),
                 (f"  {short} improvement (%)", [pct(d, m) for d in cols], ".2f")]
    if "stroke" in fam.metrics:
        label, scale, spec, _ = fam.label("stroke")
        rows.append((label, [None if d.tmd is None else scale * d.metrics["stroke"] for d in cols], spec))
    if constraints:
        rows.append(("meets constraints", [None if d is cols[0] else ("yes" if feasible_against(
            d, tuple((c, b) for c, b in constraints if c.metric in d.metrics))[0] else "NO") for d in cols], "s"))
    rows += list(extra_rows)
    w = max(12, *(len(n) + 1 for n in names))
    lw = max(22, *(len(r[0]) + 1 for r in rows))
    lines = [f"{'':<{lw}}" + "".join(f"{n:>{w}}" for n in names)]
    for label, vals, spec in rows:
        lines.append(f"{label:<{lw}}" + "".join(f"{fmt(v, spec):>{w}}" for v in vals))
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




def plot_transmissibility(path: str, curves: list, car, f, speed: float | None = None) -> None:
    """|H(f)| per unit road displacement of the family's plotted metrics for each design, log axes, with
    the family's marked points (the quarter car's invariant points,
    :func:`tmdopt.models.quarter_car.invariant_points`); for a car with a wheelbase at ``speed``, dotted
    lines where the wheelbase filters out heave (the rear input in anti-phase, ``f = (k − ½) / τ``).

    Args:
        path: PNG path (written atomically). curves: ``[(name, plant, H)]`` with H (nf, outputs) complex in
            the plant's ``names`` order (:func:`tmdopt.models.plant.road_transmissibility`).
        car: the car (its family picks the panels, :attr:`~tmdopt.models.families.Family.plotted`). f: (nf,) Hz.
        speed: m/s, for a car with a wheelbase (the curves' speed).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fam = family_of(car)
    panels = fam.plotted or tuple((m, m) for m in fam.metrics[:3])
    marks = fam.plot_marks(car) if fam.plot_marks is not None else {}
    grid = (2, 2) if len(panels) == 4 else (1, len(panels))
    fig, axes = plt.subplots(*grid, figsize=(9.0, 6.5) if grid == (2, 2) else (11.0 / 3 * len(panels), 3.4), squeeze=False)
    axes = axes.ravel()
    for name, plant, H in curves:
        for (m, _), ax in zip(panels, axes):
            if m in plant.names:
                ax.loglog(f, np.abs(np.asarray(H)[:, plant.names.index(m)]), label=name, lw=1.0)
    for (m, _), ax in zip(panels, axes):
        if m in marks:
            fi, v = marks[m]
            ax.plot([fi], [v], "ko", ms=6, mfc="none", label="invariant point")
            ax.annotate(f"{fi:.2f} Hz", (fi, v), textcoords="offset points", xytext=(5, 8), fontsize=7)
    plant = fam.plant(0)
    if speed is not None and plant.wheelbase:
        tau = float(plant.tau(fam.params(car, None), float(speed)))
        for ax in axes:
            for k in range(1, 8):
                if f[0] < (k - 0.5) / tau < f[-1]:
                    ax.axvline((k - 0.5) / tau, color="0.35", lw=0.8, ls=":")
        fig.suptitle(f"at {speed:g} m/s (dotted: f = (k - 1/2) / tau, tau = {1e3 * tau:.0f} ms: heave filtered out by "
                     "the wheelbase)", fontsize=9)
    for ax, (_, t) in zip(axes, panels):
        ax.set(xlabel="frequency (Hz)", title=t)
        ax.title.set_fontsize(8)
        ax.grid(True, which="both", lw=0.3)
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=80, format="png"))
    plt.close(fig)


def plot_plan_view(path: str, outline, wheels, marks, title: str = "") -> None:
    """A top view of a body: its outline, the wheels, and marked positions (a seat, TMD positions), x
    forward (to the right), y to the left (up), the centre of gravity at the origin; metres, equal axes.

    Args:
        path: PNG path (written atomically). outline: ``((x_lo, x_hi), (y_lo, y_hi))``, m.
        wheels: ``[(x, y), ...]`` wheel centres, m. marks: ``{label: (x, y)}``, m. title: the figure's title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (xl, xh), (yl, yh) = outline
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.add_patch(plt.Rectangle((xl, yl), xh - xl, yh - yl, fill=False, lw=1.2, color="0.3"))
    for x, y in wheels:
        ax.add_patch(plt.Rectangle((x - 0.3, y - 0.1), 0.6, 0.2, color="0.55"))
    ax.plot([0], [0], "k+", ms=12, label="CG")
    for (label, (x, y)), marker in zip(marks.items(), itertools.cycle("osD^v<>p*h")):
        ax.plot([x], [y], marker, ms=8, label=f"{label} ({x:+.2f}, {y:+.2f}) m")
    ax.set(xlabel="x (m, forward)", ylabel="y (m, left)", title=title, aspect="equal")
    ax.set_xlim(xl - 0.5, xh + 0.5)
    ax.set_ylim(yl - 0.4, yh + 0.4)
    ax.title.set_fontsize(9)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=80, format="png"))
    plt.close(fig)


def plot_ride_diagram(path: str, rows: list, passive: dict, x: str = "sws", y: str = "acc", c: str = "dtl",
                      labels=("SWS", "body acceleration", "DTL")) -> None:
    """Ride diagram: one metric against another (marker colour: a third), every design relative to passive
    (default the quarter car's body acceleration against SWS, colour DTL).

    Args:
        path: PNG path. rows: ``[(name, metrics)]``. passive: the passive metrics.
        x, y, c: the metrics on the axes and in colour. labels: their names in the axis titles.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    xs = [100 * m[x] / passive[x] for _, m in rows]
    ys = [100 * m[y] / passive[y] for _, m in rows]
    cs = [100 * m[c] / passive[c] for _, m in rows]
    sc = ax.scatter(xs, ys, c=cs, cmap="viridis", s=40, edgecolors="k", linewidths=0.5)
    for (name, _), xi, yi in zip(rows, xs, ys):
        ax.annotate(name, (xi, yi), textcoords="offset points", xytext=(4, 3), fontsize=7)
    ax.axvline(100, color="gray", lw=0.5, ls="--")
    ax.axhline(100, color="gray", lw=0.5, ls="--")
    ax.set(xlabel=f"{labels[0]} RMS (% of passive)", ylabel=f"{labels[1]} RMS (% of passive)",
           title=f"ride diagram (colour: {labels[2]} RMS, % of passive)")
    fig.colorbar(sc, ax=ax)
    ax.grid(True, lw=0.3)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=80, format="png"))
    plt.close(fig)
