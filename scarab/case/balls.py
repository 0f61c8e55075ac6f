"""The balls of a case file: `[[balls.list]]` entries, the generators' balls and those of
`[[balls.file]]` tables, checked (unique ids a float64 holds, finite masses, inertias and
energies) and made into the Case's arrays in id order.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..tomlschema import MAX_INTEGER
from .ballfiles import file_balls
from .checks import check_ball_memory
from .generators import grid_balls, random_balls
from .model import Ball, solid_sphere_inertias


@dataclass(frozen=True)
class BallArrays:
    """The balls as the Case holds them, by ball in id order (the Case's fields of the same
    names)."""

    ids: np.ndarray                 # (n,) int64
    positions: np.ndarray           # (n, 3) m
    velocities: np.ndarray          # (n, 3) m/s
    radii: np.ndarray               # (n,) m
    masses: np.ndarray              # (n,) kg
    inertias: np.ndarray            # (n,) kg m^2
    angular_velocities: np.ndarray  # (n, 3) rad/s

    def fields(self):
        """Field name -> array: the keyword arguments of the Case's ball fields."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def read_balls(table):
    """The balls of the `[balls]` table: explicit `[[balls.list]]` entries, then those of
    the `[[balls.grid]]` and `[[balls.random]]` generators, then `[[balls.file]]` tables,
    as BallArrays."""
    balls = [_listed_ball(entry) for entry in table.tables("list")]
    check_ball_memory(len(balls), table, "list")
    for grid in table.tables("grid"):
        balls.extend(grid_balls(grid, _last_id(balls), len(balls)))
    for cloud in table.tables("random"):
        balls.extend(random_balls(cloud, _last_id(balls), len(balls)))
    files = []
    for entry in table.tables("file"):
        last = max([_last_id(balls)] + [int(f.ids.max()) for f in files])
        files.append(file_balls(entry, last, len(balls) + sum(len(f.ids) for f in files)))
    table.finish()
    if not balls and not files:
        raise table.error("list", "the case has no balls: give [[balls.list]], [[balls.grid]], [[balls.random]] "
                                  "or [[balls.file]] entries")
    arrays, where = _joined(_arrays(balls), [ball.key for ball in balls], files)
    _check_unique_ids(arrays.ids, where, table)
    order = np.argsort(arrays.ids, kind="stable")
    arrays = BallArrays(**{name: values[order] for name, values in arrays.fields().items()})
    if arrays.ids[-1] > MAX_INTEGER:
        key, _ = where(order[-1])
        raise table.error_at(key, f"ball ids run up to {arrays.ids[-1]}, beyond 2**53 = {MAX_INTEGER} "
                                  "(the largest integer a float64 holds exactly)")
    _check_ball_products(arrays, lambda k: where(order[k]), table)
    return arrays


def _joined(listed, keys, files):
    """(BallArrays of the listed and generated balls then each file's, in that order;
    where(k): (the dotted key, the place in its data file or "") of ball k of them)."""
    with np.errstate(over="ignore", under="ignore"):
        parts = [listed] + [BallArrays(f.ids, f.positions, f.velocities, f.radii, f.masses,
                                       f.inertias, f.angular_velocities) for f in files]
        arrays = BallArrays(**{name: np.concatenate([getattr(part, name) for part in parts])
                               for name in listed.fields()})
    starts = np.cumsum([len(keys)] + [len(f.ids) for f in files])

    def where(k):
        if k < len(keys):
            return keys[k], ""
        block = int(np.searchsorted(starts, k, side="right")) - 1
        return files[block].key, f" ({files[block].row(int(k - starts[block]))})"

    return arrays, where


def _listed_ball(entry):
    """The Ball of one `[[balls.list]]` entry."""
    ball = Ball(
        id=entry.integer("id", required=True, minimum=1),
        position=entry.vector("position", required=True),
        velocity=entry.vector("velocity", [0.0, 0.0, 0.0]),
        radius=entry.number("radius", required=True, positive=True),
        mass=entry.number("mass", required=True, positive=True),
        key=entry.key("id"),
        inertia=entry.number("inertia", None, positive=True),
        angular_velocity=entry.vector("angular_velocity", [0.0, 0.0, 0.0]),
    )
    entry.finish()
    return ball


def _last_id(balls):
    """The highest id so far (0 before any): a generator's ids follow it by default."""
    return max((ball.id for ball in balls), default=0)


def _check_unique_ids(ids, where, table):
    """Refuse the first ball whose id an earlier one has, naming both places."""
    order = np.argsort(ids, kind="stable")
    repeated = np.flatnonzero(ids[order][1:] == ids[order][:-1]) + 1  # in `order`, each after its equal
    if len(repeated):
        j = repeated[np.argmin(order[repeated])]
        later, earlier = where(order[j]), where(order[j - 1])
        raise table.error_at(later[0], f"duplicate ball id {ids[order[j]]}{later[1]} (also at "
                                       f"{earlier[0]}{earlier[1]})")


def _arrays(balls):
    """BallArrays of `balls` (in their order), default inertias 2/5 m R^2."""
    radii = np.array([ball.radius for ball in balls], dtype=float)
    masses = np.array([ball.mass for ball in balls], dtype=float)
    given = np.array([math.nan if ball.inertia is None else ball.inertia for ball in balls], dtype=float)
    inertias = np.where(np.isnan(given), solid_sphere_inertias(masses, radii), given)
    return BallArrays(
        ids=np.array([ball.id for ball in balls], dtype=np.int64),
        positions=np.array([ball.position for ball in balls], dtype=float).reshape(-1, 3),
        velocities=np.array([ball.velocity for ball in balls], dtype=float).reshape(-1, 3),
        radii=radii, masses=masses, inertias=inertias.astype(float),
        angular_velocities=np.array([ball.angular_velocity for ball in balls], dtype=float).reshape(-1, 3),
    )


def _check_ball_products(balls, where, table):
    """Each ball's mass and moment of inertia positive and finite (generated masses are
    density times volume, default inertias 2/5 m R^2: either may overflow or underflow),
    and its kinetic energies 1/2 m |v|^2 and 1/2 I |w|^2 (J) finite; `balls`: BallArrays,
    `where(k)`: ball k's dotted key and its place in a data file."""
    with np.errstate(over="ignore", invalid="ignore"):
        energies = {
            "kinetic energy 1/2 m |v|^2 (J)": 0.5 * balls.masses * np.einsum("ij,ij->i", balls.velocities,
                                                                             balls.velocities),
            "rotational energy 1/2 I |w|^2 (J)": 0.5 * balls.inertias * np.einsum("ij,ij->i", balls.angular_velocities,
                                                                                 balls.angular_velocities),
        }
    checks = [(what, values, np.isfinite(values) & (values > 0.0))
              for what, values in (("mass (kg)", balls.masses), ("moment of inertia (kg m^2)", balls.inertias))]
    checks += [(what, values, np.isfinite(values)) for what, values in energies.items()]
    for what, values, good in checks:
        if not good.all():
            k = int(np.argmin(good))
            key, place = where(k)
            key = key if place else key.rsplit(".", 1)[0]
            raise table.error_at(key, f"the {what} of ball {balls.ids[k]}{place} is {float(values[k])!r}: its mass, "
                                      "radius and velocities must keep it a finite float64 (masses and inertias "
                                      "above 0)")
