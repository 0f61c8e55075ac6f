"""A validated `Case` written back as a case file (TOML), every ball listed.

What `scarab.case.load_case` reads, `case_document` writes: loading the written file gives
the same case, bit for bit (floats are written as the shortest decimal that reads back
exactly). Generated and transformed cases (`scarab.generate`, `scarab.transform`) go
through here, so that every code reads them from a file like any other case.
`open_box_walls` gives the TOML text of a common scene part, for benchmarks and tests that
write case files on the fly.
"""

import math
from pathlib import Path

import numpy as np
import tomli_w


def _vector(values):
    return [float(v) for v in values]


def _wall(wall, length):
    """A [[walls]] entry: name, points and, if it moves, its velocity_schedule."""
    entry = {"name": wall.name, "points": _wall_points(wall, length)}
    if wall.motion is not None:
        entry["velocity_schedule"] = [[float(t), *_vector(v)] for t, v in zip(wall.motion.times,
                                                                                wall.motion.velocities)]
    return entry


def _wall_points(wall, length):
    """Three points of the wall's plane whose (p2 - p1) x (p3 - p1) is along its normal, the
    second and third `length` (m, a power of two) from the first: so a case in other units
    (lengths times a power of two) is written with its points scaled exactly."""
    n = wall.normal
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a *= length / np.linalg.norm(a)
    b = np.cross(n, a)
    p = wall.point
    return [_vector(p), _vector(p + a), _vector(p + b)]


def _length(case):
    """The power of two (m) at or above the scene's extent from the origin."""
    extent = [float(np.abs(case.positions).max() + case.radii.max())]
    extent += [float(np.abs(w.point).max()) for w in case.walls]
    return 2.0 ** math.ceil(math.log2(max(extent)))


def _law(law):
    if law.hertz:
        table = {"model": "hertz", "young_modulus": law.young_modulus, "poisson_ratio": law.poisson_ratio,
                 "restitution": law.restitution}
        if law.damping_fit != "liggghts":
            table["damping_fit"] = law.damping_fit
        if law.mindlin:
            table["friction"] = law.friction
            if law.static_friction is not None:
                table["static_friction"] = law.static_friction
        return table
    table = {"normal_stiffness": law.normal_stiffness, "normal_damping": law.normal_damping}
    if law.shear_stiffness > 0.0:
        table.update(shear_stiffness=law.shear_stiffness, friction=law.friction)
        if law.static_friction is not None:
            table["static_friction"] = law.static_friction
        if law.tangential_damping > 0.0:
            table["tangential_damping"] = law.tangential_damping
        if law.rolling_friction > 0.0:
            table["rolling_friction"] = law.rolling_friction
    return table


def _reference(ref):
    table = {"quantity": ref.quantity}
    if ref.ball is not None:
        table["ball"] = int(ref.ball)
    if ref.pair is not None:
        table["pair"] = [int(ref.pair[0]), ref.pair[1] if isinstance(ref.pair[1], str) else int(ref.pair[1])]
    if ref.window is not None:
        table["window"] = _vector(ref.window)
    table["value"] = _vector(ref.value) if np.ndim(ref.value) else float(ref.value)
    table["relative_tolerance" if ref.relative else "tolerance"] = float(ref.tolerance)
    if ref.source:
        table["source"] = ref.source
    return table


def _tolerances(tolerances):
    fields = [name for name in type(tolerances).__dataclass_fields__ if name != "by_code"]
    table = {name: getattr(tolerances, name) for name in fields if getattr(tolerances, name) is not None}
    for code, own in tolerances.by_code.items():
        table[code] = {name: getattr(own, name) for name in fields if getattr(own, name) is not None}
    return table


def _bonds(case):
    """[bonds] with every bond listed by its ids, and [[bonds.strength]] for the bonds whose
    strengths differ from the first one's."""
    bonds, ids, names = case.bonds, case.ids, case.wall_names()
    pairs = [[int(ids[a]), int(ids[b])] for a, b in bonds.pairs]
    pairs += [[int(ids[a]), names[w]] for a, w in bonds.walls]
    table = {"pairs": pairs, "normal_stiffness": bonds.normal_stiffness, "normal_damping": bonds.normal_damping,
             "shear_stiffness": bonds.shear_stiffness, "bending_stiffness": bonds.bending_stiffness,
             "twisting_stiffness": bonds.twisting_stiffness,
             "tensile_strength": float(bonds.tensile_strength[0])}
    shear = float(bonds.shear_strength[0])
    if np.isfinite(shear):
        table["shear_strength"] = shear
    strengths = []
    for k, pair in enumerate(pairs):
        tensile, own = float(bonds.tensile_strength[k]), float(bonds.shear_strength[k])
        if tensile != table["tensile_strength"] or own != shear:
            entry = {"pair": pair, "tensile_strength": tensile}
            if np.isfinite(own):
                entry["shear_strength"] = own
            strengths.append(entry)
    if strengths:
        table["strength"] = strengths
    return table


