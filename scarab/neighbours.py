"""Candidate contacts with a Verlet skin.

The list holds every ball-ball pair closer than R_i + R_j + skin and every
ball-wall pair closer than R_i + skin. It stays valid until some ball has moved
more than skin / 2 since it was built (two balls closing in at most skin), so it
is rebuilt only then. Ball pairs come from the compiled kernel's cell list (O(n),
scarab/_kernel.c, tested to find the same pairs; README.md's "Choices" has the figures), or from SciPy's `cKDTree` (O(n log n)) where the
kernel is not built; below DENSE_LIMIT balls a direct NumPy distance check is used,
because importing SciPy's spatial module costs more than a whole small run.

Vectors are stored by component, shape (3, n), so that each component is one
contiguous array (the fastest layout for NumPy's gathers and `bincount`).
The NumPy kernel sums per-contact forces onto balls with `bincount` over `sum_index`,
the balls i of all pairs, then j of all pairs, then the balls of the wall contacts.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import hertz
from .compiled import LIBRARY, cell_list_pairs

DENSE_LIMIT = 400  # balls: up to here close_pairs checks all n (n - 1) / 2 pairs directly


def close_pairs(positions, cutoff, reach=None):
    """Index pairs (i < j) of points ((n, 3), m) closer than `cutoff` (m), or, given
    `reach` ((n,), m), with |x_j - x_i| < reach_i + reach_j + cutoff; shape (k, 2), sorted
    by i then j."""
    n = len(positions)
    reach = np.zeros(n) if reach is None else reach
    if n > DENSE_LIMIT and LIBRARY is not None:
        return cell_list_pairs(positions, reach, cutoff)
    widest = 2.0 * float(reach.max(initial=0.0)) + cutoff
    if n > DENSE_LIMIT:
        from scipy.spatial import cKDTree

        pairs = cKDTree(positions).query_pairs(widest, output_type="ndarray")
    else:
        i, j = np.triu_indices(n, 1)
        pairs = np.stack([i, j], axis=1)
    d = positions[pairs[:, 1]] - positions[pairs[:, 0]]
    pairs = pairs[np.sqrt(np.einsum("ij,ij->i", d, d)) < reach[pairs[:, 0]] + reach[pairs[:, 1]] + cutoff]
    return pairs[np.argsort(pairs[:, 0] * n + pairs[:, 1])]  # one int64 key: a single sort, not lexsort's two


@dataclass(frozen=True)
class ContactList:
    """Candidate contacts: ball pairs (i < j) and ball-wall pairs, as index arrays. The
    per-contact radii and contact-law arrays are made on first use (the compiled kernel
    reads the laws as two numbers and the radii per ball, so a rebuild makes none of them)."""

    i: np.ndarray            # first ball of each ball pair
    j: np.ndarray            # second ball of each ball pair
    wall_ball: np.ndarray    # ball of each ball-wall pair
    wall: np.ndarray         # wall index of each ball-wall pair
    wall_normal: np.ndarray  # inward unit normal per ball-wall pair, (3, m)
    wall_offset: np.ndarray  # p . n per ball-wall pair, m
    keys: np.ndarray         # a number naming each contact, ascending, to carry its history across rebuilds
    built_at: np.ndarray     # ball positions when built, (3, n)
    radii: np.ndarray        # radius of every ball, m
    masses: np.ndarray       # mass of every ball, kg
    laws: tuple              # the ContactLaw of ball pairs and of ball-wall contacts
    # where walls move: each wall's p . n when built (m, (walls,)), and the velocity of each
    # ball-wall pair's wall (m/s, (3, m)); with wall_offset, what place_walls updates a step
    walls_built_at: np.ndarray = None
    wall_velocity: np.ndarray = None
    n_walls: int = 0         # walls of the scene

    @cached_property
    def wall_bins(self):
        """bincount bins summing 6 components of vectors on the ball-wall contacts per wall:
        the wall of each contact + component * n_walls."""
        return (self.wall[None, :] + self.n_walls * np.arange(6)[:, None]).ravel()

    @property
    def n_pairs(self):
        return len(self.i)

    @cached_property
    def radius_sum(self):
        """R_i + R_j of each ball pair, m."""
        return self.radii[self.i] + self.radii[self.j]

    @cached_property
    def wall_radius(self):
        """R of the ball of each ball-wall pair, m."""
        return self.radii[self.wall_ball]

    @property
    def hertz(self):
        """Whether some contacts follow Hertz's law (scarab.hertz)."""
        return any(law.hertz for law in self.laws)

    @cached_property
    def hertz_factors(self):
        """(K (N/m^1.5), D (N s/m^1.25)) per contact (scarab.hertz.factors; 0 on linear ones)."""
        ri, rj, masses = self.radii[self.i], self.radii[self.j], self.masses
        mi, mj = masses[self.i], masses[self.j]
        pair = hertz.factors(self.laws[0], ri * rj / (ri + rj), mi * mj / (mi + mj))
        wall = hertz.factors(self.laws[1], self.wall_radius, masses[self.wall_ball])
        return tuple(np.concatenate([p, w]) for p, w in zip(pair, wall))

    @property
    def mindlin(self):
        """Whether some contacts have Mindlin's shear springs (Hertz with friction)."""
        return any(law.mindlin for law in self.laws)

    @cached_property
    def mindlin_factors(self):
        """S = 8 G* sqrt(R*) (N/m^1.5) per contact, k_t = S sqrt(overlap) (scarab.hertz.shear_factors;
        0 on the others)."""
        ri, rj = self.radii[self.i], self.radii[self.j]
        return np.concatenate([hertz.shear_factors(self.laws[0], ri * rj / (ri + rj)),
                               hertz.shear_factors(self.laws[1], self.wall_radius)])

    def per_contact(self, name):
        """The contact laws' value `name` for every contact: ball pairs, then ball-wall pairs."""
        pair, wall = (getattr(law, name) for law in self.laws)
        return np.concatenate([np.full(len(self.i), pair), np.full(len(self.wall), wall)])

    stiffness = cached_property(lambda self: self.per_contact("normal_stiffness"))  # k_n per contact, N/m
    damping = cached_property(lambda self: self.per_contact("normal_damping"))  # c_n per contact, N s/m
    shear_stiffness = cached_property(lambda self: self.per_contact("shear_stiffness"))  # k_t per contact, N/m
    friction = cached_property(lambda self: self.per_contact("friction"))  # sliding Coulomb coefficient
    static_friction = cached_property(lambda self: self.per_contact("static_limit"))  # a sticking link's limit
    tangential_damping = cached_property(lambda self: self.per_contact("tangential_damping"))  # c_t, N s/m
    rolling_friction = cached_property(lambda self: self.per_contact("rolling_friction"))  # mu_r per contact

    @cached_property
    def sum_index(self):
        """bincount bins (see summing_index), made on first use: the NumPy kernel sums with
        them, the compiled one does not."""
        return summing_index(self.i, self.j, self.wall_ball, self.built_at.shape[1])

    def place_walls(self, offsets, velocities):
        """Moving walls: set each ball-wall pair's p . n and wall velocity from the walls'
        (`offsets`, m, (walls,); `velocities`, m/s, (3, walls)), in place."""
        self.wall_offset[:] = offsets[self.wall]
        self.wall_velocity[:] = velocities[:, self.wall]

    def reach(self, skin, wall_offsets=None):
        """How far (m) a ball may move from where the list was built before it is rebuilt: half
        the skin, less, given the walls' p . n now (`wall_offsets`), the farthest a wall moved
        (a ball-wall gap closes by at most the ball's move plus the wall's); <= 0: now."""
        if wall_offsets is None:
            return 0.5 * skin
        return 0.5 * skin - float(np.max(np.abs(wall_offsets - self.walls_built_at), initial=0.0))

    def needs_rebuild(self, positions, skin, wall_offsets=None):
        """Whether some ball moved farther than `reach` since the list was built."""
        moved = positions - self.built_at
        reach = self.reach(skin, wall_offsets)
        return reach <= 0.0 or float(np.max(np.add.reduce(moved * moved, 0))) > reach * reach


