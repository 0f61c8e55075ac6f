"""Start-up of a 1e5-ball run (issue 17): `python benchmarks/startup.py [--side N] [--repeat K]`
writes a block of N^3 touching balls on a floor as a [[balls.file]] case and prints the
medians of K repeats of: loading the case, the time-step guard (Gershgorin's bound, which
clears the case's step), the eigenvalue estimate the guard no longer needs, and a whole
`scarab run` process of ten steps, with the part of its run before the first step."""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from balls_file import median_seconds  # run as a script: benchmarks/ is on the path
from scarab.case import load_case
from scarab.case.ballfiles import write_packing
from scarab.timestep import check_time_step, critical_time_step

RADIUS = 1e-3  # m
CASE = """[case]
name = "startup_block"
[[balls.file]]
path = "balls.npy"
[[walls]]
name = "floor"
points = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
[contact.ball_ball]
normal_stiffness = 1e5
normal_damping = 0.01
[contact.ball_wall]
normal_stiffness = 1e5
normal_damping = 0.01
[gravity]
acceleration = [0, 0, -9.81]
[control]
dt = 1e-6
end_time = 1e-5
max_initial_overlap = 1e-4
"""


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--side", type=int, default=47, help="balls along an edge of the block (47: 103823)")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    n = args.side**3
    spacing = 1.98 * RADIUS  # touching: every neighbour overlaps by 1 % of a radius
    grid = np.arange(args.side) * spacing + 2.0 * RADIUS
    centres = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), axis=-1).reshape(-1, 3)
    centres += np.random.default_rng(0).uniform(-1e-6, 1e-6, centres.shape)
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        write_packing(folder / "balls.npy", np.arange(1, n + 1), centres, np.zeros((n, 3)), np.full(n, RADIUS),
                      np.full(n, 1e-5), np.zeros((n, 3)))
        path = folder / "case.toml"
        path.write_text(CASE)
        load_s, case = median_seconds(lambda: load_case(path), args.repeat)
        guard_s, cleared = median_seconds(lambda: check_time_step(case), args.repeat)
        bound = critical_time_step(case, bound=True)
        estimate_s, estimate = median_seconds(lambda: critical_time_step(case), 1)
        print(f"{n} balls, dt = {case.dt:.3g} s: load {load_s:.2f} s, time-step guard {guard_s:.2f} s "
              f"(it took the {cleared.method}, {cleared:.4g} s; Gershgorin's bound {bound:.4g} s); the eigenvalue "
              f"estimate {estimate:.4g} s takes {estimate_s:.2f} s")
        wall, before_loop = [], []
        for k in range(args.repeat):
            out = folder / f"run{k}"
            started = time.perf_counter()
            subprocess.run([str(Path(sys.executable).parent / "scarab"), "run", str(path), "--out", str(out)], check=True,
                           stdout=subprocess.DEVNULL)
            wall.append(time.perf_counter() - started)
            info = json.loads((out / "run.json").read_text())
            before_loop.append(info["wall_clock_s"] - info["loop_s"])
        print(f"scarab run of {case.n_balls} balls, 10 steps: {statistics.median(wall):.2f} s the whole process, "
              f"{statistics.median(before_loop):.2f} s of its run outside the step loop (medians of {args.repeat})")


if __name__ == "__main__":
    main()
