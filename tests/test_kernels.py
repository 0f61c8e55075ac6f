"""The compiled step kernel against the NumPy reference (with and without shear springs),
and the neighbour search paths."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

import scarab.neighbours as neighbours
from scarab.case import load_case
from scarab.fire import ESCAPE_EVERY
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


@pytest.mark.parametrize("mirror, c_struct", [("scarab.stepping.KernelState", "KernelState"),
                                               ("scarab.fire.FireRecord", "Fire")])
def test_a_ctypes_mirror_matches_its_compiled_struct_and_a_wrong_one_is_refused(mirror, c_struct):
    """The C structs' sizes and offsets (scarab_scene_layout, scarab_fire_layout) against
    their ctypes mirrors; a mirror with a field missing, or a field of another size, is a
    clear error."""
    import ctypes
    import importlib

    from scarab.compiled import check_layout, struct_layout

    module, name = mirror.rsplit(".", 1)
    structure = getattr(importlib.import_module(module), name)
    layout = struct_layout(getattr(LIBRARY, {"KernelState": "scarab_scene_layout", "Fire": "scarab_fire_layout"}[c_struct]))
    assert [field[0] for field in layout[1]] == [field for field, _ in structure._fields_]
    check_layout(structure, layout, c_struct)
    fields = structure._fields_
    for changed in (fields[:3] + fields[4:],  # the fourth field dropped
                    [(field, ctypes.c_int32 if field == "m_walls" else kind) for field, kind in fields]):
        wrong = type(name, (ctypes.Structure,), {"_fields_": changed})
        with pytest.raises(RuntimeError, match=f"does not match the C struct {c_struct}"):
            check_layout(wrong, layout, c_struct)


def _fire_both_ways(case, size=math.inf):
    """(NumPy, compiled) results of scarab.fire.minimise from the case's start to 1e-6 of its
    largest external force, each with the number of candidate lists it built."""
    from scarab.equilibrium import Statics
    from scarab.fire import magnitudes, minimise

    runs = []
    for compiled in (False, True):
        statics, built = Statics(case), []
        candidates = statics.candidates
        statics.candidates = lambda x: built.append(1) or candidates(x)
        x = np.array(case.positions.T, order="C")
        target = 1e-6 * float(magnitudes(statics.external).max())
        runs.append((*minimise(statics, x, x.copy(), size, 20000, target, compiled=compiled), len(built)))
    return runs


@pytest.mark.parametrize("variant", ["paper", "generated", "turned", "rescaled"])
def test_compiled_and_numpy_fire_steps_agree_to_round_off(variant):
    """FIRE energy minimisation (scarab/_fire.c against scarab.fire.numpy_steps): the same
    number of steps and of candidate lists, and the same positions to round-off, on the
    paper's case and on a closed generated member, as drawn, turned and in other units (its
    balls move across a rebuild of the candidate list)."""
    from scarab.generate import Family, generated_case
    from scarab.transform import moved, rescaled

    from conftest import CASES, SHIFT, TURN

    case = load_case(CASES / "paper_50_balls.toml") if variant == "paper" else \
        generated_case(0, Family(balls=(10, 40), closed=True))
    if variant == "turned":
        case = moved(case, TURN, SHIFT)
    elif variant == "rescaled":
        case = rescaled(case, 2.0**3, 2.0**-2, 2.0**5)
    (x_ref, steps_ref, escaped_ref, lists_ref), (x, steps, escaped, lists) = _fire_both_ways(case)
    assert (steps, lists, escaped) == (steps_ref, lists_ref, None) and escaped_ref is None
    assert 0 < steps < 20000 and (lists >= 2 or variant == "paper")
    size = float(np.abs(case.positions).max() + case.radii.max())
    assert np.abs(x - x_ref).max() <= 1e-12 * size
    assert np.abs(x - case.positions.T).max() > 1e-6 * size  # it did move the balls


@pytest.mark.parametrize("scene", ["pushed sideways on a floor", "falling with no wall"])
def test_compiled_and_numpy_fire_both_stop_a_ball_that_escapes(tmp_path, scene):
    """A ball pushed sideways on a frictionless floor slides away, one with no wall falls (no
    contact at all): both FIRE paths stop at the same check (every ESCAPE_EVERY steps) once it
    is farther than the scene's size, and name it."""
    import dataclasses

    text = case_path("resting_ball").read_text().replace("force = [0.0, 0.0, -100.0]", "force = [10.0, 0.0, -100.0]")
    path = tmp_path / "pushed.toml"
    path.write_text(text)
    case = load_case(path)
    if scene == "falling with no wall":
        case = dataclasses.replace(case, walls=())
    (x_ref, steps_ref, escaped_ref, _), (x, steps, escaped, _) = _fire_both_ways(case, size=0.05)
    assert steps == steps_ref and steps % ESCAPE_EVERY == 1
    assert escaped.tolist() == escaped_ref.tolist() == [True]
    assert np.abs(x - x_ref).max() <= 1e-12 * 0.05


@pytest.mark.parametrize("turned", [False, True], ids=["as written", "turned"])
def test_compiled_fire_rests_a_loaded_ball_at_its_analytical_overlap(turned):
    """FIRE alone, compiled, brings the resting ball (weight and a 100 N load on a floor,
    k = 1e6 N/m) to the overlap (F + m g) / k = 1.00196133e-4 m, to within its force target
    over the stiffness; turned and moved, to the turned answer."""
    from scarab.equilibrium import Statics
    from scarab.fire import minimise
    from scarab.transform import moved

    from conftest import SHIFT, TURN

    case = load_case(case_path("resting_ball"))
    if turned:
        case = moved(case, TURN, SHIFT)
    statics, target = Statics(case), 1e-9  # N
    x = np.array(case.positions.T, order="C")
    rest, steps, escaped = minimise(statics, x, x.copy(), math.inf, 20000, target, compiled=True)
    assert escaped is None and 0 < steps < 20000
    expected = np.array([0.0, 0.0, 0.01 - (100.0 + 0.02 * 9.80665) / 1e6])
    if turned:
        expected = TURN @ expected + SHIFT
    assert np.abs(rest[:, 0] - expected).max() <= 2.0 * target / 1e6
