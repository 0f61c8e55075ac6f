"""What the effects a scene calls for cost: the paper case's per-step time with the minimal
pipeline (normal springs and dashpots only, as the paper uses), with Hertz's normal law
instead of the linear one (scarab/hertz.py), with Hertz-Mindlin (Hertz with friction:
Mindlin's shear springs and rotation), with a lid moving down onto the box (the walls'
places, velocities, rebuild test and work each step), with shear springs, Coulomb friction and
rotation, and with every effect on (also tangential dashpots, rolling resistance and glued
bonds between all touching pairs). Figures, not a test.

    python benchmarks/effects.py [--steps 3000]
"""

import argparse
import dataclasses
import tempfile
from pathlib import Path

import numpy as np

from scarab.case import ContactLaw, Wall, WallMotion, load_case
from scarab.solver import run
from scarab.timestep import critical_time_step

CASE = Path(__file__).resolve().parent.parent / "reference_cases" / "paper_50_balls.toml"
BONDS = """
[bonds]
glue = "touching"
normal_stiffness = 1e8
shear_stiffness = 5e7
bending_stiffness = 10.0
twisting_stiffness = 10.0
tensile_strength = 1e4
"""


def load_bonds():
    """The bonds of the paper case glued at all pairs touching at the start, read from
    the case file with BONDS appended (a temporary copy)."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / CASE.name
        path.write_text(CASE.read_text() + BONDS)
        return load_case(path).bonds


def per_step(case, kernel):
    result = run(case, kernel=kernel)
    return 1e6 * result.info["loop_s"] / result.info["steps"], result.info["active_effects"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps to time (the loading phase)")
    args = parser.parse_args()
    case = load_case(CASE)
    case = dataclasses.replace(case, equilibrium=None, relaxation=None)

    def with_shear(law, everything):
        return ContactLaw(law.normal_stiffness, law.normal_damping, 0.5 * law.normal_stiffness, 0.5,
                          tangential_damping=0.1 * law.normal_damping if everything else 0.0,
                          rolling_friction=0.05 if everything else 0.0)

    def variant(everything):
        laws = {name: with_shear(getattr(case, name), everything) for name in ("ball_ball", "ball_wall")}
        scene = dataclasses.replace(case, **laws)
        if everything:
            scene = dataclasses.replace(scene, bonds=load_bonds())
        return scene

    shear, full = variant(False), variant(True)
    hertz_law = ContactLaw(0.0, 0.0, model="hertz", young_modulus=2.3e10, poisson_ratio=0.25, restitution=0.3)
    hertz = dataclasses.replace(case, ball_ball=hertz_law, ball_wall=hertz_law)
    mindlin_law = dataclasses.replace(hertz_law, friction=0.5)
    mindlin = dataclasses.replace(case, ball_ball=mindlin_law, ball_wall=mindlin_law)
    dt = 0.9 * min(critical_time_step(c) for c in (full, hertz, mindlin))  # time every scene at the smallest step
    case, hertz, mindlin, shear, full = (dataclasses.replace(c, dt=dt, end_time=args.steps * dt)
                                         for c in (case, hertz, mindlin, shear, full))
    top = float(np.max(case.positions[:, 2] + case.radii))
    lid = Wall("lid", np.array([0.0, 0.0, top + 1e-5]), np.array([0.0, 0.0, -1.0]),  # 10 um above, 0.01 m/s down
               WallMotion(np.zeros(1), np.array([[0.0, 0.0, -0.01]])))
    moving = dataclasses.replace(case, walls=case.walls + (lid,))
    rows = [("minimal, NumPy kernel", case, "numpy"), ("Hertz, NumPy kernel", hertz, "numpy"),
            ("Hertz-Mindlin, NumPy kernel", mindlin, "numpy"), ("moving lid, NumPy kernel", moving, "numpy"),
            ("friction, NumPy kernel", shear, "numpy"), ("every effect on, NumPy kernel", full, "numpy"),
            ("minimal, compiled kernel", case, "compiled"), ("Hertz, compiled kernel", hertz, "compiled"),
            ("Hertz-Mindlin, compiled kernel", mindlin, "compiled"), ("moving lid, compiled kernel", moving, "compiled"),
            ("friction, compiled kernel", shear, "compiled")]
    times = {}
    print(f"paper case, {args.steps} steps of dt = {case.dt:.3g} s (best of 3):")
    for label, scene, kernel in rows:
        best, effects = min(per_step(scene, kernel) for _ in range(3))
        times[label] = best
        print(f"  {label:32s} {best:8.1f} us/step   effects: {', '.join(effects)}")
    print(f"ratio every effect / minimal (NumPy): {times['every effect on, NumPy kernel'] / times['minimal, NumPy kernel']:.2f}")
    for kernel in ("NumPy", "compiled"):
        for effect in ("Hertz", "Hertz-Mindlin", "moving lid", "friction"):
            ratio = times[f"{effect}, {kernel} kernel"] / times[f"minimal, {kernel} kernel"]
            print(f"ratio {effect} / minimal ({kernel}): {ratio:.2f}")
        ratio = times[f"Hertz-Mindlin, {kernel} kernel"] / times[f"friction, {kernel} kernel"]
        print(f"ratio Hertz-Mindlin / friction (linear, {kernel}): {ratio:.2f}")


if __name__ == "__main__":
    main()
