"""Balls a case file generates instead of listing them: `[[balls.grid]]`, a rectangular
grid of equal balls, and `[[balls.random]]`, a loose random cloud reproducible from its
seed. Each generator is refused before it makes its balls if they will not fit in memory.
"""

import math

import numpy as np

from ..tomlschema import MAX_INTEGER
from .checks import check_ball_memory
from .model import Ball, sphere_masses


def grid_balls(grid, last_id, made):
    """The `Ball`s of a rectangular grid of equal balls, numbered with x fastest, then y,
    then z, from first_id (default: after `last_id`); refused before it is made if `made`
    balls and these will not fit in memory."""
    first_id = grid.integer("first_id", last_id + 1, minimum=1)
    xs = grid.numbers("x", required=True)
    ys = grid.numbers("y", required=True)
    zs = grid.numbers("z", required=True)
    check_ball_memory(made + len(xs) * len(ys) * len(zs), grid, "x")
    velocity = grid.vector("velocity", [0.0, 0.0, 0.0])
    radius = grid.number("radius", required=True, positive=True)
    mass = grid.number("mass", required=True, positive=True)
    grid.finish()
    key = grid.key("first_id")
    positions = ([x, y, z] for z in zs for y in ys for x in xs)
    return [Ball(id=first_id + k, position=position, velocity=velocity, radius=radius, mass=mass, key=key)
            for k, position in enumerate(positions)]


def random_balls(cloud, last_id, made):
    """The `Ball`s of a loose random cloud, reproducible from its seed: `count` balls with radii uniform
    in `radius` ([min, max] or one value, m) and mass from `density` (kg/m^3), each in its
    own cell of a lattice of spacing 2.2 R_max filling `box` ([[x0, y0, z0], [x1, y1, z1]],
    m), at a random place in the cell, so no two touch. Cells are drawn at random; ids run
    from the lowest cell up (z, then y, then x). Refused before it is made if `made` balls
    and these will not fit in memory, or if the lattice has more than 2**53 cells."""
    first_id = cloud.integer("first_id", last_id + 1, minimum=1)
    count = cloud.integer("count", required=True, minimum=1)
    check_ball_memory(made + count, cloud, "count")
    box = np.array(cloud.vectors("box", 2, required=True), dtype=float)
    radius = cloud.raw("radius", required=True)
    sizes = cloud.numbers("radius", required=True, minimum=0.0)
    if len(sizes) > 2 or min(sizes) <= 0.0 or sizes[0] > sizes[-1]:
        raise cloud.error("radius", f"must be one radius or [min, max] with 0 < min <= max (m), got {radius!r}")
    density = cloud.number("density", required=True, positive=True)
    seed = cloud.integer("seed", required=True, minimum=0)
    velocity = cloud.vector("velocity", [0.0, 0.0, 0.0])
    cloud.finish()
    low, high = sizes[0], sizes[-1]
    cell = 2.2 * high
    with np.errstate(over="ignore"):
        lattice = np.floor((box[1] - box[0]) / cell)  # cells along x, y, z (inf where that overflows)
    room = math.prod(lattice.tolist()) if np.all(lattice >= 1.0) else 0.0  # cells in the box
    if room > MAX_INTEGER:
        raise cloud.error("box", f"{box.tolist()} holds more than 2**53 cells of 2.2 R_max = {cell!r} m "
                                 "(the most the random draw can number): make it smaller or the balls bigger")
    if room < count:
        raise cloud.error("count", f"{count} balls of radius up to {high!r} m do not fit loosely in the box "
                                   f"{box.tolist()}: it holds at most {int(room)}")
    shape = lattice.astype(int)
    rng = np.random.default_rng(seed)
    cells = np.sort(rng.choice(int(np.prod(shape)), size=count, replace=False))
    index = np.stack(np.unravel_index(cells, shape[::-1]), axis=1)[:, ::-1]  # (x, y, z) cell indices
    radii = rng.uniform(low, high, count) if high > low else np.full(count, high)
    slack = 0.5 * cell - radii
    centres = box[0] + (index + 0.5) * cell + rng.uniform(-1.0, 1.0, (count, 3)) * slack[:, None]
    masses = sphere_masses(radii, density)
    key = cloud.key("count")
    return [Ball(id=first_id + k, position=centres[k].tolist(), velocity=velocity, radius=float(radii[k]),
                 mass=float(masses[k]), key=key)
            for k in range(count)]
