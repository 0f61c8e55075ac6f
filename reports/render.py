"""Renderings of a `Comparison` and of a `Sweep`: one self-contained HTML file each (jinja2,
autoescaped, figures embedded as data URIs), JSON and CSV next to it, and a JUnit XML
summary of a comparison."""

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import jinja2
import pandas as pd

from scarab.accuracy import METRICS

from scarab.comparison import BUDGET_TERMS, NEAR_LIMIT
from scarab.runfolder import open_atomic, write_table, write_text
from . import statistics
from .figures import all_figures
from .sweep import HEADER as SWEEP_HEADER
from .sweep import all_figures as sweep_figures
from .sweep import as_dict as sweep_dict
from .sweep import cheapest_rows, order_cells
from .sweep import rows as sweep_rows


def number(value, digits=6):
    """A value for a table cell: floats to `digits` significant digits, NaN and None as "-"."""
    if isinstance(value, str):
        return value
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}g}"


def environment():
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("scarab.reports", "templates"),
        autoescape=jinja2.select_autoescape(default=True), undefined=jinja2.StrictUndefined,
    )
    env.filters["num"] = number
    return env


def _sweep_context(sweep):
    """What sweep_section.html.j2 reads (sweep None: no section)."""
    if sweep is None:
        return {"sweep": None}
    return {
        "sweep": sweep, "sweep_figures": sweep_figures(sweep), "metrics": METRICS, "header": SWEEP_HEADER,
        "rows": [dict(zip(SWEEP_HEADER, row)) for row in sweep_rows(sweep)],
        "order_rows": order_cells(sweep), "cheapest_rows": cheapest_rows(sweep),
    }


def render_html(cmp):
    """The report as one HTML string, with the sweep's section where the comparison has one."""
    return environment().get_template("report.html.j2").render(
        cmp=cmp, figures=all_figures(cmp) + statistics.figures(cmp), budget_terms=BUDGET_TERMS, near_limit=NEAR_LIMIT,
        statistics_header=statistics.HEADER, statistics_rows=statistics.rows(cmp),
        **_sweep_context(cmp.extras.get("sweep")))


def render_sweep_html(sweep):
    """A sweep's own report as one HTML string."""
    return environment().get_template("sweep.html.j2").render(**_sweep_context(sweep))


def write_sweep_report(sweep, report):
    """The sweep's HTML report at `report`, and beside it the same numbers as <stem>.csv (one
    row per run) and <stem>.json (everything the report shows)."""
    report = Path(report)
    report.parent.mkdir(parents=True, exist_ok=True)
    write_text(report, render_sweep_html(sweep))
    write_table(report.with_suffix(".csv"), pd.DataFrame(sweep_rows(sweep), columns=SWEEP_HEADER))
    write_text(report.with_suffix(".json"), json.dumps(plain(sweep_dict(sweep)), indent=1) + "\n")


