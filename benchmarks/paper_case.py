"""Cost of the paper's 50-ball case: native solver against LIGGGHTS, in one run.

Prints the native solver's import time, and per kernel its per-step cost and
whole-process wall time to equilibrium (a fresh `scarab run` process, as a user
starts it); then LIGGGHTS on the same case through the harness, with its full
ledger and without it (`--no-ledger`: the liggghts process itself is then close
to a bare deck), and the ratios. Figures, not a test.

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


def whole_process(code, folder, *options):
    """Wall time (s) of a fresh `scarab run` process for `code`, and its run.json."""
    started = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "scarab.cli", "run", str(CASE), "--code", code, "--out", str(folder), *options],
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
        print(f"paper case (best of {args.repeat} fresh processes each):")
        print(f"  python start-up + imports           {imports:8.3f} s")
        best = {}
        for kernel in ("compiled", "numpy"):
            runs = [whole_process("scarab", Path(tmp) / f"{kernel}{k}", "--kernel", kernel) for k in range(args.repeat)]
            wall, info = best[kernel] = min(runs, key=lambda r: r[0])
            print(f"  native, {kernel:8s} kernel: {info['steps']} steps (dt = {info['dt']:.3g} s) to t = "
                  f"{info['simulated_time']:.4g} s, {1e6 * info['loop_s'] / info['steps']:6.1f} us/step, "
                  f"loop {info['loop_s']:.3f} s, whole process {wall:.3f} s")
        peers = {}
        for label, options in (("full ledger", ()), ("no ledger", ("--no-ledger",))):
            try:
                runs = [whole_process("liggghts", Path(tmp) / f"liggghts{len(peers)}{k}", *options)
                        for k in range(args.repeat)]
            except subprocess.CalledProcessError as exc:
                print(f"  LIGGGHTS through the harness: not available ({exc.stderr.decode().strip()[:200]})")
                return
            peer_wall, peer_info = peers[label] = min(runs, key=lambda r: r[0])
            print(f"  LIGGGHTS, {label:11s}: {peer_info['steps']} steps, its loop {peer_info['loop_s']:.3f} s, "
                  f"the liggghts process {peer_info['wall_clock_s']:.3f} s, whole harness process {peer_wall:.3f} s")
        wall = best["compiled"][0]
        bare = peers["no ledger"][1]["wall_clock_s"]
        print(f"ratio native whole process (compiled, full ledger) / liggghts process without ledger: {wall / bare:.2f}")
        print(f"ratio native whole process / LIGGGHTS whole harness process with full ledger: "
              f"{wall / peers['full ledger'][0]:.2f}")


if __name__ == "__main__":
    main()
