"""`scarab sweep`: the observed orders of convergence are the integrators' orders, the
analysis of the table (Pareto front, cheapest setting) is right on constructed tables, a
dask cluster gives the local numbers, the peer codes follow the native error, and bad
settings are one-line errors."""

import csv
import json
import math

import numpy as np
import pytest

from scarab.case import load_case, with_time_step
from scarab.cli import main
from scarab.api import compare
from scarab.convergence import cheapest, observed_order, pareto_front
from scarab.errors import CaseError
from scarab.reports.sweep import HEADER
from scarab.sweep import common_trace_interval, run_sweep

from conftest import case_path

UNDAMPED_STEPS = (4e-7, 2e-7, 1e-7, 5e-8)


def _quiet(message):
    pass


def _series(sweep, series, metric):
    points = sorted((p for p in sweep.points if p.setting.series == series), key=lambda p: -p.setting.dt)
    return np.array([p.setting.dt for p in points]), np.array([p.errors[metric] for p in points])


@pytest.fixture(scope="module")
def undamped_sweep(tmp_path_factory):
    case = load_case(case_path("head_on_undamped"))
    return run_sweep(case, ("scarab",), UNDAMPED_STEPS, out=tmp_path_factory.mktemp("undamped"), progress=_quiet)


def test_a_changed_step_keeps_the_case_in_time(paper_case):
    half = with_time_step(paper_case, paper_case.dt / 2)
    assert half.dt == paper_case.dt / 2 and half.end_time == paper_case.end_time
    assert half.n_steps == round(paper_case.end_time / half.dt)
    assert half.trace_every * half.dt == pytest.approx(paper_case.trace_every * paper_case.dt)
    assert half.energy_every == 2 * paper_case.energy_every
    assert half.equilibrium.check_every == 2 * paper_case.equilibrium.check_every
    assert half.relaxation == paper_case.relaxation and half.positions is paper_case.positions
    assert with_time_step(paper_case, 8.75e-7, 1.05e-5).trace_every == 12
    with pytest.raises(CaseError, match="relaxation.reset_at"):
        with_time_step(paper_case, 0.003)  # coarser than the gap between resets
    with pytest.raises(CaseError, match="positive"):
        with_time_step(paper_case, -1e-6)


def test_every_run_samples_at_the_same_instants(paper_case):
    steps = (1.75e-6, 1.3125e-6, 8.75e-7, 2.1875e-7)
    interval = common_trace_interval(paper_case, steps)
    assert interval == pytest.approx(1.05e-5, rel=1e-15)  # lcm 5.25e-6, at least the case's 8.75e-6
    for dt in steps:
        assert abs(interval / dt - round(interval / dt)) < 1e-9


def test_leapfrog_is_second_order_on_an_undamped_impact(undamped_sweep):
    """No dashpot: the leapfrog's global error in the trajectory, the contact time and the
    restitution, and the energy ledger's balance all go as dt^2."""
    orders = undamped_sweep.orders["scarab"]
    assert orders["trajectory"] == pytest.approx(2.0, abs=0.2)
    assert orders["reference"] == pytest.approx(2.0, abs=0.3)
    assert orders["energy"] == pytest.approx(2.0, abs=0.02)
    for metric in ("trajectory", "reference", "energy"):
        _, error = _series(undamped_sweep, "scarab", metric)
        assert np.all(np.diff(error) < 0), (metric, error)  # smaller step, smaller error
    assert orders["position"] is None and orders["force"] is None  # an impact has no equilibrium
    assert all(p.status == "ran" and p.steps == round(6e-4 / p.setting.dt) for p in undamped_sweep.points)


def test_a_dashpot_on_the_half_step_velocity_is_first_order(tmp_path):
    """The dashpot sees v(n-1/2), an O(dt) lag: the damped trajectory converges at first
    order, while the ledger (trapezoidal dissipation) still closes to second order."""
    sweep = run_sweep(load_case(case_path("head_on_c14")), ("scarab",), UNDAMPED_STEPS, out=tmp_path, progress=_quiet)
    assert sweep.orders["scarab"]["trajectory"] == pytest.approx(1.0, abs=0.3)
    assert sweep.orders["scarab"]["energy"] == pytest.approx(2.0, abs=0.05)


