"""Figures of a comparison, as PNG data URIs (matplotlib, no display, no files).

Each function takes the `Comparison` and returns (title, data URI) or None when the
case has nothing to show for it (no reference positions, no contacts, no trace).
"""

import base64
import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

LEDGER_TERMS = ("kinetic", "kinetic_rotational", "elastic_ball_ball", "elastic_ball_wall", "elastic_shear",
                "work_gravity", "work_loads", "dissipated_damping", "dissipated_friction", "removed_by_relaxation",
                "balance_error")


def png_uri(fig):
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def packing(cmp):
    """Plan and elevation of the packing, each ball coloured by its deviation per code."""
    reference = cmp.extras["reference"]
    others = [r for r in cmp.ran() if r.result is not reference]
    if reference is None or not others:
        return None
    x = reference.positions
    fig, axes = plt.subplots(len(others), 2, figsize=(9, 3.6 * len(others)), squeeze=False, layout="constrained")
    for row, run in zip(axes, others):
        dev = np.linalg.norm(run.result.positions - x, axis=1)
        for ax, (i, j, label) in zip(row, ((0, 1, "plan (x, y)"), (0, 2, "elevation (x, z)"))):
            dots = ax.scatter(x[:, i], x[:, j], c=np.maximum(dev, 1e-30), cmap="viridis",
                              norm=matplotlib.colors.LogNorm(), s=60, edgecolors="k", linewidths=0.3)
            ax.set_aspect("equal")
            ax.set_title(f"{run.code}: {label}")
            ax.set_xlabel("m")
        fig.colorbar(dots, ax=row, label=f"|x - x_{cmp.reference_name}| (m)")
    return "Packing coloured by deviation from the " + cmp.reference_name, png_uri(fig)


def contact_scatter(cmp):
    """Each code's contact forces against the reference's, and their relative deviation."""
    if not cmp.contacts or len(cmp.contacts[0]) <= 3:
        return None
    rows = cmp.contacts
    ref = np.array([r[2] for r in rows])
    others = [r.code for r in cmp.ran() if r.result is not cmp.extras["reference"]]
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for k, code in enumerate(others):
        got = np.array([r[3 + 2 * k] for r in rows])
        rel = np.array([r[4 + 2 * k] for r in rows])
        left.plot(ref, got, "o", ms=4, label=code, alpha=0.7)
        right.semilogy(ref, np.maximum(rel, 1e-17), "o", ms=4, label=code, alpha=0.7)
    lim = [0.0, ref.max() * 1.05]
    left.plot(lim, lim, "k-", lw=0.8)
    left.set_xlabel(f"fn, {cmp.reference_name} (N)")
    left.set_ylabel("fn, code (N)")
    right.set_xlabel(f"fn, {cmp.reference_name} (N)")
    right.set_ylabel("relative deviation")
    left.legend()
    return "Contact forces against the " + cmp.reference_name, png_uri(fig)


def force_chains(cmp):
    """Force chains of the reference: ball-ball contacts as lines, width by force (elevation)."""
    reference, case = cmp.extras["reference"], cmp.extras["case"]
    if reference is None or len(reference.contacts.fn) == 0:
        return None
    c = reference.contacts
    pairs = [k for k, b in enumerate(c.b.tolist()) if b.isdigit()]
    if not pairs:
        return None
    index = {int(b): k for k, b in enumerate(case.ids.tolist())}
    a = reference.positions[[index[int(c.a[k])] for k in pairs]]
    b = reference.positions[[index[int(c.b[k])] for k in pairs]]
    fn = c.fn[pairs]
    fig, ax = plt.subplots(figsize=(6, 5))
    segments = np.stack([a[:, [0, 2]], b[:, [0, 2]]], axis=1)
    ax.add_collection(LineCollection(segments, linewidths=0.5 + 6.0 * fn / fn.max(), colors="firebrick"))
    ax.scatter(reference.positions[:, 0], reference.positions[:, 2], s=12, c="k")
    ax.set_aspect("equal")
    ax.autoscale()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    return f"Force chains of the {cmp.reference_name} (elevation; width proportional to fn, max {fn.max():.1f} N)", png_uri(fig)


def energy(cmp):
    """Each code's ledger over time."""
    runs = [r for r in cmp.ran() if r.result.energy is not None]
    if not runs:
        return None
    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 3.6), squeeze=False, sharey=True)
    for ax, run in zip(axes[0], runs):
        e = run.result.energy
        for term in LEDGER_TERMS:
            if term in e:
                ax.plot(e["t"], e[term], label=term, lw=1)
        ax.set_title(run.code)
        ax.set_xlabel("t (s)")
    axes[0][0].set_ylabel("J")
    axes[0][-1].legend(fontsize=7)
    return "Energy ledgers over time", png_uri(fig)


def trajectories(cmp):
    """Traced balls' motion overlaid across codes, and each code's difference from scarab;
    per ball the coordinate that moves most (z for the paper's ball 46)."""
    runs = [r for r in cmp.ran() if r.result.trace is not None and len(r.result.trace)]
    native = next((r for r in runs if r.code == "scarab"), None)
    if not runs or native is None:
        return None
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for ball in sorted(set(native.result.trace[:, 1].astype(int).tolist())):
        base = native.result.trace_of(ball)
        axis = max("xyz", key=lambda c: np.ptp(base[c]))
        for run in runs:
            tr = run.result.trace_of(ball)
            top.plot(tr["t"], tr[axis], lw=1, label=f"{run.code}, ball {ball}: {axis}")
            n = min(len(tr["t"]), len(base["t"]))
            if run is not native and n:
                bottom.semilogy(tr["t"][:n], np.maximum(np.abs(tr[axis][:n] - base[axis][:n]), 1e-20),
                                lw=1, label=f"{run.code} - scarab, ball {ball}: {axis}")
    top.set_ylabel("position (m)")
    top.legend(fontsize=7)
    bottom.set_ylabel("|difference from scarab| (m)")
    bottom.set_xlabel("t (s)")
    if bottom.lines:
        bottom.legend(fontsize=7)
    return "Traced balls across codes", png_uri(fig)


FIGURES = (packing, contact_scatter, force_chains, energy, trajectories)


def all_figures(cmp):
    """[(title, data URI)] of every figure the comparison has data for."""
    return [fig for fig in (make(cmp) for make in FIGURES) if fig is not None]
