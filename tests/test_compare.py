"""`scarab compare`: the verdict, the report in a real browser, gating, baselines."""

import html
import json
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
import pandas as pd
import pytest

import scarab.reports
from scarab.adapters import CODES
from scarab.case import load_case, with_time_step
from scarab.cli import main
from scarab.api import compare
from scarab.results import read_result

from conftest import CASES, case_path

CHROMIUM = shutil.which("chromium")
ALL_CODES = ("scarab", "yade", "liggghts", "lammps")
# cases judged by bulk statistics against a native ensemble: tests/test_statistics_mode.py runs them
STATISTICS = {"poured_packing"}
REFERENCE_CASES = sorted(p.stem for p in CASES.glob("*.toml") if p.stem not in STATISTICS)
# the cases a peer cannot express (it says why); every other case runs in every code
BONDED = {"bonded_pair", "bonded_column", "bonded_shear", "bonded_spin"}
REFUSED = {"yade": BONDED | {"head_on_c14", "head_on_c43", "incline_static", "rolling_resistance",
                                     "mfix_dem01_falling", "mfix_dem02_bouncing", "uniaxial_compression",  # shear springs, moving lid
                                     "hertz_oblique_impact"},  # Hertz with friction (Mindlin)
           "liggghts": BONDED | {"incline_static", "paper_50_balls_hertz",  # equilibrium stop, Hertz pairs
                                 "chung_ooi_3_alumina"},  # Thornton's damping fit
           "lammps": BONDED | {"incline_static", "rolling_resistance", "uniaxial_compression",  # shear springs, moving lid
                               "paper_50_balls_hertz",  # equilibrium stop, Hertz pairs
                               "hertz_oblique_impact",  # Hertz with friction (Mindlin)
                               "chung_ooi_3_alumina"}}  # Thornton's damping fit


def _quiet(message):
    pass


