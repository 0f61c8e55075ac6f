"""The energy ledger of a run (paper eq. 12-20).

Terms, all in J, at whole steps n:
- kinetic: 1/2 sum m |v_n|^2, with v_n = v(n-1/2) + a_n dt / 2
- elastic_ball_ball, elastic_ball_wall: sum 1/2 k_n overlap^2 (exact potentials)
- work_gravity, work_loads: work done on the balls since t = 0. Both ramp in time,
  so they are no potentials: their work is summed step by step with the
  trapezoidal rule, W += (F_n + F_n+1)/2 . (x_n+1 - x_n)
- dissipated_damping: minus the work of the dashpots, summed the same way
- removed_by_relaxation: kinetic plus elastic energy taken out by the paper's
  resets (mean positions, zero velocities)
- balance_error = kinetic + elastic + dissipated + removed - work_gravity - work_loads
  - (kinetic + elastic at t = 0)

The springs' work is never summed: the balance compares it with their exact
potential, so the error measures the integration (O(dt^2) for leapfrog) and
grows without bound where the integration loses stability.
"""

import numpy as np

LEDGER_COLUMNS = [
    "t", "kinetic", "elastic_ball_ball", "elastic_ball_wall", "work_gravity",
    "work_loads", "dissipated_damping", "removed_by_relaxation", "balance_error",
]


def kinetic_energy(masses, velocities):
    """1/2 sum m |v|^2 (J) for velocities by component, (3, n)."""
    return 0.5 * float(np.add.reduce(velocities * velocities, 0) @ masses)


class Ledger:
    """Rows of the ledger; the work terms come from the stepper's running sums."""

    def __init__(self, capacity):
        self.rows = np.empty((capacity, len(LEDGER_COLUMNS)))
        self.count = 0
        self.removed = 0.0
        self.initial = None

    def remove(self, energy):
        """Book energy (J) taken out by a relaxation reset."""
        self.removed += energy

    def record(self, t, kinetic, elastic_pairs, elastic_walls, work_gravity, work_loads, dissipated):
        stored = kinetic + elastic_pairs + elastic_walls
        if self.initial is None:
            self.initial = stored
        balance = stored + dissipated + self.removed - work_gravity - work_loads - self.initial
        if self.count == len(self.rows):
            self.rows = np.concatenate([self.rows, np.empty_like(self.rows)])
        self.rows[self.count] = (
            t, kinetic, elastic_pairs, elastic_walls, work_gravity, work_loads, dissipated, self.removed, balance,
        )
        self.count += 1

    def table(self):
        """Column name -> array over the recorded rows."""
        rows = self.rows[: self.count]
        return {name: rows[:, k].copy() for k, name in enumerate(LEDGER_COLUMNS)}
