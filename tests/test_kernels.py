"""The compiled step kernel against the NumPy reference (with and without shear springs),
and the neighbour search paths."""

import os
import subprocess
import sys

import numpy as np
import pytest

import scarab.neighbours as neighbours
from scarab.case import load_case
from scarab.solver import run
from scarab.stepping import LIBRARY

from conftest import assert_runs_agree, case_path

pytestmark = pytest.mark.skipif(LIBRARY is None, reason="the compiled kernel is not built")


@pytest.mark.parametrize("name", ["paper_50_balls", "head_on_c43", "head_on_clamped_c14", "resting_ball", "free_fall",
                                  "sliding_ball", "oblique_impact", "incline_static", "paper_50_balls_friction"])
def test_compiled_and_numpy_steps_agree_to_round_off(name):
    case = load_case(case_path(name))
    ref, fast = run(case, kernel="numpy"), run(case, kernel="compiled")
    assert (ref.info["kernel"], fast.info["kernel"]) == ("numpy", "compiled")
    assert_runs_agree(case, ref, fast)


@pytest.mark.skipif(LIBRARY is None or "_kernel_v4" not in LIBRARY._name, reason="the AVX-512 build is not in use")
def test_baseline_and_avx512_builds_agree(tmp_path):
    """The two builds of the kernel (setup.py; SCARAB_BASELINE_KERNEL picks the baseline one):
    the blocked SIMD pair loop adds the same pairs' shares in the same order as the one-pass
    loop, so the balls move alike; the shear energy and friction loss are summed in another
    order (round-off)."""
    case = load_case(case_path("paper_50_balls_friction"))
    out = tmp_path / "baseline.npz"
    script = ("import numpy as np; from scarab.case import load_case; from scarab.solver import run; "
              "from scarab.compiled import LIBRARY; "
              f"r = run(load_case({str(case.path)!r}), kernel='compiled'); "
              f"np.savez({str(out)!r}, x=r.positions, v=r.velocities, library=LIBRARY._name)")
    subprocess.run([sys.executable, "-c", script], check=True, env={**os.environ, "SCARAB_BASELINE_KERNEL": "1"})
    baseline, wide = np.load(out), run(case, kernel="compiled")
    assert "_kernel_v4" not in str(baseline["library"])
    assert np.abs(baseline["x"] - wide.positions).max() < 1e-14 * np.abs(case.positions).max()
    assert np.abs(baseline["v"] - wide.velocities).max() < 1e-10 * np.abs(wide.velocities).max() + 1e-300


def test_compiled_kernel_follows_neighbour_rebuilds():
    """Free fall moves the ball more than half the skin every step: a rebuild each step."""
    case = load_case(case_path("free_fall"))
    ref, fast = run(case, kernel="numpy"), run(case, kernel="compiled")
    assert fast.info["neighbour_rebuilds"] == ref.info["neighbour_rebuilds"] > 100
    assert np.array_equal(ref.trace[:, :8], fast.trace[:, :8])


def test_dense_tree_and_cell_list_searches_find_the_same_sorted_pairs(monkeypatch):
    """Pairs with |x_j - x_i| < reach_i + reach_j + cutoff (balls of varied radii within a
    skin) by the three searches, against all pairs checked directly, in the same order."""
    rng = np.random.default_rng(7)
    points, reach = rng.random((300, 3)), rng.uniform(0.01, 0.05, 300)
    distances = np.linalg.norm(points[:, None] - points[None], axis=2)
    expected = np.argwhere(np.triu(distances < reach[:, None] + reach[None, :] + 0.02, 1))
    dense = neighbours.close_pairs(points, 0.02, reach)
    monkeypatch.setattr(neighbours, "DENSE_LIMIT", 10)
    cells = neighbours.close_pairs(points, 0.02, reach)
    monkeypatch.setattr(neighbours, "LIBRARY", None)
    tree = neighbours.close_pairs(points, 0.02, reach)
    for found in (dense, cells, tree):
        assert np.array_equal(found, expected)


@pytest.mark.parametrize("n, cutoff", [(1000, 0.08), (5000, 0.02), (600, 0.9)])
def test_the_cell_list_finds_exactly_the_k_d_tree_pairs(n, cutoff):
    """The compiled cell list against SciPy's cKDTree on random points: the same pairs,
    sorted by i then j. The last case has far more pairs than the first guess of room (6 a
    point): it runs again."""
    from scipy.spatial import cKDTree

    from scarab.compiled import cell_list_pairs

    points = np.random.default_rng(n).uniform(0.0, 1.0, (n, 3))
    ours = cell_list_pairs(points, np.zeros(n), cutoff)
    theirs = cKDTree(points).query_pairs(cutoff, output_type="ndarray")
    assert np.array_equal(ours, theirs[np.lexsort((theirs[:, 1], theirs[:, 0]))])


def test_kernel_options_it_cannot_honour_are_one_line_errors(tmp_path, capsys):
    from scarab.cli import main

    bonded = str(case_path("bonded_pair"))
    assert main(["run", bonded, "--kernel", "compiled", "--out", str(tmp_path)]) == 2
    assert "the compiled kernel has no bonds yet" in capsys.readouterr().err
    assert main(["run", bonded, "--procs", "2", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "the NumPy kernel runs on one thread" in err and "Traceback" not in err


def test_the_ctypes_mirror_of_the_scene_matches_the_compiled_struct_and_a_wrong_one_is_refused():
    """The C struct's sizes and offsets (scarab_scene_layout) against the ctypes mirror; a
    mirror with a field missing, or a field of another size, is a clear error."""
    import ctypes

    from scarab.compiled import scene_layout
    from scarab.stepping import KernelState, check_layout

    layout = scene_layout(LIBRARY)
    assert [field[0] for field in layout[1]] == [name for name, _ in KernelState._fields_]
    check_layout(KernelState, layout)
    for fields in (KernelState._fields_[:3] + KernelState._fields_[4:],  # n_groups dropped
                   [(name, ctypes.c_int32 if name == "m_walls" else kind) for name, kind in KernelState._fields_]):
        wrong = type("KernelState", (ctypes.Structure,), {"_fields_": fields})
        with pytest.raises(RuntimeError, match="does not match the C struct KernelState"):
            check_layout(wrong, layout)
