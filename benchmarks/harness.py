"""What the harness costs a peer code: its bare program against the same case run through Scarab.

For each peer code of PEERS, on the paper case (walls normal to the axes) and on the same
case turned and shifted as a whole (every wall off-axis), the wall clock of
- the bare program: the case as a user of that code would write it (same contact law,
  walls, gravity and load ramps, skin and neighbour settings), run for as many steps as
  the harness run took, with no harness computes, thermo columns or dumps;
- the program inside the harness (its own process, `wall_clock_s` of run.json) and a whole
  `scarab run` process (Python start-up, writing the input, reading the output back),
  with the full ledger and with `--no-ledger`.
The runs are interleaved (this machine's timings drift by some 40 % from run to run);
each figure is the median of --repeat runs, followed by the ratios harness / bare and
off-axis / axis-aligned. Figures, not a test.

    python benchmarks/harness.py [--repeat 5] [--codes liggghts,yade]
"""

import argparse
import functools
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from scipy.spatial.transform import Rotation

from scarab.adapters import lammps, liggghts
from scarab.adapters.yade import run_bare_script
from scarab.case import load_case
from scarab.casefile import write_case
from scarab.transform import moved

PAPER = Path(__file__).resolve().parent.parent / "reference_cases" / "paper_50_balls.toml"
TURN = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
SHIFT = [0.5, -0.2, 0.1]  # m
LEDGERS = (("no ledger", ("--no-ledger",)), ("ledger", ()))


def scarab_run(code, case_file, folder, options):
    """(seconds of a whole `scarab run` process, seconds of the code's own process, steps)."""
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "scarab.cli", "run", str(case_file), "--code", code, "--out", str(folder),
                    *options], check=True, capture_output=True)
    elapsed = time.perf_counter() - started
    info = json.loads((Path(folder) / "run.json").read_text())
    return elapsed, info["wall_clock_s"], info["steps"]


def deck_bare(adapter):
    """bare(case, steps, folder) of a LAMMPS-family code (`adapter`: its adapter module):
    seconds of its process running the bare deck of `case` for `steps` steps."""
    def bare(case, steps, folder):
        folder.mkdir(parents=True, exist_ok=True)
        adapter.write_inputs(folder, case, adapter.template_values(case, bare_steps=steps))
        return adapter.run_deck(folder, timeout=3600.0)

    return bare


def yade_bare(case, steps, folder):
    """Seconds of the yade process running the bare script of `case` for `steps` steps."""
    return run_bare_script(case, folder, steps)[0]


@dataclass(frozen=True)
class Peer:
    """How to time one peer code: bare(case, steps, folder) -> s, and
    harness(case_file, folder, options) -> (scarab run s, the code's process s, steps)."""

    bare: Callable
    harness: Callable


PEERS = {
    "liggghts": Peer(bare=deck_bare(liggghts), harness=functools.partial(scarab_run, "liggghts")),
    "lammps": Peer(bare=deck_bare(lammps), harness=functools.partial(scarab_run, "lammps")),
    "yade": Peer(bare=yade_bare, harness=functools.partial(scarab_run, "yade")),
}


def scenes(folder):
    """(label, case file, case) of the paper case and of its turned and shifted twin."""
    paper = load_case(PAPER)
    rotated_file = folder / "paper_rotated.toml"
    write_case(moved(paper, TURN, SHIFT, name="paper_rotated"), rotated_file)
    return [("axis-aligned", PAPER, paper), ("off-axis", rotated_file, load_case(rotated_file))]


COLUMNS = ["bare"] + [f"{what}, {ledger}" for what in ("program", "scarab run") for ledger, _ in LEDGERS]


def measure(peer, scene_list, repeat, folder):
    """({(scene label, column of COLUMNS): median seconds}, {scene label: steps}); each repeat
    runs every scene's harness runs and then its bare run for the steps the harness took."""
    times, steps = {}, {}
    for k in range(repeat):
        for label, case_file, case in scene_list:
            for ledger, options in LEDGERS:
                whole, program, steps[label] = peer.harness(case_file, folder / f"{label}_{ledger}_{k}", options)
                times.setdefault((label, f"program, {ledger}"), []).append(program)
                times.setdefault((label, f"scarab run, {ledger}"), []).append(whole)
            times.setdefault((label, "bare"), []).append(peer.bare(case, steps[label], folder / f"{label}_bare_{k}"))
    return {key: statistics.median(values) for key, values in times.items()}, steps


def print_row(title, values, digits):
    """One table row; a value None is left blank."""
    cells = ("" if v is None else f"{v:.{digits}f}" for v in values)
    print(f"  {title:26s}" + "".join(f" {cell:>22s}" for cell in cells))


def report(name, medians, steps, repeat):
    """Print one peer's medians, the ratios harness / bare and off-axis / axis-aligned."""
    labels = list(steps)
    print(f"{name}: " + ", ".join(f"{label} {n} steps" for label, n in steps.items())
          + f"; median of {repeat} interleaved runs, wall clock (s)")
    print(f"  {'':26s}" + "".join(f" {column:>22s}" for column in COLUMNS))
    for label in labels:
        print_row(label, [medians[(label, column)] for column in COLUMNS], 3)
    for label in labels:
        bare = medians[(label, "bare")]
        print_row(f"{label}: harness / bare", [None] + [medians[(label, c)] / bare for c in COLUMNS[1:]], 2)
    aligned, off = labels
    print_row(f"{off} / {aligned}", [medians[(off, c)] / medians[(aligned, c)] for c in COLUMNS], 2)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs of each kind; the median is reported (5)")
    parser.add_argument("--codes", default=",".join(PEERS), help=f"comma-separated peer codes ({', '.join(PEERS)})")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        scene_list = scenes(folder)
        for name in args.codes.split(","):
            if shutil.which(name) is None:
                print(f"{name}: not installed, skipped")
                continue
            report(name, *measure(PEERS[name], scene_list, args.repeat, folder / name), args.repeat)


if __name__ == "__main__":
    main()
