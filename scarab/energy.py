"""The energy ledger of a run (paper eq. 12-20).

Terms, all in J, at whole steps n:
- kinetic: 1/2 sum m |v_n|^2, with v_n = v(n-1/2) + a_n dt / 2
- elastic_ball_ball, elastic_ball_wall: sum 1/2 k_n overlap^2 (exact potentials)
- work_gravity, work_loads: work done on the balls since t = 0. Both ramp in time,
  so they are no potentials: their work is summed step by step with the
  trapezoidal rule, W += (F_n + F_n+1)/2 . (x_n+1 - x_n)
- dissipated_damping: minus the work of the dashpots, summed the same way (on the balls'
  motion relative to the walls where walls move)
- work_walls (scenes with moving walls): the work the walls' contact forces do on the
  balls through the walls' displacement, summed the same way
- shear_stiffening (scenes with Mindlin's shear springs, Hertz contacts with friction): the
  energy their stiffening at a fixed stretch xi puts into them, sum 1/2 (k_t(n) - k_t(n-1))
  xi(n-1) . xi(n) a step (scarab.tangential), which no force's work accounts for
- removed_by_relaxation: kinetic plus elastic energy taken out by the paper's
  resets (mean positions, zero velocities)
- in scenes with shear springs also kinetic_rotational (1/2 sum I |w_n|^2), elastic_shear
  (1/2 sum k_t |xi|^2) and dissipated_friction (the work Coulomb slip takes out); with
  bonds elastic_bonds (1/2 k_b (d - d_0)^2 of intact bonds) and released_by_bonds (the
  elastic energy a bond held when it broke)
- balance_error = kinetic (+ rotational) + elastic (+ shear) + dissipated (+ friction)
  + removed - work_gravity - work_loads (- work_walls) (- shear_stiffening)
  - (the stored energies at t = 0)

The springs' work is never summed: the balance compares it with their exact
potential, so the error measures the integration (O(dt^2) for leapfrog) and
grows without bound where the integration loses stability.
"""

import numpy as np

from .columns import LEDGER_COLUMNS, WIDEST
from .limits import RowTable

STORED = {"kinetic_rotational", "elastic_shear", "elastic_bonds"}
STORED_ORDER = tuple(sorted(STORED, key=WIDEST.index))  # the order they are summed in, the ledger's
LOST = ("dissipated_friction", "dissipated_rolling", "released_by_bonds")  # beyond dissipated_damping


def stored_energy(terms):
    """The energy stored (J) in ledger terms `terms` (column -> value or array): kinetic,
    elastic and, where the scene has them, rotational, shear and bond energy."""
    return (terms["kinetic"] + terms["elastic_ball_ball"] + terms["elastic_ball_wall"]
            + sum(terms[name] for name in STORED_ORDER if name in terms))


def balance_error(terms, initial):
    """The ledger's balance (J), computed in one place for every code: stored + lost +
    removed - work of gravity, loads and moving walls - the shear springs' stiffening -
    `initial` (the energy stored at t = 0)."""
    lost = terms["dissipated_damping"] + sum(terms[name] for name in LOST if name in terms)
    return (stored_energy(terms) + lost + terms["removed_by_relaxation"] - terms["work_gravity"]
            - terms["work_loads"] - terms.get("work_walls", 0.0) - terms.get("shear_stiffening", 0.0) - initial)


def with_balance(terms):
    """`terms` (column -> array over records) with its balance_error column (J) computed."""
    return {**terms, "balance_error": balance_error(terms, stored_energy(terms)[0])}


def ledger_table(measured, columns):
    """A peer's ledger: its `measured` terms (column -> array over records; a term it does
    not measure is absent and becomes nan) as the scene's `columns` (scarab.columns.
    ledger_columns), in that order, with balance_error by the one formula (with_balance)."""
    rows = len(measured["t"])
    terms = with_balance({name: np.asarray(measured[name], dtype=float) if name in measured else np.full(rows, np.nan)
                          for name in columns if name != "balance_error"})
    return {name: terms[name] for name in columns}


def kinetic_energy(masses, velocities):
    """1/2 sum m |v|^2 (J) for velocities by component, (3, n)."""
    return 0.5 * float(np.add.reduce(velocities * velocities, 0) @ masses)


class Ledger:
    """Rows of the ledger; the work terms come from the stepper's running sums. The rows
    are kept in a `scarab.limits.RowTable`, so a run of any length holds a bounded number
    of them in memory."""

    def __init__(self, columns=tuple(LEDGER_COLUMNS)):
        self.columns = list(columns)
        self.rows = RowTable(len(self.columns))
        self.removed = 0.0
        self.initial = None

    def remove(self, energy):
        """Book energy (J) taken out by a relaxation reset."""
        self.removed += energy

    def record(self, t, kinetic, elastic_pairs, elastic_walls, work_gravity, work_loads, dissipated, extras=None):
        """One row; `extras` maps the extra columns to their values (J)."""
        terms = dict(t=t, kinetic=kinetic, elastic_ball_ball=elastic_pairs, elastic_ball_wall=elastic_walls,
                     work_gravity=work_gravity, work_loads=work_loads, dissipated_damping=dissipated,
                     removed_by_relaxation=self.removed, **(extras or {}))
        if self.initial is None:
            self.initial = stored_energy(terms)
        terms["balance_error"] = balance_error(terms, self.initial)
        self.rows.append(np.array([terms[name] for name in self.columns]))

    def ends(self):
        """Column name -> the first and the last recorded rows."""
        rows = np.stack([self.rows.first, self.rows.last])
        return {name: rows[:, k] for k, name in enumerate(self.columns)}

    def table(self):
        """Column name -> array over the recorded rows (views of one memory map where the
        rows outgrew the buffer); no row may be recorded after."""
        rows = self.rows.array()
        if self.rows.spilled:
            return {name: rows[:, k] for k, name in enumerate(self.columns)}
        return {name: rows[:, k].copy() for k, name in enumerate(self.columns)}