def summing_index(i, j, wall_ball, n):
    """bincount bins of links between balls i and j and between wall_ball and walls: the
    ball of concat(i, j, wall_ball) + component * n, for 6 components."""
    return (np.concatenate([i, j, wall_ball])[None, :] + n * np.arange(6)[:, None]).ravel()


def build(positions, radii, masses, wall_points, wall_normals, skin, ball_ball, ball_wall, wall_velocities=None,
          wall_offsets=None):
    """Contact candidates for balls at `positions` (m, (3, n)) with `radii` (m) and
    `masses` (kg).

    Walls are given by points and inward unit normals, both (walls, 3), and where they move
    by their velocities (m/s, (3, walls)) and p . n (m, (walls,)); the contact laws
    `ball_ball` and `ball_wall` give each contact its k_n and c_n."""
    built_at = positions.copy()
    positions = positions.T
    n = len(positions)
    pairs = close_pairs(positions, skin, reach=radii)
    i, j = pairs[:, 0], pairs[:, 1]

    offsets = np.einsum("wk,wk->w", wall_points, wall_normals) if wall_offsets is None else wall_offsets
    gaps = positions @ wall_normals.T - offsets[None, :] - radii[:, None]  # (n, walls)
    wall_ball, wall = np.nonzero(gaps < skin)
    return ContactList(
        i=i, j=j, wall_ball=wall_ball, wall=wall,
        wall_normal=np.ascontiguousarray(wall_normals[wall].T), wall_offset=offsets[wall],
        keys=np.concatenate([i * n + j, n * n + wall_ball * len(wall_normals) + wall]),
        built_at=built_at, radii=radii, masses=masses, laws=(ball_ball, ball_wall),
        walls_built_at=None if wall_velocities is None else offsets, n_walls=len(wall_normals),
        wall_velocity=None if wall_velocities is None else np.ascontiguousarray(wall_velocities[:, wall]),
    )