@pytest.fixture(scope="module")
def paper_comparison(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare_paper")
    junit = out / "junit.xml"
    comparison, code = compare(load_case(case_path("paper_50_balls")), ALL_CODES, out, junit=junit, progress=_quiet)
    return comparison, code, out


@pytest.mark.parametrize("name", REFERENCE_CASES)
def test_every_reference_case_passes_across_all_codes(name, tmp_path, paper_comparison):
    """This project's CI gates itself: each reference case, every code, every check."""
    if name == "paper_50_balls":
        comparison, code, _ = paper_comparison
    else:
        comparison, code = compare(load_case(case_path(name)), ALL_CODES, tmp_path, progress=_quiet)
    failed = [(c.code, c.name, c.measured, c.tolerance, c.detail) for c in comparison.checks if c.status == "fail"]
    assert code == 0 and not failed
    for run in comparison.runs:  # a peer is missing only where expected, for a stated reason (CI installs both)
        refused = name in REFUSED.get(run.code, ())
        assert run.status == ("not available" if refused else "ran"), (run.code, run.reason)
        assert not refused or run.reason.startswith("not supported by"), (run.code, run.reason)


def test_paper_report_files_and_junit(paper_comparison):
    comparison, code, out = paper_comparison
    for name in ("report.html", "report.json", "report_checks.csv", "report_positions.csv",
                 "report_contacts.csv", "report_budgets.csv", "report_sweep.csv", "equilibrium/positions.csv",
                 "scarab/run.json", "yade/script.py", "liggghts/deck", "lammps/deck", "sweep/reference/trace.csv",
                 "sweep/yade/dt_8.75e-07/script.py"):
        assert (out / name).exists(), name
    data = json.loads((out / "report.json").read_text())
    assert data["passed"] and len(data["checks"]) == len(comparison.checks)
    suite = ET.parse(out / "junit.xml").getroot()
    assert int(suite.get("tests")) == len(comparison.checks) and suite.get("failures") == "0"
    assert len(suite.findall("testcase")) == len(comparison.checks)
    # the published table beside every code, and the 31-46 force in each
    assert [row[0] for row in comparison.published] == [1, 31, 46]
    assert {c.code for c in comparison.checks if "contact_force of contact 31-46" in c.name} == {
        "scarab", "yade", "liggghts", "lammps", "exact"}


def test_codes_that_agree_have_no_odd_one_out(tmp_path):
    """Each check that three or more of the native solver, YADE, LIGGGHTS and LAMMPS measured
    gets every such code's departure from the nearest other and, where they agree, no odd one
    out: in the model, report.json, the checks CSV and the report."""
    comparison, code = compare(load_case(case_path("head_on_undamped")), ALL_CODES, tmp_path, progress=_quiet)
    assert code == 0
    shared = comparison.consensus()
    names = [name for name, _, _, _ in shared]
    assert any(name.startswith("restitution") for name in names), names
    assert any(name.startswith("energy balance") for name in names), names
    assert any(name.startswith("traced positions vs scarab") for name in names), names  # the three peers
    for name, _, departures, odd in shared:
        lines = {c.code: c for c in comparison.checks if c.name == name}
        assert set(departures) == set(lines) and len(lines) >= 3 and odd == "", (name, departures)
        assert all(0.0 <= departures[c] <= lines[c].tolerance for c in lines), (name, departures)
    checks = json.loads((tmp_path / "report.json").read_text())["checks"]
    assert sum(c["departure"] is not None for c in checks) == sum(len(d) for _, _, d, _ in shared)
    assert all(c["odd_one_out"] is None for c in checks)
    table = pd.read_csv(tmp_path / "report_checks.csv", keep_default_na=False)
    assert list(table.columns[-2:]) == ["departure", "odd_one_out"] and set(table["odd_one_out"]) == {""}
    assert 'id="odd-one-out-table"' in (tmp_path / "report.html").read_text()


def test_paper_final_states_overlay_in_paraview(paper_comparison):
    """Every code's final state and the exact equilibrium as VTU files: the positions and
    contact forces of each run folder, exactly."""
    _, _, out = paper_comparison
    for name in ALL_CODES + ("equilibrium",):
        result = read_result(out / name)
        balls = meshio.read(out / "vtk" / f"{name}_balls.vtu")
        order = np.argsort(balls.point_data["id"])  # the file's rows, whatever order it holds them in
        rows = order[np.searchsorted(balls.point_data["id"], result.ids, sorter=order)]
        assert np.array_equal(balls.points[rows], result.positions), name
        lines = meshio.read(out / "vtk" / f"{name}_contacts.vtu")
        assert np.array_equal(lines.cell_data["fn"][0], result.contacts.fn), name


def _page_network_requests(netlog):
    """URLs the page itself (a file:// document) asked the network for, from Chromium's net log."""
    data = json.loads(netlog.read_text())
    start_job = data["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    urls = []
    for event in data["events"]:
        params = event.get("params", {})
        if event["type"] == start_job and "file://" in params.get("site_for_cookies", ""):
            if not params.get("url", "").startswith(("file:", "data:")):
                urls.append(params["url"])
    return urls


def _open_in_chromium(page, tmp_path, width=1280):
    """(the DOM after loading `page` in headless Chromium `width` CSS px wide, the URLs it asked
    the network for)."""
    netlog = tmp_path / "netlog.json"
    dom = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars", f"--window-size={width},1000", "--force-device-scale-factor=1",
         "--virtual-time-budget=5000",
         f"--user-data-dir={tmp_path / 'profile'}", f"--log-net-log={netlog}", "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=120, check=True,
    ).stdout
    return dom, _page_network_requests(netlog)


# Added to a copy of a page by the layout test: once the page has loaded, it writes the
# page's widths, every element outside a horizontal scroll container that reaches past the
# page's edges, and the summary matrix's cells into the DOM, for --dump-dom to show.
LAYOUT_PROBE = """<script>
window.addEventListener("load", function () {
  var page = document.documentElement.clientWidth;
  function scrolls(el) { var x = getComputedStyle(el).overflowX; return x === "auto" || x === "scroll" || x === "hidden"; }
  function contained(el) { for (var p = el.parentElement; p; p = p.parentElement) if (scrolls(p)) return true; return false; }
  var wide = [];
  document.body.querySelectorAll("*").forEach(function (el) {
    var box = el.getBoundingClientRect();
    if (!contained(el) && (box.right > page + 0.5 || box.left < -0.5))
      wide.push(el.tagName.toLowerCase() + (el.id ? "#" + el.id : "") + " " + Math.round(box.left) + ".." + Math.round(box.right));
  });
  var cells = [];
  document.querySelectorAll("#summary-matrix td").forEach(function (td) {
    cells.push([td.dataset.code, td.dataset.group, td.dataset.status || "", td.textContent.trim()]);
  });
  var out = document.createElement("pre");
  out.id = "layout-probe";
  out.textContent = JSON.stringify({viewport: window.innerWidth, page: page,
                                    scroll_width: document.documentElement.scrollWidth, wide: wide, cells: cells});
  document.body.appendChild(out);
});
</script>"""


def _layout_in_chromium(page, tmp_path, width=1280):
    """What LAYOUT_PROBE measures of `page` at `width` px (a probed copy is loaded), and the
    network requests of that load."""
    probed = tmp_path / f"probed_{page.name}"
    probed.write_text(page.read_text().replace("</body>", LAYOUT_PROBE + "</body>"))
    dom, requests = _open_in_chromium(probed, tmp_path, width)
    found = re.search(r'<pre id="layout-probe">(.*?)</pre>', dom, re.S)
    assert found, "the layout probe did not run"
    return json.loads(html.unescape(found.group(1))), dom, requests


def test_paper_report_shows_what_accuracy_costs(paper_comparison):
    """The paper case's [sweep]: every code at three steps. All follow the same leapfrog, so
    their path errors agree; the dashpot on v(n-1/2) makes the damped loading first order
    (about 1.3 over these steps); the equilibrium itself does not depend on the step."""
    sweep = paper_comparison[0].extras["sweep"]
    assert sweep.metric == "trajectory" and sweep.accuracy == 5e-10
    assert all(p.status == "ran" for p in sweep.points), [(p.setting, p.reason) for p in sweep.points]
    errors = {}
    for series in ALL_CODES:
        points = sorted((p for p in sweep.points if p.setting.series == series), key=lambda p: -p.setting.dt)
        errors[series] = [p.errors["trajectory"] for p in points]
        assert errors[series] == sorted(errors[series], reverse=True)  # smaller step, smaller error
        assert max(p.errors["position"] for p in points) < 1e-12  # the equilibrium stop, not dt, sets it
        assert 1.0 < sweep.orders[series]["trajectory"] < 1.6
    for peer in ALL_CODES[1:]:
        assert errors[peer] == pytest.approx(errors["scarab"], rel=1e-4), peer
    native = sweep.points[sweep.cheapest["scarab"]]
    assert native.errors["trajectory"] <= 5e-10 < errors["scarab"][0]  # the case's own step is not enough


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/install installs it)")
def test_report_in_a_real_browser(paper_comparison, tmp_path):
    from scarab.reports.figures import all_figures
    from scarab.reports.sweep import all_figures as sweep_figures

    comparison, _, out = paper_comparison
    dom, requests = _open_in_chromium(out / "report.html", tmp_path)
    assert "PASS: all" in dom and 'id="verdict"' in dom
    for table in ("checks", "costs", "published-table", "position-table", "contact-table", "budget-table",
                  "sweep-cheapest", "sweep-orders", "sweep-table"):
        assert f'id="{table}"' in dom, table
    figures = all_figures(comparison)
    assert len(figures) == 5 and len(sweep_figures(comparison.extras["sweep"])) == 2
    assert dom.count('<img src="data:image/png;base64,') == len(figures) + 2
    assert requests == []


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/install installs it)")
def test_the_browser_check_sees_a_network_request(tmp_path):
    """The net-log check itself can fail: a page with a remote image is caught."""
    page = tmp_path / "remote.html"
    page.write_text('<html><body><img src="http://example.invalid/x.png"></body></html>')
    _, requests = _open_in_chromium(page, tmp_path)
    assert requests == ["http://example.invalid/x.png"]


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/install installs it)")
def test_report_fits_a_1280_px_window_and_leads_with_its_summary(paper_comparison, tmp_path):
    """At 1280 px nothing reaches past the page (wide tables scroll in their own containers),
    nothing is fetched, and the report opens with the summary matrix, every cell the model's:
    each code against each check group, its status and worst measured / tolerance."""
    from scarab.reports.render import number

    comparison, _, out = paper_comparison
    layout, dom, requests = _layout_in_chromium(out / "report.html", tmp_path)
    assert layout["viewport"] == 1280 and layout["scroll_width"] <= layout["page"] and layout["wide"] == []
    assert requests == []
    assert dom.index('id="summary-matrix"') < dom.index('id="verdict"') < dom.index('id="checks"')
    summary = comparison.summary
    assert summary.codes == ALL_CODES + ("exact",)
    assert [g for g, _ in summary.groups] == ["references", "equilibrium", "native", "energy", "regression"]
    expected = []
    for code in summary.codes:
        for group, _ in summary.groups:
            cell = summary.cell(code, group)
            expected.append([code, group, "", "no check"] if cell is None else
                            [code, group, cell.status, number(cell.worst, 2)])
    shown = [[code, group, status, text.split()[-1] if status else text] for code, group, status, text in layout["cells"]]
    assert shown == expected
    # not by colour alone: each cell says its status in words
    assert all(status in text.lower() for _, _, status, text in layout["cells"])
    assert {cell.status for cell in summary.cells.values()} <= {"pass", "near"}  # the paper case passes
    assert summary.cell("exact", "native") is None and summary.cell("scarab", "native") is None


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/install installs it)")
def test_the_layout_check_sees_a_table_wider_than_the_page(tmp_path):
    """The layout probe itself can fail: a 3000 px table reaches past a 1280 px page; inside
    the report's horizontal scroll container (style.css `.wide`) it no longer does."""
    style = (Path(scarab.reports.__file__).parent / "templates" / "style.css").read_text()
    table = '<table id="too-wide" style="width:3000px"><tr><td>x</td></tr></table>'
    for name, body in (("bare", table), ("contained", f'<div class="wide">{table}</div>')):
        page = tmp_path / f"{name}.html"
        page.write_text(f"<!DOCTYPE html><html><head><style>{style}</style></head><body>{body}</body></html>")
        (tmp_path / name).mkdir()
        layout, _, _ = _layout_in_chromium(page, tmp_path / name)
        if name == "bare":
            assert "table#too-wide" in " ".join(layout["wide"]) and layout["scroll_width"] > layout["page"]
        else:
            assert layout["wide"] == [] and layout["scroll_width"] <= layout["page"]


