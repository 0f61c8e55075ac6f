"""The exact equilibrium on a generated family of cases (issue 13): does it converge, does it
agree with the native dynamic run to that run's own accuracy, and what does it cost?

    python benchmarks/equilibrium_family.py [--cases 200] [--balls 10:2000] [--first-seed 0]
                                            [--seeds 78,168] [--closed] [--peers yade,liggghts]

For each seed (scarab.generate; --closed: boxes closed by a lid): the case is generated, solved statically from its start
(iterations, residual against its round-off, wall clock), run dynamically to its
equilibrium stop or to a budget of --ball-steps (steps times balls: frictionless packings
with masses over decades settle slowly, their dashpots damping a mode in proportion to its
frequency), and solved statically again from the dynamic run's end, which tells how far
that end was from an equilibrium (the dynamic run's own error).
Agreement in positions and contact forces, "same", "zero mode" or "different", as
`scarab.equilibrium.agreement` defines them. With --peers, each member also runs through
those codes with the same step budget: the worst distance of each from the native run's end
and from the exact answer. Runs go to local processes, one per core.
"""

import argparse
import dataclasses
import os
import statistics
import tempfile
import time
from pathlib import Path
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from scarab.adapters import run_case
from scarab.equilibrium import agreement, solve_equilibrium
from scarab.errors import ScarabError
from scarab.case import load_case
from scarab.generate import Family, delivered_tolerances, generated_case, member_name
from scarab.solver import run


def apart(a, b):
    """The largest distance (m) between the same ball's positions in two results."""
    return float(np.linalg.norm(a.positions - b.positions, axis=1).max())


def peer_figures(case, peers, native, exact):
    """Each peer's distance (m) from the native run's end and from the exact answer, and
    whether it stopped at the native step."""
    figures = {}
    with tempfile.TemporaryDirectory() as folder:
        for code in peers:
            try:
                theirs = run_case(case, code, Path(folder) / code)
            except ScarabError as exc:
                figures[code] = {"failure": str(exc)}
                continue
            figures[code] = {"native_m": apart(theirs, native), "exact_m": apart(theirs, exact),
                             "same_step": theirs.info["steps"] == native.info["steps"]}
    return figures


