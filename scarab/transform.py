"""Transformations of a whole case under which its physics must not change.

- `moved`: a rigid rotation and translation of everything (balls, walls and their motion,
  gravity, loads, velocities, spins and the references' vectors): the answer is the moved answer;
- `relabelled`: new ball ids, in another order in the file: the answer is relabelled;
- `rescaled`: a consistent change of units, lengths x L, masses x M and times x T, every
  derived quantity scaled with them: the answer is the scaled answer.

These are the metamorphic checks of the harness (tests/test_invariance.py): a code that
breaks one of them has a bug no reference case of one orientation, numbering or unit
would show.
"""

import dataclasses

import numpy as np

from .case import Load, Ramp, Wall, WallMotion

# dimension (length, mass, time) of each reference quantity's value
REFERENCE_UNITS = {
    "position": (1, 0, 0), "velocity": (1, 0, -1), "spin": (0, 0, -1), "acceleration": (1, 0, -2),
    "contact_force": (1, 1, -2), "overlap": (1, 0, 0), "contact_duration": (0, 0, 1), "restitution": (0, 0, 0),
    "parabola": (1, 0, 0), "bond_break_time": (0, 0, 1), "kinetic_energy": (2, 1, -2), "max_overlap": (1, 0, 0),
    "bounce_height": (1, 0, 0),
}
VECTOR_REFERENCES = ("position", "velocity", "spin", "acceleration")


def _frozen(*arrays):
    for array in arrays:
        array.setflags(write=False)
    return arrays


def moved(case, rotation, shift, name=None):
    """`case` rotated by the proper rotation matrix `rotation` (3 x 3) about the origin, then
    shifted by `shift` (m)."""
    rotation, shift = np.asarray(rotation, dtype=float), np.asarray(shift, dtype=float)
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-12) or np.linalg.det(rotation) < 0.0:
        raise ValueError("rotation must be a proper rotation matrix")
    turn = lambda v: np.asarray(v, dtype=float) @ rotation.T  # noqa: E731 (rows of vectors)
    walls = tuple(Wall(w.name, turn(w.point) + shift, turn(w.normal),
                       w.motion and WallMotion(w.motion.times, turn(w.motion.velocities))) for w in case.walls)
    references = []
    for ref in case.references:
        value = ref.value
        if ref.quantity in VECTOR_REFERENCES:
            value = (turn(value) + (shift if ref.quantity == "position" else 0.0)).tolist()
        references.append(dataclasses.replace(ref, value=value))
    positions, velocities, spins = _frozen(turn(case.positions) + shift, turn(case.velocities),
                                           turn(case.angular_velocities))
    statistics = case.statistics
    if statistics is not None and statistics.region is not None:
        if not np.array_equal(np.abs(rotation), np.abs(rotation).round()):
            raise ValueError("a [statistics] region is an axis-aligned box: only rotations that map the axes onto "
                             "the axes carry it")
        corners = turn(statistics.region) + shift
        statistics = dataclasses.replace(statistics, region=np.sort(corners, axis=0))
    return dataclasses.replace(
        case, name=name or case.name, positions=positions, velocities=velocities, angular_velocities=spins,
        walls=walls, gravity=Ramp(turn(case.gravity.vector), case.gravity.ramp_time),
        loads=tuple(dataclasses.replace(load, vector=turn(load.vector)) for load in case.loads),
        references=tuple(references), statistics=statistics,
    )


def relabelled(case, new_ids, name=None):
    """`case` with ball `case.ids[k]` called `new_ids[k]` (distinct positive ints), listed in
    the order of the new ids."""
    new_ids = np.asarray(new_ids, dtype=np.int64)
    if len(set(new_ids.tolist())) != case.n_balls or new_ids.min() < 1:
        raise ValueError("new ids must be distinct positive integers, one per ball")
    label = dict(zip(case.ids.tolist(), new_ids.tolist()))
    order = np.argsort(new_ids, kind="stable")
    copy = case.renumbered(order)  # arrays in the new order; bonds follow the indices
    references = []
    for ref in case.references:
        pair = ref.pair
        if pair is not None:
            pair = (label[pair[0]], pair[1] if isinstance(pair[1], str) else label[pair[1]])
        references.append(dataclasses.replace(ref, ball=None if ref.ball is None else label[ref.ball], pair=pair))
    (ids,) = _frozen(new_ids[order].copy())
    return dataclasses.replace(
        copy, name=name or case.name, ids=ids,
        loads=tuple(dataclasses.replace(load, balls=tuple(label[b] for b in load.balls)) for load in case.loads),
        trace_balls=tuple(label[b] for b in case.trace_balls), references=tuple(references),
    )


