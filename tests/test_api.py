"""The Python API (scarab.load_case, run, read_run, compare): README.md's example runs as
written, and a run folder reads back bit for bit through pandas."""

import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import scarab
from scarab.solver import run as native_run

from conftest import CASES, case_path

ROOT = Path(__file__).resolve().parent.parent


def _readme_example():
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Python API"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts is not installed (.ci/install installs it)")
def test_the_readme_example_runs_as_written(tmp_path, monkeypatch, capsys):
    (tmp_path / "reference_cases").symlink_to(CASES)
    monkeypatch.chdir(tmp_path)
    names = {}
    exec(compile(_readme_example(), "README.md", "exec"), names)
    assert names["exit_code"] == 0 and names["run"].info["equilibrium_reached"]
    assert len(names["checks"]) > 10 and set(names["checks"].status) <= {"pass", "skipped"}
    z = names["run"].positions.set_index("id").loc[46, "z"]
    assert abs(z - 0.052391) < 1e-6  # the paper's ball 46 (m), printed
    assert f"{z:.6f}" in capsys.readouterr().out


def test_a_run_folder_reads_back_bit_for_bit(tmp_path, paper_case):
    run = scarab.run(paper_case, out=tmp_path / "paper")
    result = native_run(paper_case)
    assert np.array_equal(run.positions[["x", "y", "z"]].to_numpy(), result.positions)
    assert np.array_equal(run.positions["id"].to_numpy(), result.ids)
    assert np.array_equal(run.contacts["fn"].to_numpy(), result.contacts.fn)
    assert list(run.contacts["b"]) == [str(b) for b in result.contacts.b]
    for term, values in result.energy.items():
        assert np.array_equal(run.energy[term].to_numpy(), values, equal_nan=True), term
    assert np.array_equal(run.trace.to_numpy(), result.trace)
    again = scarab.read_run(tmp_path / "paper").result()
    assert np.array_equal(again.velocities, result.velocities) and again.info["status"] == "completed"


def test_read_run_names_what_is_missing_or_cut_off(tmp_path):
    scarab.run(case_path("resting_ball"), out=tmp_path / "run")
    energy = tmp_path / "run" / "energy.csv"
    energy.write_text(energy.read_text()[:-5])
    with pytest.raises(ValueError, match="energy.csv is truncated"):
        scarab.read_run(tmp_path / "run")
    (tmp_path / "run" / "positions.csv").unlink()
    with pytest.raises(ValueError, match="has no positions.csv"):
        scarab.read_run(tmp_path / "run")


def test_import_scarab_loads_no_solver():
    import subprocess
    import sys

    code = "import scarab, sys; print('scarab.solver' in sys.modules, 'pandas' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.split() == ["False", "False"]


def test_run_saves_the_state_as_the_command_line_does(tmp_path):
    """scarab.run(..., save_state=PATH) writes the final packing as `scarab run --save-state`
    does: a later case starts from it with [[balls.file]], bit for bit; a target in the run
    folder is refused before anything runs."""
    from scarab.errors import UsageError

    with pytest.raises(UsageError, match="lies in the run folder"):
        scarab.run(case_path("resting_ball"), out=tmp_path / "refused", save_state=tmp_path / "refused" / "s.npy")
    assert not (tmp_path / "refused").exists()
    state = tmp_path / "settled.npy"
    run = scarab.run(case_path("resting_ball"), out=tmp_path / "settle", save_state=state)
    text = case_path("resting_ball").read_text()
    listed = text[text.index("[[balls.list]]"):text.index("[[walls]]")]
    (tmp_path / "again.toml").write_text(text.replace(listed, f'[[balls.file]]\npath = "{state}"\n\n').replace(
        "[control]\n", "[control]\nmax_initial_overlap = 2e-4  # the settled ball presses into the floor\n"))
    again = scarab.load_case(tmp_path / "again.toml")
    assert np.array_equal(again.positions, run.positions[["x", "y", "z"]].to_numpy())
    assert np.array_equal(again.velocities, run.positions[["vx", "vy", "vz"]].to_numpy())
    assert again.ids.tolist() == run.positions["id"].tolist() and again.masses.tolist() == [0.02]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 2**62), st.text(st.characters(codec="utf-8", exclude_categories=["Cs"]), max_size=8),
                          st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
                          st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True)), max_size=30)
       .map(lambda rows: rows + [(1, name, 0.0, -0.0) for name in ("NA", "None", "null", "nan", "")]))
def test_every_table_reads_back_bit_for_bit(tmp_path_factory, rows):
    """write_table then read_table gives back every float bit for bit (signed zeros, subnormals,
    the largest, nan, inf), every id, and every text, commas, quotes and line ends included,
    and names such as NA, None or null as names (line ends in text are written as \\n)."""
    from scarab.results import read_table
    from scarab.runfolder import write_table

    table = pd.DataFrame(rows, columns=["id", "b", "x", "y"]).astype({"id": np.int64, "b": str, "x": float, "y": float})
    path = tmp_path_factory.mktemp("table") / "t.csv"
    write_table(path, table)
    back = read_table(path)
    assert list(back.columns) == ["id", "b", "x", "y"] and len(back) == len(table)
    written = table["b"].str.replace("\r\n?", "\n", regex=True)  # free text's line ends are written as \n
    assert back["id"].tolist() == table["id"].tolist() and back["b"].tolist() == written.tolist()
    for name in "xy":
        assert np.array_equal(back[name].to_numpy(), table[name].to_numpy(), equal_nan=True)
        measured = ~np.isnan(table[name].to_numpy())  # a nan's sign means nothing
        assert np.array_equal(np.signbit(back[name].to_numpy()[measured]), np.signbit(table[name].to_numpy()[measured]))
