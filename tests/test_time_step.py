"""The critical time step guard."""

import dataclasses

import pytest

from scarab.cli import main
from scarab.errors import TimeStepError
from scarab.solver import run
from scarab.timestep import critical_time_step, oscillator_limit

from conftest import case_path


def test_single_oscillator_limit_is_two_over_omega():
    assert oscillator_limit(1e4, 0.0) == pytest.approx(2e-4, rel=1e-15)
    assert oscillator_limit(1e4, 5e3) < 2e-4


def test_step_above_the_estimate_is_refused(paper_case):
    limit = critical_time_step(paper_case)
    with pytest.raises(TimeStepError, match="critical time step") as info:
        run(dataclasses.replace(paper_case, dt=1.05 * limit))
    assert f"{limit:.6g}" in str(info.value)


def test_cli_refuses_with_exit_code_2(tmp_path, capsys):
    text = case_path("paper_50_balls").read_text().replace("dt = 1.75e-6", "dt = 5e-6")
    path = tmp_path / "fast.toml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "above the estimated critical time step" in err and "use dt <=" in err
    assert "Traceback" not in err
