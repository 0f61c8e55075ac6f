"""The columns of the tables every code writes: the energy ledger's terms (J, at whole
steps, see `scarab.energy`) and the trace of chosen balls. The vocabulary the case model
sizes its runs by and every code's reader fills, defined once."""

LEDGER_COLUMNS = [
    "t", "kinetic", "elastic_ball_ball", "elastic_ball_wall", "work_gravity",
    "work_loads", "dissipated_damping", "removed_by_relaxation", "balance_error",
]
# terms of scenes that have them: stored energies and energies lost
ROTATION_COLUMNS = ["kinetic_rotational", "elastic_shear", "dissipated_friction"]
BOND_COLUMNS = ["elastic_bonds", "released_by_bonds"]
ROLLING_COLUMNS = ["dissipated_rolling"]
MOTION_COLUMNS = ["work_walls"]  # the work moving walls do on the balls
MINDLIN_COLUMNS = ["shear_stiffening"]  # what Mindlin springs' stiffening at fixed stretch stores in them
WIDEST = (LEDGER_COLUMNS + ROTATION_COLUMNS + ROLLING_COLUMNS + BOND_COLUMNS + MOTION_COLUMNS
          + MINDLIN_COLUMNS)  # every term, in order

# trace.csv: time (s), ball id, position (m), velocity (m/s), net force (N)
TRACE_COLUMNS = ["t", "id", "x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz"]


def ledger_columns(rotation=False, rolling=False, bonds=False, moving_walls=False, mindlin=False):
    """The ledger's columns, in order, of a scene with those effects: the same in every code."""
    return (LEDGER_COLUMNS + (ROTATION_COLUMNS if rotation else []) + (ROLLING_COLUMNS if rolling else [])
            + (BOND_COLUMNS if bonds else []) + (MOTION_COLUMNS if moving_walls else [])
            + (MINDLIN_COLUMNS if mindlin else []))

# A packing file (`[[balls.file]]`, `scarab run --save-state`): ball id, position (m), radius (m),
# mass (kg), velocity (m/s), angular velocity (rad/s), moment of inertia (kg m^2)
STATE_COLUMNS = ["id", "x", "y", "z", "radius", "mass", "vx", "vy", "vz", "wx", "wy", "wz", "inertia"]
