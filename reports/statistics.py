"""The statistics mode's part of a comparison report: every code's bulk measures against the
native ensemble (scarab.bulk, scarab.ensemble), as table rows (HTML, CSV, JSON) and figures.
"""

import numpy as np

from scarab.bulk import unit_of

from .figures import plt, png_uri

HEADER = ("code", "measure", "kind", "unit", "value", "ensemble_mean", "ensemble_std", "band_low", "band_high",
          "statistic", "limit", "p_value", "significance", "samples", "pooled", "status")
MEMBER_HEADER = ("member", "measure", "value")


def rows(cmp):
    """One row (HEADER) per code and measure: its value, the ensemble's mean, std and band
    mean +- z std (scalars), the statistic (z or the KS distance D), its limit, the p-value
    (distributions) and the verdict; [] outside the statistics mode."""
    out = []
    for code, (_, judgements) in cmp.extras.get("judgements", {}).items():
        for j in judgements:
            scalar = j.kind == "scalar"
            band = (j.mean - j.limit * j.std, j.mean + j.limit * j.std) if scalar else (np.nan, np.nan)
            out.append([code, j.name, j.kind, unit_of(j.name) if scalar else "-", j.value, j.mean, j.std, *band,
                        j.statistic, j.limit, j.p_value, j.significance, j.samples, j.pooled,
                        "pass" if j.passed else "fail"])
    return out


def member_rows(cmp):
    """One row (MEMBER_HEADER) per ensemble member and scalar measure."""
    return [[k, name, value] for k, member in enumerate(cmp.extras.get("ensemble") or ())
            for name, value in member.scalars.items()]


def as_dict(cmp):
    """The statistics section as JSON-ready data (None outside the statistics mode)."""
    if cmp.extras.get("ensemble") is None:
        return None
    return {"measures": [dict(zip(HEADER, row)) for row in rows(cmp)],
            "ensemble": [dict(zip(MEMBER_HEADER, row)) for row in member_rows(cmp)]}


def band_figure(cmp):
    """Each scalar measure in units of the ensemble's std about its mean: the band +- z, the
    members (grey) and every code."""
    ensemble, judged = cmp.extras.get("ensemble"), cmp.extras.get("judgements", {})
    if not ensemble or not ensemble[0].scalars:
        return None
    names = list(ensemble[0].scalars)
    z = cmp.extras["case"].statistics.z
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(names) + 1.5), layout="constrained")
    y = np.arange(len(names))
    ax.axvspan(-z, z, color="0.9", label=f"ensemble band, mean +- {z:g} std")
    for k, name in enumerate(names):
        values = np.array([m.scalars[name] for m in ensemble])
        mean, std = values.mean(), values.std(ddof=1)
        ax.plot((values - mean) / std if std > 0 else 0.0 * values, np.full(len(values), k), "|", color="0.4",
                ms=10, label="members" if k == 0 else None)
    for offset, (code, (measures, _)) in zip(np.linspace(-0.25, 0.25, max(len(judged), 1)), judged.items()):
        scores = []
        for name in names:
            values = np.array([m.scalars[name] for m in ensemble])
            std = values.std(ddof=1)
            scores.append((measures.scalars.get(name, np.nan) - values.mean()) / std if std > 0 else 0.0)
        ax.plot(np.clip(scores, -3 * z, 3 * z), y + offset, "o", label=code)
    ax.set_yticks(y, names)
    ax.set_xlabel(f"(value - ensemble mean) / ensemble std (clipped at +- {3 * z:g})")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return "Bulk measures against the native ensemble's band", png_uri(fig)


def cdf_figures(cmp):
    """Per distribution, the CDFs of every member (grey), of the pooled ensemble (black) and
    of every code, with each code's KS distance and p-value."""
    ensemble, judged = cmp.extras.get("ensemble"), cmp.extras.get("judgements", {})
    out = []
    for name in (ensemble[0].distributions if ensemble else ()):
        fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
        for k, member in enumerate(ensemble):
            if len(member.distributions[name]):
                ax.ecdf(member.distributions[name], color="0.75", lw=0.8, label="members" if k == 0 else None)
        pooled = np.concatenate([m.distributions[name] for m in ensemble])
        if len(pooled):
            ax.ecdf(pooled, color="k", lw=1.5, label="pooled ensemble")
        for code, (measures, judgements) in judged.items():
            test = next(j for j in judgements if j.name == name)
            label = f"{code}: D = {test.statistic:.3g}, p = {test.p_value:.3g}"
            if len(measures.distributions[name]):
                ax.ecdf(measures.distributions[name], lw=1.2, label=label)
            else:  # no samples (no loaded contacts): its test fails; nothing to draw
                ax.plot([], [], lw=1.2, label=f"{code}: no samples (fails)")
        ax.set_xlabel(name.replace("_", " "))
        ax.set_ylabel("cumulative fraction")
        ax.legend(loc="lower right", fontsize=8)
        out.append((f"Distribution of {name.replace('_', ' ')}: every code against the ensemble", png_uri(fig)))
    return out


def figures(cmp):
    """[(title, data URI)] of the statistics mode (none outside it)."""
    band = band_figure(cmp)
    return ([band] if band else []) + cdf_figures(cmp)
