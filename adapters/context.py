"""The numbers an external code's input is rendered from, taken from a validated case.

Only floats, ints, bools and names that passed `scarab.tomlschema.NAME_PATTERN`
reach a template, so no case text can inject code into a generated script or deck.
"""

import math

import numpy as np

from scarab.errors import NotSupportedError
from scarab.hertz import dashpot_ratio, effective_modulus
from scarab.tomlschema import NAME_PATTERN


def _floats(values):
    return [float(v) for v in values]


def _safe_name(name):
    if not NAME_PATTERN.match(name):
        raise NotSupportedError(f"name {name!r} is not a safe identifier")
    return name


def plane_triangle(point, normal, centre, inradius):
    """Vertices of an equilateral triangle in the plane (point, normal), centred on the
    projection of `centre`, with the given inscribed-circle radius (m): a finite stand-in
    for an infinite wall in codes that build inclined walls from triangles."""
    n = np.asarray(normal, dtype=float)
    c = np.asarray(centre, dtype=float)
    c = c - np.dot(c - np.asarray(point, dtype=float), n) * n
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    angles = np.radians([90.0, 210.0, 330.0])
    return [(c + 2.0 * inradius * (np.cos(a) * u + np.sin(a) * v)).tolist() for a in angles]


def exact_argument(function, target, guess, tries=64):
    """The double x nearest `guess` (within `tries` steps of one ulp either way) for which
    function(x) == target bit for bit, or None: a value a peer code derives from its input
    (a mass from a density, tan of a friction angle) then equals the case's value exactly."""
    lo = hi = guess
    for _ in range(tries):
        for x in (lo, hi):
            if function(x) == target:
                return x
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
    return None


def _law(law):
    """A contact law's numbers (`shear`: whether it has shear springs, linear or Mindlin's); a
    Hertz law's material (E Pa, nu, restitution e) and its force factor kh = 4/3 E* (Pa), the
    Hertz force being kh sqrt(R*) delta^1.5 (scarab.hertz)."""
    values = {"kn": float(law.normal_stiffness), "cn": float(law.normal_damping),
              "kt": float(law.shear_stiffness), "mu": float(law.friction), "shear": law.shear_spring,
              "ct": float(law.tangential_damping), "mur": float(law.rolling_friction), "hertz": law.hertz}
    if law.hertz:
        values.update(E=float(law.young_modulus), nu=float(law.poisson_ratio), e=float(law.restitution),
                      kh=4.0 / 3.0 * effective_modulus(law), betan=dashpot_ratio(law))
    return values


def case_context(case):
    """Plain data of `case` for a template. Each wall has name, point, inward normal, and
    for walls normal to an axis also axis (0, 1, 2), position along it and sense (+1/-1);
    for other walls axis is None. A moving wall has `motion` (its WallMotion) and `path`, its
    points (m) at the motion's knots, where a velocity component turns and at the end (so its
    corners bound every place it goes); a fixed one motion None and path []."""
    walls = []
    for wall in case.walls:
        axis = wall.axis
        moments = [] if wall.motion is None else [*wall.motion.times, *wall.motion.turns(), case.end_time]
        walls.append({
            "name": _safe_name(wall.name),
            "point": _floats(wall.point),
            "normal": _floats(wall.normal),
            "axis": axis,
            "position": None if axis is None else float(wall.point[axis]),
            "sense": None if axis is None else int(math.copysign(1, wall.normal[axis])),
            "motion": wall.motion,
            "path": [_floats(wall.point_at(float(t))) for t in moments],
        })
    balls = [
        {
            "id": int(ball_id), "x": float(x[0]), "y": float(x[1]), "z": float(x[2]),
            "r": float(r), "m": float(m), "inertia": float(inertia),
            "vx": float(v[0]), "vy": float(v[1]), "vz": float(v[2]),
            "wx": float(w[0]), "wy": float(w[1]), "wz": float(w[2]),
        }
        for ball_id, x, v, w, r, m, inertia in zip(
            case.ids, case.positions, case.velocities, case.angular_velocities, case.radii, case.masses,
            case.inertias)
    ]
    return {
        "name": _safe_name(case.name),
        "dt": float(case.dt),
        "balls": balls,
        "walls": walls,
        "ball_ball": _law(case.ball_ball),
        "ball_wall": _law(case.ball_wall),
        "damping_may_pull": bool(case.damping_may_pull),
        "mindlin": case.mindlin,
        "gravity": {"g": _floats(case.gravity.vector), "ramp_time": float(case.gravity.ramp_time)},
        # per ramp time, each loaded ball's total force (scarab's Case.load_classes)
        "loads": [
            {"ramp_time": float(c.ramp_time),
             "balls": [{"id": int(ball), "force": _floats(force)} for ball, force in zip(c.balls, c.vector)]}
            for c in case.load_classes
        ],
        # the steps of ramps, resets and checks are scarab.schedule's, handed to each peer
        "equilibrium": None if case.equilibrium is None else {"tolerance": float(case.equilibrium.tolerance)},
        "trace": {"balls": [int(b) for b in case.trace_balls], "every": int(case.trace_every)},
        "energy_every": int(case.energy_every),
    }