def test_markup_in_a_case_cannot_inject_html(tmp_path):
    text = case_path("free_fall").read_text().replace(
        'description = "Free flight', 'description = "<script>alert(1)</script><img src=x onerror=1> Free flight')
    path = tmp_path / "hostile.toml"
    path.write_text(text)
    compare(load_case(path), ("scarab",), tmp_path / "out", progress=_quiet)
    html = (tmp_path / "out" / "report.html").read_text()
    assert "<script>" not in html and "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<img src=x" not in html


def _copy_case(name, tmp_path):
    folder = tmp_path / "cases"
    (folder / "baselines").mkdir(parents=True)
    shutil.copy(case_path(name), folder / f"{name}.toml")
    shutil.copy(CASES / "baselines" / f"{name}.json", folder / "baselines" / f"{name}.json")
    return folder / f"{name}.toml"


def test_drift_beyond_the_regression_tolerance_fails_naming_what_moved(tmp_path, capsys):
    path = _copy_case("resting_ball", tmp_path)
    stored = path.parent / "baselines" / "resting_ball.json"
    baseline = json.loads(stored.read_text())
    baseline["scarab"]["positions"][0][2] += 1e-9  # as if the code had moved ball 1 by 1 nm
    stored.write_text(json.dumps(baseline))
    assert main(["compare", str(path), "--codes", "scarab", "--out", str(tmp_path / "out")]) == 1
    printed = capsys.readouterr().out
    assert "FAIL scarab: positions vs baseline" in printed and "largest move: ball 1" in printed
    # an intended change is stored on purpose, and then passes
    assert main(["compare", str(path), "--codes", "scarab", "--out", str(tmp_path / "out"), "--update-baseline"]) == 0
    assert main(["compare", str(path), "--codes", "scarab", "--out", str(tmp_path / "out")]) == 0


