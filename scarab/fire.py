"""Energy minimisation by FIRE (Bitzek, Koskinen, Gaehler, Moseler & Gumbsch 2006, Phys. Rev.
Lett. 97, 170201): damped dynamics with a fictitious inertia that keeps the velocity turned
along the force while the power F . v stays positive, and stops it when it does not.

The fictitious inertia is twice the largest damping metric D (N/m, the diagonal of the
overlapping springs' k e e^T, `damping_metric` of the statics), so that no mode is faster
than one radian per unit of fictitious time; it is weighed again where a contact opens or
closes, on each new candidate list, and every REWEIGH steps as the normals turn. A ball
moves at most a quarter of the statics' `reach` a step, and the candidate list is built
again once a ball has moved half of it.

`numpy_steps` is the readable reference, on any statics (scarab.equilibrium.Statics, or
the generator's pressed lid). Where the statics are plain linear springs and external
forces (`springs_only`), the same steps run compiled (scarab/_fire.c), many a call: at a
few hundred balls NumPy's fixed cost per call, some 30 calls a step, is most of a step.
Tests hold the two to round-off agreement.
"""

import ctypes
import dataclasses
import math

import numpy as np

from .compiled import LIBRARY, check_layout, struct_layout
from .forces import magnitudes

FIRE_DT, FIRE_MIXING = 0.1, 0.1  # FIRE's starting step (fictitious time) and velocity mixing
FIRE_DT_MAX = 10.0 * FIRE_DT     # the longest step it grows to
REWEIGH = 20        # steps after which the inertia is weighed again
ESCAPE_EVERY = 64   # steps between checks that no ball has left the scene (a step moves it reach / 4 at most)
CONVERGED, REBUILD, ESCAPED, OUT_OF_STEPS = range(4)  # how a run on one candidate list ends (as scarab/_fire.c)


@dataclasses.dataclass
class Motion:
    """FIRE's state, carried across candidate lists."""

    velocity: np.ndarray     # (3, n), m per unit of fictitious time
    touching: np.ndarray     # per candidate contact: overlapping when the inertia was weighed
    dt: float = FIRE_DT
    mixing: float = FIRE_MIXING
    inertia: float = math.nan  # N/m per (unit of fictitious time)^2
    calm: int = 0            # steps since the power last turned negative
    age: int = REWEIGH       # steps since the inertia was weighed (REWEIGH: due, as on a new list)
    step: int = 0            # steps done


def minimise(statics, x, start, size, max_steps, target, compiled=None):
    """FIRE steps from positions x ((3, n), m) until the largest net force on a ball is at most
    `target` (N), max_steps steps are done, or a ball is farther than `size` (m) from `start`.
    Returns (positions, steps done, the mask of balls that escaped or None). `compiled`: run
    the compiled steps (default: where built and the statics are springs only)."""
    if compiled is None:
        compiled = LIBRARY is not None and getattr(statics, "springs_only", False)
    elif compiled and LIBRARY is None:
        raise RuntimeError("scarab.fire: the compiled kernel is not built (pip install -e . builds it)")
    run = compiled_steps if compiled else numpy_steps
    x = np.array(x, dtype=float, order="C")
    motion = Motion(velocity=np.zeros_like(x), touching=np.zeros(0, dtype=np.uint8))
    outcome = REBUILD
    while outcome == REBUILD:
        contacts = statics.candidates(x)
        motion.touching, motion.age = np.zeros(len(contacts.keys), dtype=np.uint8), REWEIGH  # weighed anew
        outcome = run(statics, contacts, x, x.copy(), start, size, target, max_steps, motion)
    escaped = magnitudes(x - start) > size if outcome == ESCAPED else None
    return x, motion.step, escaped