def measure(seed, balls, ball_steps, peers=(), closed=False, folder=None):
    """One seed's figures, as a dict; the dynamic run stops at its equilibrium stop or after
    `ball_steps` ball-steps (steps times balls), whichever comes first. A member the
    generator cannot make, or the exact solver cannot solve, says so in `failure`. With a
    `folder`, the member is written there, and read from there where it already is."""
    started, family = time.perf_counter(), Family(balls=balls, closed=closed)
    try:
        kept = Path(folder) / f"{member_name(seed, family)}.toml" if folder else None
        if kept and kept.exists() and f"seed {seed}, {family!r}" not in kept.open().readline():  # the header
            raise ScarabError(f"{kept} is not seed {seed} of {family!r}: keep each family in a folder of its own")
        case = load_case(kept) if kept and kept.exists() else generated_case(seed, family, folder)
    except ScarabError as exc:
        return dict(seed=seed, failure=f"generation: {exc}")
    generated = time.perf_counter() - started
    try:
        exact = solve_equilibrium(case)
        tolerances = delivered_tolerances(case, exact)  # by the generator's rule now, for the stop the member carries
    except ScarabError as exc:
        return dict(seed=seed, balls=case.n_balls, failure=f"exact solver: {exc}")
    steps = min(case.n_steps, max(1000, int(ball_steps // case.n_balls)))
    cut = dataclasses.replace(case, end_time=steps * case.dt)
    dynamic = run(cut)
    return dict(seed=seed, balls=case.n_balls, generate_s=generated, iterations=exact.info["newton_iterations"],
                tolerance=tolerances.position, force_tolerance=tolerances.equilibrium_force_relative,
                peers=peer_figures(cut, peers, dynamic, exact), relaxation_steps=exact.info["relaxation_steps"], round_off=exact.info["residual_per_round_off"],
                static_s=exact.info["wall_clock_s"], dynamic_s=dynamic.info["wall_clock_s"],
                steps=dynamic.info["steps"], reached=dynamic.info["equilibrium_reached"],
                **agreement(case, exact, dynamic))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=200)
    parser.add_argument("--balls", default="10:2000", help="MIN:MAX balls (log-uniform)")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--seeds", default="", help="comma-separated seeds to run instead of --first-seed, --cases")
    parser.add_argument("--ball-steps", type=float, default=2e8, help="budget of a dynamic run, steps x balls")
    parser.add_argument("--closed", action="store_true", help="boxes closed by a lid that squeezes the balls")
    parser.add_argument("--cases-folder", default=None,
                        help="keep the members here and read them back next time (generating the large ones takes "
                             "most of the run); a folder per family and generator version")
    parser.add_argument("--peers", default="", help="comma-separated peer codes each member also runs through")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="processes (default: one per core)")
    args = parser.parse_args()
    balls = tuple(int(v) for v in args.balls.split(":"))
    peers = tuple(code for code in args.peers.split(",") if code)
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()] if args.seeds else range(
            args.first_seed, args.first_seed + args.cases)
    except ValueError:
        parser.error(f"--seeds: {args.seeds!r} is not a comma-separated list of whole numbers")
    rows, failures = [], []
    print(f"{'seed':>5} {'balls':>5} {'iter':>4} {'FIRE':>6} {'res/rnd':>7} {'static s':>8} {'dyn s':>7} {'steps':>8} "
          f"{'dx m':>8} {'own dx':>8} {'tol m':>8} {'df':>8} {'own df':>8} {'tol f':>8}  verdict", flush=True)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for r in pool.map(measure, seeds, [balls] * len(seeds), [args.ball_steps] * len(seeds),
                          [peers] * len(seeds), [args.closed] * len(seeds), [args.cases_folder] * len(seeds)):
            if "failure" in r:
                failures.append(r)
                print(f"{r['seed']:5d} {r.get('balls', '-'):>5} FAILED {r['failure']}", flush=True)
                continue
            rows.append(r)
            print(f"{r['seed']:5d} {r['balls']:5d} {r['iterations']:4d} {r['relaxation_steps']:6d} {r['round_off']:7.2g} "
                  f"{r['static_s']:8.3f} {r['dynamic_s']:7.3f} {r['steps']:8d} {r['position_m']:8.1e} {r['own_position_m']:8.1e} {r['tolerance']:8.1e} "
                  f"{r['force']:8.1e} {r['own_force']:8.1e} {r['force_tolerance']:8.1e}  {r['verdict']}{'' if r['reached'] else ' (dynamic: no stop)'}",
                  flush=True)
            for code, figures in r["peers"].items():
                print(f"{'':11} {code}: " + (f"FAILED {figures['failure']}" if "failure" in figures else
                      f"{figures['native_m']:.1e} m from the native end, {figures['exact_m']:.1e} m from the exact "
                      f"answer, {'the same' if figures['same_step'] else 'another'} stop step"), flush=True)
    iterations = [r["iterations"] for r in rows]
    verdicts = {v: sum(r["verdict"] == v for r in rows) for v in ("same", "zero mode", "different")}
    print(f"\n{len(rows)} cases solved, {min(r['balls'] for r in rows)}-{max(r['balls'] for r in rows)} balls; "
          f"failed: {sum(f['failure'].startswith('exact') for f in failures)} in the exact solver, "
          f"{sum(f['failure'].startswith('generation') for f in failures)} in the generator")
    print(f"Newton iterations: median {statistics.median(iterations):g}, max {max(iterations)}; "
          f"FIRE fallback in {sum(r['relaxation_steps'] > 0 for r in rows)} cases")
    for reached, which in ((True, "reached its stop"), (False, "was cut by the budget (an upper bound)")):
        ratio = {r["seed"]: r["static_s"] / r["dynamic_s"] for r in rows if r["reached"] == reached}
        if ratio:
            over = sorted((seed for seed, q in ratio.items() if q > 1.0), key=ratio.get, reverse=True)
            print(f"static / dynamic wall clock where the dynamic run {which}: {len(ratio)} cases, median "
                  f"{statistics.median(ratio.values()):.3g}, max {max(ratio.values()):.3g}; over 1 in {len(over)}"
                  + (" (seeds " + ", ".join(f"{seed}: {ratio[seed]:.2f}" for seed in over[:10]) + ")" if over else ""))
    print("agreement with the dynamic run: " + ", ".join(f"{k} {v}" for k, v in verdicts.items()))
    stopped = [r for r in rows if r["reached"]]
    if stopped:
        print(f"where the dynamic run stopped: native end to exact answer median "
              f"{statistics.median(r['position_m'] for r in stopped):.2g} m, worst {max(r['position_m'] for r in stopped):.2g} m")
        within = [r["own_position_m"] / r["tolerance"] for r in stopped]
        print(f"  its own distance to an exact equilibrium within the member's position tolerance (what its stop "
              f"delivers) in {sum(w <= 1.0 for w in within)} of {len(stopped)} (distance / tolerance: median "
              f"{statistics.median(within):.2g}, max {max(within):.2g}; tolerances "
              f"{min(r['tolerance'] for r in stopped):.2g}-{max(r['tolerance'] for r in stopped):.2g} m)")
        within = [r["own_force"] / r["force_tolerance"] for r in stopped]
        print(f"  its contact forces within the member's force tolerance of that equilibrium's in "
              f"{sum(w <= 1.0 for w in within)} of {len(stopped)} (difference / tolerance: median "
              f"{statistics.median(within):.2g}, max {max(within):.2g}; tolerances "
              f"{min(r['force_tolerance'] for r in stopped):.2g}-{max(r['force_tolerance'] for r in stopped):.2g} "
              f"of the mean contact force)")
    for code in peers:
        ran = [r["peers"][code] for r in rows if "failure" not in r["peers"][code]]
        if ran:
            print(f"{code}: ran {len(ran)} of {len(rows)}, worst {max(f['native_m'] for f in ran):.2g} m from the "
                  f"native end, worst {max(f['exact_m'] for f in ran):.2g} m from the exact answer, "
                  f"{sum(f['same_step'] for f in ran)} at the native stop step")


if __name__ == "__main__":
    main()
