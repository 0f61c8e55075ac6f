"""The case model: a DEM case (balls, walls, contact laws, loads, control and
references) as data, read from a TOML file and validated completely before anything runs.

A case file (format in README.md, examples in `reference_cases/`) gives a frozen `Case`
holding plain NumPy arrays over balls (SI units); every problem raises `CaseError` naming
the file and key. The package, one job a module:
- `model`: the dataclasses of a case and the vocabularies a case file is checked against;
- `files`: case files read within their limits, `extends` chains merged, each key's file;
- `reading`: `load_case`, every table read into the model and the rules between them;
- `balls`: listed, generated and file balls made into the case's arrays and checked;
- `ballfiles`: `[[balls.file]]` packings read from data files, and packings written (`--save-state`);
- `generators`: `[[balls.grid]]` and `[[balls.random]]`;
- `geometry`: walls from points, balls inside walls, initial overlaps, what touches;
- `checks`: what a run can count and hold (steps, resets, memory and disk, contact rates);
- `rates`: the contacts' stiffness and damping rates the time-step estimate works with;
- `variants`: a case with another dashpot or time step (`with_damping`, `with_time_step`).
"""

from .model import (
    BALL_QUANTITIES, METRIC_NAMES, PRECISION_NAMES, QUANTITIES, SCENE_QUANTITIES, VECTOR_QUANTITIES,
    Bonds, Case, ContactLaw, EquilibriumStop, Load, LoadClass, Ramp, Reference, Relaxation, StabilityLimits, Statistics, SweepGrid, Tolerances,
    Wall, WallMotion,
)
from .reading import load_case
from .variants import with_damping, with_time_step

__all__ = [
    "BALL_QUANTITIES", "METRIC_NAMES", "PRECISION_NAMES", "QUANTITIES", "SCENE_QUANTITIES",
    "VECTOR_QUANTITIES", "Bonds", "Case", "ContactLaw", "EquilibriumStop", "Load", "LoadClass", "Ramp", "Reference",
    "Relaxation", "StabilityLimits", "Statistics", "SweepGrid", "Tolerances", "Wall", "WallMotion", "load_case", "with_damping", "with_time_step",
]
