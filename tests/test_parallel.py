"""Parallel runs agree with serial ones: the native kernel's threads, LIGGGHTS on two MPI
processes (mpirun) and YADE on two threads, each against its own serial run."""

import numpy as np
import pytest

from scarab.adapters import run_case
from scarab.case import load_case

from conftest import block_case, case_path, needs_full


def _two_ways(case, code, tmp_path, **options):
    serial = run_case(case, code, tmp_path / "one", procs=1, **options)
    parallel = run_case(case, code, tmp_path / "two", procs=2, **options)
    assert parallel.info.get("procs", parallel.info.get("threads")) == 2
    return serial, parallel


@pytest.mark.parametrize("code", ["liggghts", "yade"])
def test_two_processes_agree_with_one_on_the_paper_case(code, tmp_path, request):
    """Splitting the work changes the order of the force sums only: positions to round-off
    amplified over the run (1e-12 m), contact forces to 1e-9."""
    if code == "yade":
        needs_full(request, "YADE's two threads on the paper case: 32 s")
    case = load_case(case_path("paper_50_balls"))
    serial, parallel = _two_ways(case, code, tmp_path, ledger=False)
    assert parallel.info["equilibrium_reached"] and serial.info["equilibrium_reached"]
    assert np.abs(parallel.positions - serial.positions).max() < 1e-12
    one = dict(zip(serial.contacts.keys(), serial.contacts.fn))
    two = dict(zip(parallel.contacts.keys(), parallel.contacts.fn))  # (MPI may list them in another order)
    assert one.keys() == two.keys()
    assert max(abs(two[k] - one[k]) for k in one) < 1e-9 * max(one.values())


def test_kernel_threads_agree_with_one_thread(tmp_path):
    """A 17 x 17 x 16 block of touching frictional balls (4624 balls, some 20000 contacts:
    the kernel splits its loops over balls and over contacts between the threads) pushed
    at a corner: two threads follow one to round-off."""
    case = block_case(tmp_path, 17, 16)
    serial, parallel = _two_ways(case, "scarab", tmp_path)
    assert parallel.info["kernel"] == "compiled" and parallel.info["threads"] == 2
    from scarab.neighbours import close_pairs

    assert case.n_balls >= 4096 and len(close_pairs(case.positions, 0.0201)) > 4096  # the threaded sizes
    scale = np.abs(serial.positions - case.positions).max()
    assert scale > 1e-6  # it moved
    assert np.abs(parallel.positions - serial.positions).max() < 1e-12 * scale / 1e-6
