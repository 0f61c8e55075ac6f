"""The critical time step guard."""

import dataclasses

import numpy as np
import pytest

from scarab.cli import main
from scarab.errors import TimeStepError
from scarab.solver import run
from scarab.stability import InstabilityError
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
    text = case_path("paper_50_balls").read_text().replace("dt = 1.75e-6", "dt = 6e-6")
    path = tmp_path / "fast.toml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "above the estimated critical time step" in err and "use dt <=" in err
    assert "Traceback" not in err


def _stays_stable(case, dt):
    """Whether the paper case still settles to equilibrium with a closed ledger at dt: an
    unstable run under load chatters in place instead of flying apart, so the measure is
    the energy balance, not the positions (the run's own instability check uses it too)."""
    try:
        result = run(dataclasses.replace(case, dt=dt), unsafe_dt=True)
    except InstabilityError as exc:
        assert "energy grows without input" in str(exc)
        return False
    e = result.energy
    balance = abs(e["balance_error"]).max() / (abs(e["work_gravity"][-1]) + abs(e["work_loads"][-1]))
    return bool(result.info["equilibrium_reached"] and balance < 1e-4)


def test_the_estimate_is_safe_and_within_a_factor_two_of_the_measured_critical_step(paper_case):
    """Bisect for the step at which the paper case goes unstable (measured: 5.15e-6 to
    5.21e-6 s) and hold the estimate against it."""
    estimate = critical_time_step(paper_case)
    stable, unstable = estimate, 2.0 * estimate
    assert _stays_stable(paper_case, stable) and not _stays_stable(paper_case, unstable)
    while unstable / stable > 1.005:
        middle = 0.5 * (stable + unstable)
        stable, unstable = (middle, unstable) if _stays_stable(paper_case, middle) else (stable, middle)
    assert estimate <= stable < unstable <= 2.0 * estimate
    assert unstable / estimate < 1.05  # the measured limit, to within 5 % of the estimate


def _localised_and_full(case, monkeypatch):
    """network_limit of `case` as a big packing (the localised search) and by ARPACK."""
    import scarab.timestep as timestep

    full = timestep.network_limit(case)
    with monkeypatch.context() as patch:
        patch.setattr(timestep, "SPARSE_EXACT", 30)
        return timestep.network_limit(case), full


def test_the_localised_estimate_of_big_packings_is_safe_and_close_to_the_full_eigensolver(tmp_path, monkeypatch,
                                                                                          request):
    """Above SPARSE_EXACT degrees of freedom the highest modes are sought in patches around
    the stiffest and most damped balls and refined in the whole packing: the estimate, with
    its margin, is no higher than ARPACK's over the whole matrix and within 2 % of it, on a
    4913-ball block and on generated packings (seeds 1 and 4 came out above ARPACK's before
    the margin), and the same turned and in other units. Gershgorin's bound (network_bound) is
    below it on every one, turned too, and in other units scales with the time unit."""
    import scarab.timestep as timestep
    from scipy.spatial.transform import Rotation

    from conftest import block_case, needs_full

    needs_full(request, "the full eigensolver on six packings of up to 4913 balls: 18 s")
    from scarab.generate import Family, generated_case
    from scarab.transform import moved, rescaled

    for name, case in [("block", block_case(tmp_path, 17, 17))] + [
            (f"seed {seed}", generated_case(seed, Family(balls=(60, 200)))) for seed in (0, 1, 3, 4, 7)]:
        localised, full = _localised_and_full(case, monkeypatch)
        assert 0.98 * full < localised <= full, (name, localised / full)
        bound = timestep.network_bound(case)  # Gershgorin's: below every mode's limit; 0.998 of it on the
        assert (0.99 * full if name == "block" else 0.4 * full) < bound <= full, name  # block of equal balls,
        # 0.47-0.63 on the generated packings, whose masses span decades and whose light balls are overdamped
    # the same packing turned, or in mm, g and ms, has the same limit (in ms: 1e3 times the number)
    turn = Rotation.from_euler("zyx", [0.9, -0.4, 2.1]).as_matrix()
    for other, factor in ((moved(case, turn, np.array([0.3, -1.2, 0.7])), 1.0), (rescaled(case, 1e3, 1e3, 1e3), 1e3)):
        again, full_again = _localised_and_full(other, monkeypatch)
        assert full_again == pytest.approx(factor * full, rel=1e-9)
        bound = timestep.network_bound(other)  # row sums of |entries| depend on the axes: turned, the
        assert bound <= full_again  # bound changes but stays below; in other units it scales exactly
        assert factor == 1.0 or bound == pytest.approx(factor * timestep.network_bound(case), rel=1e-9)
        assert again == pytest.approx(factor * localised, rel=timestep.POWER_TOLERANCE)


def test_a_big_packing_whose_step_the_bound_clears_is_checked_without_the_estimate(tmp_path, monkeypatch):
    """Above SPARSE_EXACT degrees of freedom the guard first takes Gershgorin's bound of the
    critical step: a step below it passes without the eigenvalue estimate (what start-up at
    1e5 balls spent 7 s on), a step above it but below the estimate passes with the estimate,
    and a step above the estimate is refused."""
    import scarab.timestep as timestep

    from conftest import block_case
    from scarab.timestep import check_time_step

    case = block_case(tmp_path, 17, 17)  # 4913 balls
    bound, estimate = critical_time_step(case, bound=True), critical_time_step(case)
    assert bound < estimate
    assert check_time_step(case, 0.99 * bound) == bound
    assert check_time_step(case, 0.5 * (bound + estimate)) == estimate
    with pytest.raises(TimeStepError):
        check_time_step(case, 1.01 * estimate)
    with monkeypatch.context() as patch:
        patch.setattr(timestep, "network_limit", lambda case: pytest.fail("the estimate was computed"))
        assert check_time_step(case, 0.99 * bound) == bound
