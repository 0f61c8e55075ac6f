"""The energy ledger of an undamped run: bounded, no drift, second order in dt."""

import dataclasses
import math

import numpy as np
from scarab.case import ContactLaw, Load, Ramp
from scarab.solver import run

RAMP = 0.002  # s: a quicker load ramp than the paper's, so the packing rings


def undamped(case, dt, end_time):
    law = ContactLaw(case.ball_ball.normal_stiffness, 0.0)
    return dataclasses.replace(
        case, ball_ball=law, ball_wall=law, relaxation=None, equilibrium=None, dt=dt,
        end_time=end_time, gravity=Ramp(case.gravity.vector, RAMP),
        loads=tuple(Load(load.vector, RAMP, load.balls) for load in case.loads),
        energy_every=1, trace_balls=(),
    )


def test_balance_error_does_not_drift(paper_case):
    result = run(undamped(paper_case, 1.6e-6, 0.022))
    t, error = result.energy["t"], result.energy["balance_error"]
    assert result.energy["dissipated_damping"][-1] == 0.0
    windows = [np.abs(error[(t >= a) & (t < a + 0.004)]).max() for a in np.arange(RAMP, 0.022 - 1e-9, 0.004)]
    assert max(windows) < 2.0 * windows[0]
    input_work = result.energy["work_loads"][-1] + result.energy["work_gravity"][-1]
    assert max(windows) < 1e-5 * input_work


def test_balance_error_is_second_order_in_dt(paper_case):
    errors = []
    for dt in (1.6e-6, 0.8e-6, 0.4e-6):
        result = run(undamped(paper_case, dt, 0.004))
        errors.append(np.abs(result.energy["balance_error"]).max())
    orders = [math.log2(errors[0] / errors[1]), math.log2(errors[1] / errors[2])]
    assert all(1.8 < p < 2.6 for p in orders), orders


def test_resets_are_booked_and_keep_the_ledger_closed(paper_run):
    """A reset moves balls to mean positions: kinetic, elastic and load potential
    change at once, the ledger books the change, and the balance stays closed."""
    e = paper_run.energy
    t, removed = e["t"], e["removed_by_relaxation"]
    assert removed[t < 0.012].max() == 0.0 and removed[-1] != 0.0
    input_work = e["work_loads"][-1] + e["work_gravity"][-1]
    assert np.abs(e["balance_error"]).max() < 1e-6 * input_work


def test_a_run_of_a_few_steps_from_rest_is_not_called_unstable(paper_case):
    """From rest under ramping loads the whole-step kinetic energy F^2 dt^2 / (8 m) comes
    before any work is done, so in the first steps the balance error is as large as the
    energy given: no sign of instability (the check starts at step 100). The same run taken
    on shows its ledger closing."""
    for steps in (1, 2, 99):
        short = run(dataclasses.replace(paper_case, end_time=steps * paper_case.dt, equilibrium=None,
                                        relaxation=None))
        assert short.info["steps"] == steps and "unstable" not in short.info
    longer = run(dataclasses.replace(paper_case, end_time=2000 * paper_case.dt, equilibrium=None, relaxation=None))
    e = longer.energy
    assert abs(e["balance_error"][-1]) < 1e-3 * (abs(e["work_loads"][-1]) + abs(e["work_gravity"][-1]))
