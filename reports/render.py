"""Renderings of a `Comparison`: one self-contained HTML file (jinja2, autoescaped,
figures embedded as data URIs), JSON and CSV next to it, and a JUnit XML summary."""

import csv
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import jinja2

from .comparison import BUDGET_TERMS
from .figures import all_figures


def _number(value, digits=6):
    if isinstance(value, str):
        return value
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}g}"


def _environment():
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("scarab.reports", "templates"),
        autoescape=jinja2.select_autoescape(default=True), undefined=jinja2.StrictUndefined,
    )
    env.filters["num"] = _number
    return env


def render_html(cmp):
    """The report as one HTML string."""
    return _environment().get_template("report.html.j2").render(
        cmp=cmp, figures=all_figures(cmp), budget_terms=BUDGET_TERMS)


def _plain(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def as_dict(cmp):
    """Everything the report shows, as JSON-ready data."""
    return {
        "case": {"name": cmp.case_name, "file": cmp.case_file, "sha256": cmp.case_sha256},
        "passed": cmp.passed,
        "reference": cmp.reference_name,
        "runs": [{"code": r.code, "status": r.status, "reason": r.reason, "folder": r.folder} for r in cmp.runs],
        "checks": [{"code": c.code, "name": c.name, "tier": c.tier, "measured": _plain(c.measured),
                    "tolerance": c.tolerance, "status": c.status, "detail": c.detail} for c in cmp.checks],
        "positions": _plain(cmp.positions),
        "published": _plain(cmp.published),
        "contacts": _plain(cmp.contacts),
        "shear_contacts": _plain(cmp.shear_contacts),
        "missing_contacts": cmp.missing_contacts,
        "budgets": _plain(cmp.budgets),
        "costs": _plain(cmp.costs),
        "provenance": cmp.provenance,
    }


def write_tables(cmp, stem):
    """report.json and report_<table>.csv files next to the HTML report (stem: path without suffix)."""
    stem = Path(stem)
    data = as_dict(cmp)
    stem.with_suffix(".json").write_text(json.dumps(data, indent=1) + "\n")
    others = [r.code for r in cmp.ran() if r.result is not cmp.extras["reference"]]
    tables = {
        "checks": (["code", "check", "tier", "measured", "tolerance", "status", "detail"],
                   [[c.code, c.name, c.tier, c.measured, c.tolerance, c.status, c.detail] for c in cmp.checks]),
        "positions": (["id", "x", "y", "z"] + [f"deviation_{code}" for code in others], cmp.positions),
        "contacts": (["a", "b", "fn_reference"] + [f"{k}_{code}" for code in others for k in ("fn", "relative_deviation")],
                     cmp.contacts),
        "budgets": (["code", *BUDGET_TERMS], cmp.budgets),
    }
    if cmp.shear_contacts:
        peers = [r.code for r in cmp.ran() if r.code != "scarab"]
        tables["shear"] = (["a", "b", "ft_scarab"] + [f"{k}_{code}" for code in peers for k in ("ft", "deviation_over_fn")],
                           cmp.shear_contacts)
    for name, (header, rows) in tables.items():
        with open(f"{stem}_{name}.csv", "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(header)
            writer.writerows([[format(v, ".17g") if isinstance(v, float) else v for v in row] for row in rows])


def write_junit(cmp, path):
    """Each check as a JUnit test case (skipped checks as skipped)."""
    suite = ET.Element("testsuite", name=f"scarab compare {cmp.case_name}", tests=str(len(cmp.checks)),
                       failures=str(sum(c.status == "fail" for c in cmp.checks)),
                       skipped=str(sum(c.status == "skipped" for c in cmp.checks)))
    for c in cmp.checks:
        case = ET.SubElement(suite, "testcase", classname=f"{cmp.case_name}.{c.code}", name=f"[{c.tier}] {c.name}")
        text = f"measured {_number(c.measured, 10)}, tolerance {_number(c.tolerance, 10)}. {c.detail}".strip()
        if c.status == "fail":
            ET.SubElement(case, "failure", message=text).text = text
        elif c.status == "skipped":
            ET.SubElement(case, "skipped", message=text)
    ET.ElementTree(suite).write(path, encoding="utf-8", xml_declaration=True)