def test_a_case_changed_in_memory_is_the_case_every_code_runs(tmp_path):
    """A variant (here half the time step) is compared as it is, not as its file says."""
    case = with_time_step(load_case(case_path("resting_ball")), 5e-6)
    compare(case, ("scarab",), tmp_path / "out", progress=lambda message: None)
    info = json.loads((tmp_path / "out" / "scarab" / "run.json").read_text())
    assert info["dt"] == 5e-6 and info["steps"] * 5e-6 == pytest.approx(info["simulated_time"])


def test_updating_the_baseline_keeps_the_entries_of_codes_that_did_not_run(tmp_path):
    path = _copy_case("resting_ball", tmp_path)
    stored = path.parent / "baselines" / "resting_ball.json"
    before = json.loads(stored.read_text())
    compare(load_case(path), ("scarab",), tmp_path / "out", update_baseline=True, progress=lambda message: None)
    after = json.loads(stored.read_text())
    assert set(after) == set(before) and after["yade"] == before["yade"] and after["liggghts"] == before["liggghts"]


def test_codes_not_installed_are_shown_and_can_be_required(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    path = case_path("free_fall")
    assert main(["compare", str(path), "--out", str(tmp_path / "out")]) == 0
    report = (tmp_path / "out" / "report.html").read_text()
    assert all(f"{CODES[code].executable} is not installed" in report for code in ALL_CODES[1:])
    assert main(["compare", str(path), "--out", str(tmp_path / "out2"), "--require"]) == 2
    assert "yade is required but not available" in capsys.readouterr().err


def test_a_comparison_on_a_dask_cluster_gives_the_local_verdict(tmp_path):
    """compare's codes go through the same pluggable executor as sweeps: on a local dask
    cluster every code runs and every check comes out as it does in local processes."""
    from distributed import LocalCluster

    case = load_case(case_path("resting_ball"))
    local, code = compare(case, ALL_CODES, tmp_path / "local", progress=_quiet)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote, remote_code = compare(case, ALL_CODES, tmp_path / "dask", progress=_quiet,
                                      scheduler=cluster.scheduler_address)
    assert code == remote_code == 0
    assert [(c.code, c.name, c.status) for c in remote.checks] == [(c.code, c.name, c.status) for c in local.checks]
    assert [r.status for r in remote.runs] == ["ran"] * len(ALL_CODES)
