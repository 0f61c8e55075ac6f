"""What the effects a scene calls for cost: the paper case's per-step time with the minimal
pipeline (normal springs and dashpots only, as the paper uses) against the same case with
shear springs, Coulomb friction and rotation switched on. Figures, not a test.

    python benchmarks/effects.py [--steps 3000]
"""

import argparse
import dataclasses
from pathlib import Path

from scarab.case import ContactLaw, load_case
from scarab.solver import run
from scarab.timestep import critical_time_step

CASE = Path(__file__).resolve().parent.parent / "reference_cases" / "paper_50_balls.toml"


def per_step(case, kernel):
    result = run(case, kernel=kernel)
    return 1e6 * result.info["loop_s"] / result.info["steps"], result.info["active_effects"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps to time (the loading phase)")
    args = parser.parse_args()
    case = load_case(CASE)
    case = dataclasses.replace(case, equilibrium=None, relaxation=None)

    def with_shear(law):
        return ContactLaw(law.normal_stiffness, law.normal_damping, 0.5 * law.normal_stiffness, 0.5)

    full = dataclasses.replace(case, ball_ball=with_shear(case.ball_ball), ball_wall=with_shear(case.ball_wall))
    dt = 0.9 * critical_time_step(full)  # the stiffer scene needs the smaller step: time both at it
    case, full = (dataclasses.replace(c, dt=dt, end_time=args.steps * dt) for c in (case, full))
    rows = [("minimal, NumPy kernel", case, "numpy"), ("every effect on, NumPy kernel", full, "numpy"),
            ("minimal, compiled kernel", case, "compiled"), ("every effect on, compiled kernel", full, "compiled")]
    times = {}
    print(f"paper case, {args.steps} steps of dt = {case.dt:.3g} s (best of 3):")
    for label, scene, kernel in rows:
        best, effects = min(per_step(scene, kernel) for _ in range(3))
        times[label] = best
        print(f"  {label:32s} {best:8.1f} us/step   effects: {', '.join(effects)}")
    for kernel in ("NumPy", "compiled"):
        ratio = times[f"every effect on, {kernel} kernel"] / times[f"minimal, {kernel} kernel"]
        print(f"ratio every effect / minimal ({kernel}): {ratio:.2f}")


if __name__ == "__main__":
    main()