def test_damping_variants_are_series_of_their_own(tmp_path):
    """A sweep over dashpots: each c_n is a curve with its own order, and what it buys is
    physics, not discretisation - the restitution the case's reference states is met only
    by the case's own dashpot; an undamped variant bounces back elastically."""
    case = load_case(case_path("head_on_c14"))
    sweep = run_sweep(case, ("scarab",), (2e-7, 1e-7), out=tmp_path, progress=_quiet, dampings=(14.0, 0.0))
    assert sweep.series() == ["scarab c=14", "scarab c=0"]
    by_series = {p.setting.series: p for p in sweep.points if p.setting.dt == 1e-7}
    assert all(p.status == "ran" for p in sweep.points)
    assert by_series["scarab c=14"].errors["reference"] < 1.0  # within the restitution reference's tolerance
    assert by_series["scarab c=0"].errors["reference"] > 10.0  # e = 1: far outside it
    assert sweep.orders["scarab c=0"]["energy"] == pytest.approx(2.0, abs=0.1)
    from scarab.reports.render import write_sweep_report

    write_sweep_report(sweep, tmp_path / "sweep.html")
    with open(tmp_path / "sweep.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    assert sorted(float(row["damping_Ns_per_m"]) for row in table) == [0.0, 0.0, 14.0, 14.0]


def test_free_flight_is_exact_at_every_step(tmp_path):
    """Leapfrog started half a step back follows the parabola: the error is round-off at
    any step, so there is no order to observe."""
    sweep = run_sweep(load_case(case_path("free_fall")), ("scarab",), (4e-3, 2e-3, 1e-3), out=tmp_path,
                      progress=_quiet)
    assert sweep.reference.startswith("the analytical trajectory")
    _, error = _series(sweep, "scarab", "trajectory")
    assert np.all(error < 1e-14)
    assert sweep.orders["scarab"]["trajectory"] is None


def test_order_pareto_front_and_cheapest_on_constructed_tables():
    dt = np.array([4e-6, 2e-6, 1e-6, 5e-7])
    assert observed_order(dt, 3.0 * dt**2) == pytest.approx(2.0, abs=1e-12)
    assert observed_order(dt, [1e-8, 2.5e-9, 1e-20, math.nan], floor=1e-15) == pytest.approx(2.0, abs=1e-12)
    assert observed_order(dt[:1], [1e-8]) is None
    cost = [1.0, 2.0, 3.0, 4.0, 5.0, 1.0, math.nan]
    error = [5.0, 3.0, 4.0, 1.0, 1.0, 5.0, 0.5]
    # (3, 4) is beaten by (2, 3); (5, 1) by (4, 1); the two (1, 5) tie and both stay; NaN never counts
    assert pareto_front(cost, error).tolist() == [True, True, False, True, False, True, False]
    assert cheapest([3.0, 1.0, 2.0], [1e-10, 1e-8, 1e-9], 1e-9) == 2
    assert cheapest([3.0, 1.0, 2.0], [1e-10, 1e-8, 1e-9], 1e-12) is None
    assert cheapest([3.0, 1.0], [1e-10, 1e-8], None) is None


def test_a_dask_cluster_gives_the_local_numbers(undamped_sweep, tmp_path):
    from distributed import LocalCluster

    case = load_case(case_path("head_on_undamped"))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = run_sweep(case, ("scarab",), UNDAMPED_STEPS, out=tmp_path, scheduler=cluster.scheduler_address,
                           progress=_quiet)
    assert remote.provenance["executor"].startswith("dask.distributed")
    assert [p.setting for p in remote.points] == [p.setting for p in undamped_sweep.points]
    for ours, theirs in zip(remote.points, undamped_sweep.points):
        assert ours.status == theirs.status == "ran" and ours.steps == theirs.steps
        assert ours.errors == theirs.errors  # bit for bit
    assert remote.orders == undamped_sweep.orders


def test_peer_codes_have_the_native_error_in_every_precision(tmp_path):
    """YADE (double and long double), LIGGGHTS and LAMMPS follow the native leapfrog recurrence, so
    at each step their error against the reference is the native one: the step, not the
    code or its precision, sets it."""
    sweep = run_sweep(load_case(case_path("head_on_undamped")), ("scarab", "yade", "liggghts", "lammps"), (4e-7, 2e-7),
                      precisions=("double", "longdouble"), out=tmp_path, progress=_quiet)
    assert sorted(sweep.series()) == ["lammps", "liggghts", "scarab", "yade", "yade longdouble"]
    assert all(p.status == "ran" for p in sweep.points), [(p.setting, p.reason) for p in sweep.points]
    _, native = _series(sweep, "scarab", "trajectory")
    for series in ("yade", "yade longdouble", "liggghts", "lammps"):
        _, error = _series(sweep, series, "trajectory")
        assert error == pytest.approx(native, rel=1e-4), series
        assert sweep.orders[series]["trajectory"] == pytest.approx(sweep.orders["scarab"]["trajectory"], abs=0.01)
    assert all(p.cost > 0.0 for p in sweep.points)


def test_cli_refuses_a_step_above_the_critical_one_and_writes_the_report(tmp_path, capsys):
    out = tmp_path / "out"
    path = str(case_path("head_on_undamped"))
    assert main(["sweep", path, "--codes", "scarab", "--dt", "3e-4,2e-7,1e-7", "--out", str(out),
                 "--metric", "trajectory", "--accuracy", "3e-11"]) == 0
    printed = capsys.readouterr().out
    assert "cheapest with trajectory error <= 3e-11 m: scarab dt = 1e-07 s" in printed
    with open(out / "sweep.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    assert list(table[0]) == HEADER and [row["status"] for row in table] == ["refused", "ran", "ran"]
    assert "critical time step" in table[0]["notes"]
    assert float(table[1]["trajectory_error_m"]) > float(table[2]["trajectory_error_m"]) > 0.0
    data = json.loads((out / "sweep.json").read_text())
    assert data["cheapest"]["scarab"]["dt_s"] == 1e-7 and data["metric"]["name"] == "trajectory"
    html = (out / "sweep.html").read_text()
    for part in ('id="sweep-cheapest"', 'id="sweep-orders"', 'id="sweep-table"', "data:image/png;base64,"):
        assert part in html
    # on purpose, the unstable step runs, and is found unstable: an answer, not a failure
    assert main(["sweep", path, "--codes", "scarab", "--dt", "3e-4,1e-7", "--out", str(tmp_path / "unsafe"),
                 "--unsafe-dt"]) == 0
    with open(tmp_path / "unsafe" / "sweep.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    assert [row["status"] for row in table] == ["unstable", "ran"]
    assert "became unstable" in table[0]["notes"]


@pytest.mark.parametrize("args, message", [
    (["--dt", "0,1e-7"], "--dt: 0 is not a positive"),
    (["--dt", "1e-7,abc"], "--dt: 'abc' is not a number"),
    (["--dt", "inf"], "--dt: inf is not a positive, finite"),
    (["--dt", "1e-7", "--codes", "scarab,fluent"], "unknown code(s) ['fluent']"),
    (["--dt", "1e-7", "--precision", "quad"], "unknown precision(s) ['quad']"),
    (["--dt", "1e-7", "--codes", "scarab", "--precision", "longdouble"], "only yade computes"),
    (["--dt", "1e-7", "--metric", "speed"], "unknown metric 'speed'"),
    (["--dt", "1e-7", "--accuracy", "-1"], "--accuracy: -1 is not a positive"),
    (["--dt", "1e-7", "--damping", "5,-1"], "--damping: -1 is not a finite number >= 0"),
    ([], "no time steps to sweep"),
])
def test_cli_errors_are_one_line_with_exit_code_2(args, message, tmp_path, capsys):
    code = main(["sweep", str(case_path("head_on_undamped")), "--out", str(tmp_path), *args])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("scarab: error: ") and message in err and err.count("\n") == 1


def _with_sweep_table(tmp_path, table):
    path = tmp_path / "free_fall_sweep.toml"
    path.write_text(case_path("free_fall").read_text() + "\n[sweep]\n" + table)
    return path


def test_compare_reports_the_sweep_of_a_case_and_can_skip_it(tmp_path):
    path = _with_sweep_table(tmp_path, 'dt = [2e-3, 1e-3]\nmetric = "trajectory"\naccuracy = 1e-12\n')
    comparison, code = compare(load_case(path), ("scarab",), tmp_path / "with", progress=_quiet)
    assert code == 0 and comparison.extras["sweep"].cheapest["scarab"] is not None
    assert 'id="sweep"' in (tmp_path / "with" / "report.html").read_text()
    assert (tmp_path / "with" / "report_sweep.csv").exists()
    assert "sweep" in json.loads((tmp_path / "with" / "report.json").read_text())
    assert main(["compare", str(path), "--codes", "scarab", "--out", str(tmp_path / "without"), "--no-sweep"]) == 0
    assert 'id="sweep"' not in (tmp_path / "without" / "report.html").read_text()


@pytest.mark.parametrize("table, key", [
    ("dt = [1e-3, 0.0]\n", "sweep.dt[1]"),
    ('dt = [1e-3]\nprecision = ["quad"]\n', "sweep.precision[0]"),
    ('dt = [1e-3]\nmetric = "speed"\n', "sweep.metric"),
    ("dt = [1e-3]\naccuracy = -1.0\n", "sweep.accuracy"),
    ("dt = [1e-3]\nsteps = 3\n", "sweep.steps"),
])
def test_a_bad_sweep_table_names_its_key(table, key, tmp_path):
    with pytest.raises(CaseError) as info:
        load_case(_with_sweep_table(tmp_path, table))
    assert info.value.key == key
