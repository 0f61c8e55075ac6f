"""A `scarab.sweep.Sweep` as a table, JSON-ready data and figures (PNG data URIs): error
against wall-clock cost per code with the Pareto front marked, and every error against the
time step with the observed order of convergence."""

import numpy as np

from scarab.accuracy import METRICS

from .figures import png_uri  # first: it selects matplotlib's file-only backend

import matplotlib.pyplot as plt  # noqa: E402  (isort: skip)

HEADER = ["code", "precision", "damping_Ns_per_m", "dt_s", "status", "steps", "wall_clock_s",
          *[column for column, _, _ in METRICS.values()], "pareto", "meets_accuracy", "notes"]


def _meets(sweep, point):
    error = point.errors[sweep.metric]
    return bool(sweep.accuracy is not None and point.status == "ran" and error <= sweep.accuracy)


def rows(sweep):
    """One row of HEADER per point (NaN where a value is missing)."""
    return [
        [p.setting.code, p.setting.precision, "" if p.setting.damping is None else p.setting.damping, p.setting.dt,
         p.status, p.steps if p.steps is not None else "",
         p.cost, *[float(p.errors[name]) for name in METRICS], bool(front), _meets(sweep, p),
         "; ".join(([p.reason] if p.reason else []) + p.notes)]
        for p, front in zip(sweep.points, sweep.front)
    ]


def cheapest_rows(sweep):
    """Per code: the cheapest point meeting the accuracy, or None."""
    return [(code, None if k is None else sweep.points[k]) for code, k in sweep.cheapest.items()]


def as_dict(sweep):
    """Everything the sweep section shows, as data (NaN for missing values)."""
    column, unit, description = METRICS[sweep.metric]
    return {
        "case": {"name": sweep.case_name, "file": sweep.case_file},
        "metric": {"name": sweep.metric, "column": column, "unit": unit, "description": description},
        "accuracy": sweep.accuracy,
        "accuracy_source": sweep.accuracy_source,
        "reference_trajectory": sweep.reference,
        "trace_interval_s": sweep.trace_interval,
        "points": [dict(zip(HEADER, row)) | {"folder": p.folder} for row, p in zip(rows(sweep), sweep.points)],
        "observed_order": sweep.orders,
        "cheapest": {code: None if p is None else {"precision": p.setting.precision, "damping": p.setting.damping,
                                                   "dt_s": p.setting.dt,
                                                   "wall_clock_s": p.cost, "error": p.errors[sweep.metric]}
                     for code, p in cheapest_rows(sweep)},
        "provenance": sweep.provenance,
    }


def _ran(sweep, series):
    return sorted((p for p in sweep.points if p.status == "ran" and p.setting.series == series),
                  key=lambda p: p.setting.dt)


def _positive(values):
    values = np.asarray(values, dtype=float)
    return np.where(values > 0.0, values, np.nan)


def error_against_cost(sweep):
    """Headline error against wall clock, log-log, one curve per series; the Pareto front
    ringed and joined, the accuracy as a dashed line."""
    column, unit, description = METRICS[sweep.metric]
    fig, ax = plt.subplots(figsize=(8, 5))
    drawn = False
    for series in sweep.series():
        points = _ran(sweep, series)
        error = _positive([p.errors[sweep.metric] for p in points])
        if np.isfinite(error).any():
            ax.loglog([p.cost for p in points], error, "o-", label=series, ms=5)
            for p, e in zip(points, error):
                if np.isfinite(e):
                    ax.annotate(f"{p.setting.dt:.3g} s", (p.cost, e), fontsize=7, xytext=(4, 3),
                                textcoords="offset points")
            drawn = True
    if not drawn:
        plt.close(fig)
        return None
    front = sorted((p for p, on in zip(sweep.points, sweep.front) if on), key=lambda p: p.cost)
    if front:
        cost, error = [p.cost for p in front], _positive([p.errors[sweep.metric] for p in front])
        ax.step(cost, error, "k:", where="post", lw=1)
        ax.loglog(cost, error, "o", ms=12, mfc="none", mec="k", label="Pareto front")
    if sweep.accuracy is not None:
        ax.axhline(sweep.accuracy, color="firebrick", ls="--", lw=1, label=f"accuracy {sweep.accuracy:.3g} {unit}")
    ax.set_xlabel("wall clock per run (s)")
    ax.set_ylabel(f"{sweep.metric} error ({unit})")
    ax.legend(fontsize=8)
    return f"What accuracy costs: {description} against wall clock (labels: time step)", png_uri(fig)


def error_against_step(sweep):
    """Every error against the time step, log-log, one panel per error, with each series'
    observed order of convergence."""
    metrics = [m for m in METRICS if any(p.status == "ran" and p.errors[m] > 0.0 for p in sweep.points)]
    if not metrics:
        return None
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.6 * len(metrics), 3.4), squeeze=False, layout="constrained")
    for ax, metric in zip(axes[0], metrics):
        for series in sweep.series():
            points = _ran(sweep, series)
            order = sweep.orders[series][metric]
            label = f"{series} (order {order:.2f})" if order is not None else f"{series} (order -)"
            ax.loglog([p.setting.dt for p in points], _positive([p.errors[metric] for p in points]), "o-",
                      ms=4, label=label)
        ax.set_title(f"{metric} ({METRICS[metric][1]})", fontsize=9)
        ax.set_xlabel("dt (s)")
        ax.legend(fontsize=6)
    return "Errors against the time step, with the observed order of convergence", png_uri(fig)


def all_figures(sweep):
    """[(title, data URI)] of the sweep's figures that have data."""
    return [f for f in (error_against_cost(sweep), error_against_step(sweep)) if f is not None]


def order_cells(sweep):
    """Rows (series, then per metric the order to two decimals, or "-") for the order table."""
    return [[series] + ["-" if o is None else f"{o:.2f}" for o in orders.values()]
            for series, orders in sweep.orders.items()]