def numpy_steps(statics, contacts, x, built, start, size, target, max_steps, motion):
    """FIRE steps on one candidate list, moving x in place; returns how they ended."""
    while motion.step < max_steps:
        if float(magnitudes(x - built).max()) > 0.5 * statics.reach:
            return REBUILD
        state, force = statics.forces(x, contacts)
        if float(magnitudes(force).max()) <= target:
            return CONVERGED
        now = state.overlap > 0.0
        if motion.age >= REWEIGH or not np.array_equal(now, motion.touching):
            motion.inertia = 2.0 * float(statics.damping_metric(contacts, state).max())
            motion.touching, motion.age = now, 0
        motion.age += 1
        velocity = motion.velocity
        if float(np.vdot(force, velocity)) > 0.0:
            speed, pull = float(np.linalg.norm(velocity)), float(np.linalg.norm(force))
            velocity[:] = (1.0 - motion.mixing) * velocity + motion.mixing * speed * force / pull
            motion.calm += 1
            if motion.calm > 5:
                motion.dt, motion.mixing = min(1.1 * motion.dt, FIRE_DT_MAX), 0.99 * motion.mixing
        else:
            velocity[:] = 0.0
            motion.dt, motion.mixing, motion.calm = 0.5 * motion.dt, FIRE_MIXING, 0
        velocity += force / motion.inertia * motion.dt
        move = velocity * motion.dt
        x += move * np.minimum(1.0, 0.25 * statics.reach / np.maximum(magnitudes(move), 1e-300))
        motion.step += 1
        if (motion.step - 1) % ESCAPE_EVERY == 0 and bool(np.any(magnitudes(x - start) > size)):
            return ESCAPED
    return OUT_OF_STEPS


class FireRecord(ctypes.Structure):
    """The C struct Fire of scarab/_fire.c, field by field."""

    _fields_ = ([(name, ctypes.c_int64) for name in ("n", "m_pairs", "m_walls", "max_steps")]
                + [(name, ctypes.c_void_p) for name in ("pi", "pj", "wb", "radius_sum", "wall_reach", "wn",
                                                         "stiffness", "external", "built", "start")]
                + [(name, ctypes.c_double) for name in ("reach", "size", "target", "metric_floor", "dt_max",
                                                         "mixing_start")]
                + [(name, ctypes.c_int64) for name in ("reweigh", "escape_every")]
                + [(name, ctypes.c_void_p) for name in ("x", "velocity", "force", "metric", "touching")]
                + [(name, ctypes.c_double) for name in ("dt", "mixing", "inertia")]
                + [(name, ctypes.c_int64) for name in ("calm", "age", "step")])


if LIBRARY is not None:
    check_layout(FireRecord, struct_layout(LIBRARY.scarab_fire_layout), "Fire of scarab/_fire.c")

_STATE = ("dt", "mixing", "inertia", "calm", "age", "step")


def compiled_steps(statics, contacts, x, built, start, size, target, max_steps, motion):
    """numpy_steps' steps in one call of scarab/_fire.c, on a Statics (`springs_only`); x and
    motion.velocity are C-contiguous float64 (3, n), motion.touching uint8 per candidate
    (as `minimise` makes them): the kernel writes through them."""
    arrays = {  # kept referenced while the kernel reads them
        "pi": np.ascontiguousarray(contacts.i, dtype=np.int64),
        "pj": np.ascontiguousarray(contacts.j, dtype=np.int64),
        "wb": np.ascontiguousarray(contacts.wall_ball, dtype=np.int64),
        "radius_sum": np.ascontiguousarray(contacts.radius_sum, dtype=float),
        "wall_reach": np.ascontiguousarray(contacts.wall_radius + contacts.wall_offset, dtype=float),
        "wn": np.ascontiguousarray(contacts.wall_normal, dtype=float),
        "stiffness": np.ascontiguousarray(contacts.stiffness, dtype=float),
        "external": np.ascontiguousarray(statics.external, dtype=float),
        "built": built, "start": np.ascontiguousarray(start, dtype=float),
        "x": x, "velocity": motion.velocity, "force": np.empty_like(x), "metric": np.empty_like(x),
        "touching": motion.touching,
    }
    record = FireRecord(
        n=x.shape[1], m_pairs=contacts.n_pairs, m_walls=len(contacts.wall_ball), max_steps=max_steps,
        reach=statics.reach, size=size, target=target, metric_floor=statics.metric_floor,
        dt_max=FIRE_DT_MAX, mixing_start=FIRE_MIXING, reweigh=REWEIGH, escape_every=ESCAPE_EVERY,
        **{name: array.ctypes.data for name, array in arrays.items()},
        **{name: getattr(motion, name) for name in _STATE})
    outcome = LIBRARY.scarab_fire(ctypes.byref(record))
    for name in _STATE:
        setattr(motion, name, type(getattr(motion, name))(getattr(record, name)))
    return outcome
