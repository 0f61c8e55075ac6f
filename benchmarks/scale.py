"""Performance at scale: a loosely poured packing settling under gravity in a walled box
(radii 4-6 mm, frictional or frictionless contacts), run natively and in LIGGGHTS through
the adapter in the same run, at 1e3 and 1e4 balls (1e5 with --large).

The packing is first poured from a seeded loose cloud and settled natively (not timed)
to a mean coordination of about 4-5; then both codes run the same number of steps from
that state. Prints, per size and contact model, particle-steps per second, time per step,
peak memory of the process and the native / LIGGGHTS ratios (each the fastest of
--repeat runs below 1e5 balls), the native run's share of
neighbour search and contact bookkeeping, and the slope of log(time per step) against
log(balls). Figures, not a test.

    python benchmarks/scale.py [--steps 2000] [--large] [--sizes 1000,10000] [--repeat 3] [--keep DIR]
"""

import argparse
import hashlib
import json
import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from scarab.scenes import open_box_walls

CASE = """# written by benchmarks/scale.py: {count} balls poured into a box
[case]
name = "scale_{count}"

{balls}

{walls}
[contact.ball_ball]
normal_stiffness = 1e5
normal_damping = 4.0
{tangential}

[gravity]
acceleration = [0.0, 0.0, -9.80665]

[control]
dt = 2e-5
end_time = {end_time!r}
max_initial_overlap = 1e-3

[output]
energy_every = 100
"""
CELL = 2.2 * 0.006  # the generator's lattice spacing, m


RUNS = (("scarab", 1), ("scarab", 2), ("liggghts", 1), ("liggghts", 2))  # (code, cores)
SETTLE_MIN = 0.4  # s of pouring and settling before the timed steps, at least


def box(count):
    """(side, height) of the box, m: about twice as tall as wide, the cloud filling it."""
    per_layer = math.ceil((count / 2.0) ** (2.0 / 3.0))  # cells per layer of a 1:1:2 box
    cells = math.isqrt(per_layer) + 1
    return CELL * cells, CELL * (math.ceil(count / (cells - 1) ** 2) + 1)


def settle_time(count):
    """Pouring and settling time (s): the fall from the top of the box and 0.2 s more."""
    return max(SETTLE_MIN, math.sqrt(2.0 * box(count)[1] / 9.80665) + 0.2)


def case_text(count, steps, friction, balls=None):
    """The case of `count` balls in the box, for `steps` steps: the loose cloud, or the
    given [[balls.list]] text."""
    side, height = box(count)
    cloud = (f"[[balls.random]]\ncount = {count}\nbox = [[0.0, 0.0, 0.0], [{side!r}, {side!r}, {height!r}]]\n"
             "radius = [0.004, 0.006]\ndensity = 2500.0\nseed = 7\n")
    tangential = "shear_stiffness = 5e4\nfriction = 0.5" if friction else ""
    return CASE.format(count=count, walls=open_box_walls(side), balls=balls or cloud, tangential=tangential,
                       end_time=steps * 2e-5)


def settled(count, friction, folder, keep=None):
    """[[balls.list]] text of the packing poured and settled for settle_time(count), and its
    mean coordination (contacts per ball, walls included). With `keep` (a folder), the
    packing is stored there under the hash of its pouring case and reused by later runs."""
    from scarab.case import load_case
    from scarab.solver import run

    pour = case_text(count, round(settle_time(count) / 2e-5), friction)
    stored = None
    if keep is not None:
        stored = Path(keep) / f"settled_{count}_{int(friction)}_{hashlib.sha256(pour.encode()).hexdigest()[:12]}.toml"
        if stored.exists():
            head, balls = stored.read_text().split("\n", 1)
            return balls, float(head.split("=")[1])
    path = Path(folder) / f"pour_{count}_{int(friction)}.toml"
    path.write_text(pour)
    case = load_case(path)

    def progress(step, steps, t):
        sys.stderr.write(f"\r  settling {count} balls: step {step}/{steps} ({100 * step // steps} %)")

    result = run(case, progress=progress if sys.stderr.isatty() else None)
    if sys.stderr.isatty():
        sys.stderr.write("\n")
    rows = [f"[[balls.list]]\nid = {i}\nposition = [{x!r}, {y!r}, {z!r}]\nradius = {r!r}\nmass = {m!r}\n"
            for i, (x, y, z), r, m in zip(case.ids.tolist(), result.positions.tolist(), case.radii.tolist(),
                                          case.masses.tolist())]
    pairs = sum(str(b).isdigit() for b in result.contacts.b)  # b: a ball id, or a wall name (a letter first)
    walls = len(result.contacts.b) - pairs
    coordination = (2.0 * pairs + walls) / count
    if stored is not None:
        stored.parent.mkdir(parents=True, exist_ok=True)
        stored.write_text(f"# mean coordination = {coordination!r}\n" + "".join(rows))
    return "".join(rows), coordination