def rescaled(case, length=1.0, mass=1.0, time=1.0, name=None):
    """`case` in other units: every length times `length`, mass times `mass`, time times
    `time`, and every derived quantity (velocity L/T, force M L/T^2, stiffness M/T^2,
    damping M/T, inertia M L^2, Young's modulus M/(L T^2), ...) with them."""
    def unit(l, m, t):
        return length ** l * mass ** m * time ** t

    def law(old):
        return dataclasses.replace(
            old, normal_stiffness=old.normal_stiffness * unit(0, 1, -2),
            normal_damping=old.normal_damping * unit(0, 1, -1),
            shear_stiffness=old.shear_stiffness * unit(0, 1, -2),
            tangential_damping=old.tangential_damping * unit(0, 1, -1),
            young_modulus=old.young_modulus * unit(-1, 1, -2))

    bonds = case.bonds
    if bonds is not None:
        bonds = dataclasses.replace(
            bonds, normal_stiffness=bonds.normal_stiffness * unit(0, 1, -2),
            normal_damping=bonds.normal_damping * unit(0, 1, -1), shear_stiffness=bonds.shear_stiffness * unit(0, 1, -2),
            bending_stiffness=bonds.bending_stiffness * unit(2, 1, -2),
            twisting_stiffness=bonds.twisting_stiffness * unit(2, 1, -2),
            tensile_strength=bonds.tensile_strength * unit(1, 1, -2), shear_strength=bonds.shear_strength * unit(1, 1, -2))
    references = []
    for ref in case.references:
        factor = unit(*REFERENCE_UNITS[ref.quantity])
        value = (np.asarray(ref.value, dtype=float) * factor).tolist()
        window = None if ref.window is None else tuple(t * time for t in ref.window)
        references.append(dataclasses.replace(ref, value=value, window=window,
                                              tolerance=ref.tolerance if ref.relative else ref.tolerance * factor))
    tolerances = case.tolerances
    scaled_tolerances = {code: _rescaled_tolerances(own, length) for code, own in tolerances.by_code.items()}
    tolerances = dataclasses.replace(_rescaled_tolerances(tolerances, length), by_code=scaled_tolerances)
    arrays = _frozen(case.positions * length, case.velocities * unit(1, 0, -1), case.radii * length,
                     case.masses * mass, case.inertias * unit(2, 1, 0), case.angular_velocities / time)
    relaxation = case.relaxation
    if relaxation is not None:
        relaxation = dataclasses.replace(relaxation, average_from=relaxation.average_from * time,
                                         reset_at=tuple(t * time for t in relaxation.reset_at))
    statistics = case.statistics
    if statistics is not None and statistics.region is not None:
        statistics = dataclasses.replace(statistics, region=statistics.region * length)
    sweep = case.sweep
    if sweep is not None:
        sweep = dataclasses.replace(sweep, dt=tuple(dt * time for dt in sweep.dt),
                                    damping=tuple(None if c is None else c * unit(0, 1, -1) for c in sweep.damping))
    return dataclasses.replace(
        case, name=name or case.name,
        positions=arrays[0], velocities=arrays[1], radii=arrays[2], masses=arrays[3], inertias=arrays[4],
        angular_velocities=arrays[5],
        walls=tuple(Wall(w.name, w.point * length, w.normal,
                         w.motion and WallMotion(w.motion.times * time, w.motion.velocities * unit(1, 0, -1)))
                    for w in case.walls),
        ball_ball=law(case.ball_ball), ball_wall=law(case.ball_wall),
        gravity=Ramp(case.gravity.vector * unit(1, 0, -2), case.gravity.ramp_time * time),
        loads=tuple(Load(load.vector * unit(1, 1, -2), load.ramp_time * time, load.balls) for load in case.loads),
        dt=case.dt * time, end_time=case.end_time * time, max_initial_overlap=case.max_initial_overlap * length,
        relaxation=relaxation, bonds=bonds, references=tuple(references), tolerances=tolerances, sweep=sweep,
        statistics=statistics,
    )


def _rescaled_tolerances(tolerances, length):
    """Tolerances in lengths scale with them; relative ones stay."""
    trace = None if tolerances.trace is None else tolerances.trace * length
    return dataclasses.replace(tolerances, position=tolerances.position * length,
                               regression_position=tolerances.regression_position * length, trace=trace)

