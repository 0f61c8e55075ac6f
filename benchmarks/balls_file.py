"""Load time of a 1e5-ball case whose balls are in a file ([[balls.file]]), per format:
`python benchmarks/balls_file.py [--balls N] [--repeat K]` prints the median of K loads
(scarab.case.load_case, every check included) and, beside them, the same balls generated
by [[balls.random]]."""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from scarab.case import load_case
from scarab.case.ballfiles import write_packing

SCENE = """
[contact.ball_ball]
normal_stiffness = 1e4
[control]
dt = 1e-5
end_time = 1e-3
"""


def median_seconds(action, repeat):
    """(the median wall clock (s) of `repeat` calls of action(), the last call's value); also
    benchmarks/startup.py's timer."""
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        value = action()
        times.append(time.perf_counter() - started)
    return statistics.median(times), value


def _median_load(path, repeat):
    return median_seconds(lambda: load_case(path), repeat)[0]


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--balls", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    n, radius = args.balls, 1e-3
    side = int(np.ceil(n ** (1.0 / 3.0)))
    cells = np.stack(np.unravel_index(np.arange(n), (side,) * 3), axis=1)
    rng = np.random.default_rng(1)
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        for suffix in ("csv", "npy", "parquet"):
            write_packing(folder / f"balls.{suffix}", np.arange(1, n + 1), (cells + 0.5) * 2.2 * radius,
                          rng.standard_normal((n, 3)), np.full(n, radius), np.full(n, 1e-5), rng.standard_normal((n, 3)))
            case = folder / f"{suffix}.toml"
            case.write_text(f'[case]\nname = "f"\n[[balls.file]]\npath = "balls.{suffix}"\n{SCENE}')
            print(f"{n} balls from .{suffix}: {_median_load(case, args.repeat):.3f} s (median of {args.repeat} loads)")
        generated = folder / "random.toml"
        generated.write_text(f'[case]\nname = "g"\n[[balls.random]]\ncount = {n}\nbox = [[0, 0, 0], [1, 1, 1]]\n'
                             f'radius = {radius}\ndensity = 2500.0\nseed = 1\n{SCENE}')
        print(f"{n} balls from [[balls.random]]: {_median_load(generated, args.repeat):.3f} s")


if __name__ == "__main__":
    main()