def measured(command, folder):
    """Run `command` under GNU time; (run.json of the run, peak resident memory in MB)."""
    Path(folder).mkdir(parents=True, exist_ok=True)
    log = Path(folder) / "time.log"
    subprocess.run(["/usr/bin/time", "-v", "-o", str(log), *command], check=True, capture_output=True)
    peak_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", log.read_text()).group(1))
    return json.loads((Path(folder) / "run.json").read_text()), peak_kb / 1024.0


def run_code(code, path, folder, procs=1):
    command = [sys.executable, "-m", "scarab.cli", "run", str(path), "--code", code, "--out", str(folder),
               "--procs", str(procs)]
    return measured(command + ([] if code == "scarab" else ["--no-ledger"]), folder)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps per run")
    parser.add_argument("--sizes", default="1000,10000", help="ball counts, comma-separated")
    parser.add_argument("--large", action="store_true", help="add 100000 balls")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each code below 1e5 balls, the fastest "
                        "reported (this machine's timings vary by up to 40 %%)")
    parser.add_argument("--keep", metavar="DIR", help="store the settled packings in DIR and reuse them "
                        "(pouring 1e5 balls takes 10-20 minutes)")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")] + ([100000] if args.large else [])
    print(f"poured packing, {args.steps} steps of 2e-5 s from a loose cloud (LIGGGHTS without its ledger):")
    print(f"{'balls':>7} {'model':>12} {'code x cores':>11} {'M p-steps/s':>12} {'us/step':>10} {'peak MB':>8} "
          f"{'rebuilds':>8} {'search %':>8}")
    slopes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for friction in (False, True):
            model = "friction" if friction else "normal only"
            for count in sizes:
                balls, coordination = settled(count, friction, tmp, args.keep)
                path = Path(tmp) / f"scale_{count}_{int(friction)}.toml"
                path.write_text(case_text(count, args.steps, friction, balls))
                print(f"{count:7d} {model:>12} settled for {settle_time(count):.2f} s: "
                      f"mean coordination {coordination:.2f}", flush=True)
                best = {}  # label -> (time per step, peak MB, run.json) of its fastest run
                for _ in range(args.repeat if count < 100000 else 1):  # runs of the codes interleaved
                    for code, procs in RUNS:
                        label = f"{code}x{procs}"
                        info, peak = run_code(code, path, Path(tmp) / f"{label}_{count}_{int(friction)}", procs)
                        per_step = info["loop_s"] / info["steps"]
                        if label not in best or per_step < best[label][0]:
                            best[label] = (per_step, peak, info)
                row = {}
                for label, (per_step, peak, info) in best.items():
                    row[label] = (count / per_step, per_step, peak)
                    search = info.get("neighbour_s", math.nan) / info["loop_s"] * 100.0
                    print(f"{count:7d} {model:>12} {label:>11} {count / per_step / 1e6:12.2f} {1e6 * per_step:10.1f} "
                          f"{peak:8.0f} {info.get('neighbour_rebuilds', ''):>8} {search:8.1f}", flush=True)
                    slopes.setdefault((model, label), []).append((count, per_step))
                (nt, _, nm), (lt, _, lm) = row["scarabx1"], row["liggghtsx1"]
                print(f"{'':7} {'':>12} {'ratio':>11} {nt / lt:12.2f} {'':>10} {nm / lm:8.2f}   (native / LIGGGHTS, 1 core)")
                for code in ("scarab", "liggghts"):
                    print(f"{'':7} {'':>12} {'':>11} speed-up on 2 cores, {code}: "
                          f"{row[code + 'x2'][0] / row[code + 'x1'][0]:.2f}")
    for (model, code), points in slopes.items():
        if len(points) > 1:
            (n0, t0), (n1, t1) = points[0], points[-1]
            print(f"slope d log(time per step) / d log(balls), {model}, {code}: "
                  f"{math.log(t1 / t0) / math.log(n1 / n0):.2f}")


if __name__ == "__main__":
    main()
