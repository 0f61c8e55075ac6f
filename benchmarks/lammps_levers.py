"""Where LAMMPS' shear springs differ from the native ones, and why: each frictional reference
case through LAMMPS, the native solver, and the native recurrence with LAMMPS' lever arms.
Figures, not a test.

    python benchmarks/lammps_levers.py [CASE ...]

The native solver puts a contact's material points at l = R - overlap/2 from the centres
(the paper's contact point), for their velocity and for the shear force's moment alike.
LAMMPS 29 Sep 2021 (pair granular, fix wall/gran granular) takes, at a ball-ball contact,
the spin velocity with l = R and the moment with l = R - overlap/2, and at a wall contact
both with l = R. The native recurrence run with those levers (the NumPy kernel, its lever
functions swapped for this measurement only) is printed beside the native solver: where it
meets LAMMPS to round-off, the levers are the whole difference, and the case's
[tolerances.lammps] rests on a cause that is measured, not guessed.
"""

import argparse
import contextlib
import tempfile
from pathlib import Path

import numpy as np

import scarab.tangential as tangential
from scarab.adapters import run_case
from scarab.case import load_case
from scarab.solver import run

CASES = Path(__file__).resolve().parent.parent / "reference_cases"
FRICTIONAL = ("sliding_ball", "incline_sliding", "incline_rolling", "oblique_sticking", "paper_50_balls_friction")


@contextlib.contextmanager
def lammps_levers():
    """The native shear springs with LAMMPS' lever arms while the block runs."""
    levers, point_velocity = tangential.levers, tangential.point_velocity
    radii_of = {}

    def moment_levers(radii, links, overlap):
        lever_a, lever_b = levers(radii, links, overlap)
        second = np.concatenate([links.j, links.wall_ball])
        radii_of["a"], radii_of["b"] = radii[links.i], radii[second]
        lever_b = lever_b.copy()
        lever_b[links.n_pairs:] = radii_of["b"][links.n_pairs:]  # a wall contact: R
        return lever_a, lever_b

    def spin_velocity(velocities, spins, links, u, lever_a, lever_b):
        return point_velocity(velocities, spins, links, u, radii_of["a"], radii_of["b"])

    tangential.levers, tangential.point_velocity = moment_levers, spin_velocity
    try:
        yield
    finally:
        tangential.levers, tangential.point_velocity = levers, point_velocity


def apart(a, b, field):
    """The largest difference between the same ball's `field` rows in two results."""
    return float(np.linalg.norm(getattr(a, field) - getattr(b, field), axis=1).max())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="*", default=FRICTIONAL)
    args = parser.parse_args()
    print(f"{'case':26} {'':18} {'positions m':>12} {'velocities m/s':>15} {'spins 1/s':>10}")
    with tempfile.TemporaryDirectory() as folder:
        for name in args.cases:
            case = load_case(CASES / f"{name}.toml")
            theirs = run_case(case, "lammps", Path(folder) / name, ledger=False)
            native = run(case, kernel="numpy")
            with lammps_levers():
                levered = run(case, kernel="numpy")
            for label, ours in (("native", native), ("LAMMPS' levers", levered)):
                print(f"{name:26} {label:18} {apart(ours, theirs, 'positions'):12.2e} "
                      f"{apart(ours, theirs, 'velocities'):15.2e} {apart(ours, theirs, 'spins'):10.2e}", flush=True)


if __name__ == "__main__":
    main()
