"""The odd one out of a check that three or more codes measured (scarab.comparison): the code
that agrees with none of the others while they agree with each other, and how far each code
departs from the nearest of the others."""

import math

import pytest

from scarab.comparison import FAIL, PASS, SKIP, VerdictLine, odd_one_out, with_consensus

TOL = 1e-9


def _same(codes, tolerance=TOL):
    return dict.fromkeys(codes, tolerance)


def test_three_agreeing_and_one_off_names_the_one_off_and_by_how_much():
    measured = {"scarab": 1.0, "yade": 1.0 + 2e-10, "liggghts": 1.0 - 2e-10, "mycode": 1.5}
    departures, odd = odd_one_out(measured, _same(measured))
    assert odd == "mycode" and departures["mycode"] == pytest.approx(0.5 - 2e-10, rel=1e-12)
    assert departures == pytest.approx({"scarab": 2e-10, "yade": 2e-10, "liggghts": 2e-10, "mycode": 0.5}, rel=1e-6)


def test_two_agreeing_and_one_off_of_three():
    departures, odd = odd_one_out({"scarab": 0.0, "yade": 3e-17, "liggghts": 2e-6}, _same(("scarab", "yade", "liggghts")))
    assert odd == "liggghts" and departures == pytest.approx({"scarab": 3e-17, "yade": 3e-17, "liggghts": 2e-6 - 3e-17})


def test_all_agreeing_names_none():
    measured = {"scarab": 4e-17, "yade": 0.0, "liggghts": 9e-10}
    departures, odd = odd_one_out(measured, _same(measured))
    assert odd is None and departures == pytest.approx({"scarab": 4e-17, "yade": 4e-17, "liggghts": 9e-10 - 4e-17})


def test_all_different_names_none():
    measured = {"a": 0.0, "b": 3.0, "c": 6.0}
    departures, odd = odd_one_out(measured, _same(measured, 1.0))
    assert odd is None and departures == {"a": 3.0, "b": 3.0, "c": 3.0}


def test_a_code_loosened_on_purpose_is_no_odd_one_out_within_its_own_tolerance():
    """YADE's [tolerances.yade] allows it 1e-6 where its discretisation differs: within that it
    agrees with both others, which agree; beyond it, it is the odd one out."""
    tolerances = {"scarab": 1e-10, "yade": 1e-6, "liggghts": 1e-10}
    assert odd_one_out({"scarab": 1e-15, "yade": 5e-7, "liggghts": 2e-15}, tolerances)[1] is None
    assert odd_one_out({"scarab": 1e-15, "yade": 5e-6, "liggghts": 2e-15}, tolerances)[1] == "yade"


def test_a_code_that_never_matched_is_the_odd_one_out_and_fewer_than_three_is_no_consensus():
    departures, odd = odd_one_out({"scarab": 0.0, "yade": 1e-12, "liggghts": math.inf}, _same(("scarab", "yade", "liggghts")))
    assert odd == "liggghts" and departures["liggghts"] == math.inf
    assert odd_one_out({"scarab": 0.0, "yade": 1.0}, _same(("scarab", "yade"))) == ({}, None)


def test_every_line_of_a_check_gets_its_departure_and_the_check_its_odd_one_out():
    lines = [VerdictLine(code, "energy", "reference", value, 1e-5, PASS if value <= 1e-5 else FAIL)
             for code, value in (("scarab", 1e-12), ("yade", 2e-12), ("liggghts", 3e-3))]
    lines += [VerdictLine("yade", "trace vs scarab", "reference", 1e-16, 1e-14, PASS),  # two codes only
              VerdictLine("liggghts", "trace vs scarab", "reference", 2e-16, 1e-14, PASS),
              VerdictLine("scarab", "baseline", "regression", math.nan, 1e-13, SKIP),  # not measured
              VerdictLine("yade", "baseline", "regression", 0.0, 1e-13, PASS),
              VerdictLine("liggghts", "baseline", "regression", 0.0, 1e-13, PASS),
              VerdictLine("exact", "energy", "reference", 0.0, 1e-5, PASS)]  # no code
    out = with_consensus(lines)
    assert [line.odd_one_out for line in out[:3]] == ["liggghts"] * 3
    assert out[2].departure == pytest.approx(3e-3 - 2e-12) and out[0].departure == pytest.approx(1e-12)
    assert all(math.isnan(line.departure) and line.odd_one_out == "" for line in out[3:])
    assert [dataclass_fields(line) for line in out[3:]] == [dataclass_fields(line) for line in lines[3:]]


def dataclass_fields(line):
    return (line.code, line.name, line.tier, line.status)


def test_repeated_lines_are_matched_by_their_order_and_regression_lines_have_no_consensus():
    """Two lines of one name per code are two checks (the first with the first), in the
    model's lines and in Comparison.consensus alike; a line against each code's own stored
    baseline has no consensus to depart from."""
    from scarab.comparison import Comparison

    codes = ("scarab", "yade", "liggghts")
    lines = [VerdictLine(code, "velocity of ball 1", "reference", value, TOL, PASS, group="references")
             for code in codes for value in ((0.0, 5.0) if code != "liggghts" else (1.0, 5.0))]
    lines += [VerdictLine(code, "positions vs baseline (max, m)", "regression", 0.0, TOL, PASS, group="regression")
              for code in codes]
    marked = with_consensus(lines)
    first = {c.code: c for c in marked[0::2][:3]}
    assert first["liggghts"].odd_one_out == "liggghts" and first["liggghts"].departure == 1.0
    assert all(c.odd_one_out == "" and c.departure == 0.0 for c in marked[1:6:2])
    assert all(math.isnan(c.departure) for c in marked[6:])
    comparison = Comparison(*([""] * 4), [], "exact", marked, *([[]] * 8), {})
    assert [(name, departures, odd) for name, _, departures, odd in comparison.consensus()] == [
        ("velocity of ball 1", {"scarab": 0.0, "yade": 0.0, "liggghts": 1.0}, "liggghts"),
        ("velocity of ball 1", {"scarab": 0.0, "yade": 0.0, "liggghts": 0.0}, "")]