def plain(value):
    """A value for JSON: NaN and infinities as None, tuples as lists."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    return value


def as_dict(cmp):
    """Everything the report shows, as JSON-ready data."""
    return {
        "case": {"name": cmp.case_name, "file": cmp.case_file, "sha256": cmp.case_sha256},
        "passed": cmp.passed,
        "reference": cmp.reference_name,
        "reference_note": cmp.reference_note or None,
        "mode": cmp.mode, "mode_reason": cmp.mode_reason,
        "runs": [{"code": r.code, "status": r.status, "reason": r.reason, "folder": r.folder} for r in cmp.runs],
        "checks": [{"code": c.code, "name": c.name, "tier": c.tier, "measured": plain(c.measured),
                    "tolerance": c.tolerance, "status": c.status, "detail": c.detail, "group": c.group,
                    "departure": plain(c.departure), "odd_one_out": c.odd_one_out or None}
                   for c in cmp.checks],
        "summary": [{"code": cell.code, "group": cell.group, "worst_ratio": plain(cell.worst), "status": cell.status,
                     "check": cell.check, "checks": cell.count} for cell in cmp.summary.cells.values()],
        "positions": plain(cmp.positions),
        "published": plain(cmp.published),
        "contacts": plain(cmp.contacts),
        "shear_contacts": plain(cmp.shear_contacts),
        "missing_contacts": cmp.missing_contacts,
        "budgets": plain(cmp.budgets),
        "costs": plain(cmp.costs),
        "provenance": cmp.provenance,
        **({"sweep": plain(sweep_dict(cmp.extras["sweep"]))} if cmp.extras.get("sweep") is not None else {}),
        **({"sweep_failure": cmp.extras["sweep_failure"]} if "sweep_failure" in cmp.extras else {}),
        **({"statistics": plain(statistics.as_dict(cmp))} if cmp.mode == "statistics" else {}),
    }


def write_tables(cmp, stem):
    """report.json and report_<table>.csv files next to the HTML report (stem: path without suffix)."""
    stem = Path(stem)
    data = as_dict(cmp)
    write_text(stem.with_suffix(".json"), json.dumps(data, indent=1) + "\n")
    others = [r.code for r in cmp.ran() if r.result is not cmp.extras["reference"]]
    tables = {
        "checks": (["code", "check", "tier", "measured", "tolerance", "status", "detail", "departure", "odd_one_out"],
                   [[c.code, c.name, c.tier, c.measured, c.tolerance, c.status, c.detail, c.departure, c.odd_one_out]
                    for c in cmp.checks]),
        "positions": (["id", "x", "y", "z"] + [f"deviation_{code}" for code in others], cmp.positions),
        "contacts": (["a", "b", "fn_reference"] + [f"{k}_{code}" for code in others for k in ("fn", "relative_deviation")],
                     cmp.contacts),
        "budgets": (["code", *BUDGET_TERMS], cmp.budgets),
    }
    if cmp.shear_contacts:
        peers = [r.code for r in cmp.ran() if r.code != "scarab"]
        tables["shear"] = (["a", "b", "ft_scarab"] + [f"{k}_{code}" for code in peers for k in ("ft", "deviation_over_fn")],
                           cmp.shear_contacts)
    if cmp.extras.get("sweep") is not None:
        tables["sweep"] = (SWEEP_HEADER, sweep_rows(cmp.extras["sweep"]))
    if cmp.mode == "statistics":
        tables["statistics"] = (statistics.HEADER, statistics.rows(cmp))
        tables["ensemble"] = (statistics.MEMBER_HEADER, statistics.member_rows(cmp))
    for name, (header, rows) in tables.items():
        write_table(f"{stem}_{name}.csv", pd.DataFrame(rows, columns=header))


def write_report(cmp, report, junit=None):
    """The comparison's report: `report` (HTML), its JSON and CSV tables beside it, and
    with `junit` a JUnit XML file."""
    report = Path(report)
    report.parent.mkdir(parents=True, exist_ok=True)
    write_text(report, render_html(cmp))
    write_tables(cmp, report.with_suffix(""))
    if junit is not None:
        write_junit(cmp, junit)


def write_junit(cmp, path):
    """Each check as a JUnit test case (skipped checks as skipped)."""
    suite = ET.Element("testsuite", name=f"scarab compare {cmp.case_name}", tests=str(len(cmp.checks)),
                       failures=str(sum(c.status == "fail" for c in cmp.checks)),
                       skipped=str(sum(c.status == "skipped" for c in cmp.checks)))
    for c in cmp.checks:
        case = ET.SubElement(suite, "testcase", classname=f"{cmp.case_name}.{c.code}", name=f"[{c.tier}] {c.name}")
        text = f"measured {number(c.measured, 10)}, tolerance {number(c.tolerance, 10)}. {c.detail}".strip()
        if c.status == "fail":
            ET.SubElement(case, "failure", message=text).text = text
        elif c.status == "skipped":
            ET.SubElement(case, "skipped", message=text)
    with open_atomic(path, binary=True) as handle:
        ET.ElementTree(suite).write(handle, encoding="utf-8", xml_declaration=True)