def case_document(case):
    """The TOML document (nested dicts) of `case`."""
    balls = []
    for k in range(case.n_balls):
        balls.append({
            "id": int(case.ids[k]), "position": _vector(case.positions[k]), "radius": float(case.radii[k]),
            "mass": float(case.masses[k]), "inertia": float(case.inertias[k]),
            "velocity": _vector(case.velocities[k]), "angular_velocity": _vector(case.angular_velocities[k]),
        })
    doc = {
        "case": {"name": case.name, "description": case.description},
        "balls": {"list": balls},
        "walls": [_wall(w, _length(case)) for w in case.walls],
        "contact": {"ball_ball": _law(case.ball_ball), "ball_wall": _law(case.ball_wall),
                    "damping_may_pull": case.damping_may_pull},
        "gravity": {"acceleration": _vector(case.gravity.vector), "ramp_time": float(case.gravity.ramp_time)},
        "loads": [{"balls": [int(b) for b in load.balls], "force": _vector(load.vector),
                   "ramp_time": float(load.ramp_time)} for load in case.loads],
        "control": {"dt": case.dt, "end_time": case.end_time, "max_initial_overlap": case.max_initial_overlap},
        "output": {"trace_balls": [int(b) for b in case.trace_balls], "trace_every": case.trace_every,
                   "energy_every": case.energy_every,
                   **({"vtk_every": case.vtk_every} if case.vtk_every is not None else {})},
        "tolerances": _tolerances(case.tolerances),
    }
    if not doc["walls"]:
        del doc["walls"]
    if not doc["loads"]:
        del doc["loads"]
    if case.relaxation is not None:
        doc["relaxation"] = {"average_from": case.relaxation.average_from,
                             "reset_at": _vector(case.relaxation.reset_at)}
    if case.equilibrium is not None:
        doc["equilibrium"] = {"tolerance": case.equilibrium.tolerance, "check_every": case.equilibrium.check_every}
    stability = case.stability
    doc["stability"] = {"overlap_fraction": stability.overlap_fraction, "energy_error": stability.energy_error,
                        "override_time_step_guard": stability.override_time_step_guard}
    if stability.expect is not None:
        doc["stability"]["expect"] = stability.expect
    if case.sweep is not None:
        sweep = case.sweep
        doc["sweep"] = {"dt": _vector(sweep.dt), "precision": list(sweep.precision)}
        if sweep.metric is not None:
            doc["sweep"]["metric"] = sweep.metric
        if sweep.accuracy is not None:
            doc["sweep"]["accuracy"] = sweep.accuracy
        if sweep.damping != (None,):
            doc["sweep"]["damping"] = _vector(sweep.damping)
    if case.statistics is not None:
        stats = case.statistics
        doc["statistics"] = {"measures": list(stats.measures), "ensemble": stats.ensemble,
                             "perturbation": stats.perturbation, "z": stats.z, "significance": stats.significance}
        if stats.region is not None:
            doc["statistics"]["region"] = [_vector(corner) for corner in stats.region]
    if case.bonds is not None:
        doc["bonds"] = _bonds(case)
    if case.references:
        doc["references"] = [_reference(ref) for ref in case.references]
    return doc


def write_case(case, path, header=""):
    """Write `case` to `path` as a case file; `header`: comment lines to open it with."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    comment = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    path.write_text(comment + tomli_w.dumps(case_document(case)))
    return path


def open_box_walls(side):
    """[[walls]] of an open-topped square box: a floor at z = 0 and side walls at x = 0,
    x = side, y = 0 and y = side (m), every normal pointing into the box."""
    s = repr(float(side))
    return f"""[[walls]]
name = "floor"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
[[walls]]
name = "x0"
points = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
[[walls]]
name = "x1"
points = [[{s}, 0.0, 0.0], [{s}, 0.0, 1.0], [{s}, 1.0, 0.0]]
[[walls]]
name = "y0"
points = [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
[[walls]]
name = "y1"
points = [[0.0, {s}, 0.0], [1.0, {s}, 0.0], [0.0, {s}, 1.0]]
"""
