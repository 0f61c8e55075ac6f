"""Cost of the paper's 50-ball case: native solver against LIGGGHTS, in one run.

Prints the native solver's import time, per-step cost, whole-process wall time to
equilibrium (a fresh `scarab run` process, as a user starts it) and, where the
LIGGGHTS adapter and program are available, LIGGGHTS' whole-process wall time
through the harness on the same case, and the ratio. Figures, not a test.

    python benchmarks/paper_case.py [--repeat 3]
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASE = Path(__file__).resolve().parent.parent / "reference_cases" / "paper_50_balls.toml"


def whole_process(code, folder):
    """Wall time (s) of a fresh `scarab run` process for `code`, and its run.json."""
    started = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "scarab.cli", "run", str(CASE), "--code", code, "--out", str(folder)],
        check=True, capture_output=True,
    )
    elapsed = time.perf_counter() - started
    return elapsed, json.loads((Path(folder) / "run.json").read_text())


def import_time():
    started = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import scarab.solver, scarab.case"], check=True)
    return time.perf_counter() - started


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per code; the best is reported")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        imports = min(import_time() for _ in range(args.repeat))
        native = [whole_process("scarab", Path(tmp) / f"scarab{k}") for k in range(args.repeat)]
        wall, info = min(native, key=lambda r: r[0])
        print(f"paper case, native solver (best of {args.repeat}):")
        print(f"  python start-up + imports      {imports:8.3f} s")
        print(f"  steps to equilibrium           {info['steps']:8d}   (dt = {info['dt']:.3g} s, t = {info['simulated_time']:.4g} s)")
        print(f"  per step                       {1e6 * info['loop_s'] / info['steps']:8.1f} us")
        print(f"  time loop                      {info['loop_s']:8.3f} s")
        print(f"  whole process                  {wall:8.3f} s")
        try:
            peer = [whole_process("liggghts", Path(tmp) / f"liggghts{k}") for k in range(args.repeat)]
        except subprocess.CalledProcessError as exc:
            print(f"LIGGGHTS through the harness: not available ({exc.stderr.decode().strip()[:200]})")
            return
        peer_wall, peer_info = min(peer, key=lambda r: r[0])
        print(f"LIGGGHTS through the harness (best of {args.repeat}):")
        print(f"  steps                          {peer_info.get('steps', 0):8d}   (dt = {peer_info.get('dt', 0):.3g} s)")
        print(f"  whole process                  {peer_wall:8.3f} s")
        print(f"ratio native / LIGGGHTS (whole process): {wall / peer_wall:.2f}")


if __name__ == "__main__":
    main()
