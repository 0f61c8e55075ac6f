"""The report's summary matrix (scarab.comparison.summarise): for each code and check group,
the worst measured / tolerance and one status."""

import math

from scarab.comparison import FAIL, NEAR, PASS, SKIP, VerdictLine, ratio, summarise


def _line(code, group, measured, tolerance, status=None, name=None):
    if status is None:
        status = SKIP if math.isnan(measured) else PASS if measured <= tolerance else FAIL
    return VerdictLine(code, name or f"{group} {measured}", "reference", measured, tolerance, status, "", group)


def test_each_cell_is_the_worst_ratio_of_its_group_and_one_status():
    checks = [
        _line("yade", "regression", 0.0, 1e-13),
        _line("scarab", "energy", 2e-6, 1e-5),
        _line("scarab", "equilibrium", 2e-11, 1e-10),
        _line("scarab", "equilibrium", 7e-7, 1e-6, name="forces"),    # 0.7 of its tolerance: near
        _line("yade", "equilibrium", 1e-7, 1e-6, FAIL, "missing"),    # within tolerance, but contacts missing
        _line("yade", "equilibrium", 3e-7, 1e-6),
        _line("yade", "energy", 2e-4, 1e-5, name="balance"),           # 20 times over
        _line("yade", "regression", math.nan, 1e-10),
        _line("liggghts", "run", math.nan, 0.0, FAIL, "the run finished"),
        _line("liggghts", "regression", math.nan, 1e-13),
    ]
    summary = summarise(checks)
    assert summary.codes == ("yade", "scarab", "liggghts")                       # as the checks come
    assert [g for g, _ in summary.groups] == ["run", "equilibrium", "energy", "regression"]  # GROUPS order
    cell = summary.cell("scarab", "equilibrium")
    assert (cell.status, cell.check, cell.count) == (NEAR, "forces", 2) and math.isclose(cell.worst, 0.7)
    assert summary.cell("scarab", "energy").status == PASS and math.isclose(summary.cell("scarab", "energy").worst, 0.2)
    cell = summary.cell("yade", "equilibrium")
    assert (cell.status, cell.check) == (FAIL, "missing") and math.isclose(cell.worst, 0.3)
    cell = summary.cell("yade", "energy")
    assert (cell.status, cell.check) == (FAIL, "balance") and math.isclose(cell.worst, 20.0)
    assert summary.cell("yade", "regression").status == PASS and summary.cell("yade", "regression").worst == 0.0
    cell = summary.cell("liggghts", "run")
    assert (cell.status, cell.check) == (FAIL, "the run finished") and math.isnan(cell.worst)
    assert summary.cell("liggghts", "regression").status == SKIP
    assert summary.cell("liggghts", "energy") is None and summary.cell("scarab", "run") is None


def test_a_zero_tolerance_is_met_only_exactly():
    assert ratio(_line("a", "run", 0.0, 0.0)) == 0.0
    assert ratio(_line("a", "run", 1e-300, 0.0)) == math.inf
    assert math.isnan(ratio(_line("a", "run", math.nan, 1.0)))
