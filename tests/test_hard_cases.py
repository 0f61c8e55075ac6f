"""Hard cases (reference_cases/hard/): each keeps the property its [stability] table
states, in every code that can express it - it stays stable (and meets its references),
or its instability is detected. Sized for CI; `pytest --full` adds the large variants and
runs the long ones in YADE, LIGGGHTS and LAMMPS too."""

import numpy as np
import pytest

from scarab.adapters import run_case
from scarab.case import load_case
from scarab.checks import check_references
from scarab.adapters import availability
from scarab.equilibrium import has_exact_equilibrium, solve_equilibrium
from scarab.stability import InstabilityError

from conftest import CASES

HARD = sorted(p.stem for p in (CASES / "hard").glob("*.toml"))
LARGE = {"poured_packing_large"}  # only with --full
PEERS_FULL_ONLY = {"long_undamped"}  # 1e6 steps: the peers' per-step ledgers take minutes
PEERS_NO_LEDGER = {"poured_packing", "poured_packing_large", "radius_ratio", "stiffness_contrast"}  # ledgers: minutes
YADE_FULL_ONLY = {"poured_packing", "radius_ratio"}  # 11-17 s each in YADE (the other peers run them in the suite)


@pytest.mark.parametrize("code", ["scarab", "yade", "liggghts", "lammps"])
@pytest.mark.parametrize("name", HARD)
def test_hard_case_keeps_its_property(name, code, tmp_path, request):
    full = request.config.getoption("--full")
    if name in LARGE and not full:
        pytest.skip("large variant: run with --full")
    if (code != "scarab" and name in PEERS_FULL_ONLY or code == "yade" and name in YADE_FULL_ONLY) and not full:
        pytest.skip("long run in a peer code: run with --full")
    case = load_case(CASES / "hard" / f"{name}.toml")
    assert case.stability.expect in ("stable", "unstable"), "a hard case states the property it keeps"
    reason = availability(code, case)
    if reason is not None:  # a peer may only be missing for a stated reason (CI installs both)
        assert reason.startswith("not supported by"), reason
        pytest.skip(reason)
    options = {} if code == "scarab" else {"ledger": name not in PEERS_NO_LEDGER}
    if case.stability.expect == "unstable":
        with pytest.raises(InstabilityError, match="unstable") as caught:
            run_case(case, code, tmp_path, **options)
        assert caught.value.partial is not None and (tmp_path / "positions.csv").exists()  # nothing lost
        return
    result = run_case(case, code, tmp_path, **options)
    failed = [(c.name, c.measured, c.expected) for c in check_references(case, result) if not c.passed]
    assert not failed
    if has_exact_equilibrium(case):
        assert result.info["equilibrium_reached"]
        exact = solve_equilibrium(case)
        assert np.abs(result.positions - exact.positions).max() < case.tolerances.position
    if code == "scarab" and case.bonds is not None:
        assert result.info["bonds_broken"] > 0  # loaded to failure
    if name == "long_undamped":
        _does_not_drift(case, result)


def _does_not_drift(case, result):
    """1e6 undamped steps: the balance error of the last quarter stays within the bound the
    case sets, and within a few times that of the first quarter (a random walk of O(dt^2)
    impact errors, no systematic drift)."""
    assert result.info["steps"] == 1_000_000
    balance, energy = np.abs(result.energy["balance_error"]), result.energy["kinetic"][0]
    quarter = len(balance) // 4
    first, last = balance[:quarter].max(), balance[-quarter:].max()
    assert last < case.stability.energy_error * energy
    assert last < 10.0 * first, (first, last)
