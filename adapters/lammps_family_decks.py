"""What the LIGGGHTS and LAMMPS decks share (scarab.adapters.lammps_family): the values both
templates are rendered from, which each adapter completes with its own, and the rendering
and writing of the deck and its read_data file (data.lmp, lammps_data.j2)."""

import math
import re
from pathlib import Path

import numpy as np

from .context import exact_argument
from .templating import environment

AXES = "xyz"


def density_for_mass(m, r):
    """The density for which read_data (LIGGGHTS' and LAMMPS' alike: rmass = 4 pi/3 rad^3 rho,
    rad = diameter/2) gives exactly m, or None."""
    rad = 0.5 * (2.0 * r)
    return exact_argument(lambda rho: 4.0 * math.pi / 3.0 * rad * rad * rad * rho, m, m / (4.0 / 3.0 * math.pi * r ** 3))


def scene_bounds(balls, walls):
    """(low, high) corners (m) of the box around the balls and the walls' points (a moving
    wall's along its path)."""
    low = np.array([min(b[c] - b["r"] for b in balls) for c in AXES])
    high = np.array([max(b[c] + b["r"] for b in balls) for c in AXES])
    for w in walls:
        for point in [w["point"], *w.get("path", [])]:
            low, high = np.minimum(low, point), np.maximum(high, point)
    return low, high


def plane_foot(wall, x):
    """The point (m) of the wall's plane nearest to x."""
    normal = np.asarray(wall["normal"])
    return x - float(np.dot(x - np.asarray(wall["point"]), normal)) * normal


def simulation_box(balls, walls, mesh_walls):
    """(low, high) corners (m) of the simulation box: the scene's bounds, and the feet on
    the mesh walls' planes of the scene's centre (their triangles' centres: LIGGGHTS deletes
    a mesh element whose centre is outside the box), with a margin of half the largest extent
    plus four of the largest radii on every side."""
    low, high = scene_bounds(balls, walls)
    centre = 0.5 * (low + high)
    for w in mesh_walls:
        foot = plane_foot(w, centre)
        low, high = np.minimum(low, foot), np.maximum(high, foot)
    margin = 0.5 * float((high - low).max()) + 4.0 * max(b["r"] for b in balls)
    return low - margin, high + margin


def gravity_values(g):
    """Gravity (m/s^2, by component) as `fix gravity` takes it: magnitude, unit direction
    (zero without gravity), and (axis letter, component) of its non-zero components."""
    gnorm = math.sqrt(sum(c * c for c in g))
    return dict(gnorm=gnorm, gdir=[c / gnorm if gnorm > 0 else 0.0 for c in g],
                gterms=[(AXES[c], g[c]) for c in range(3) if g[c] != 0.0])


def load_values(loads):
    """The case's loads as the decks apply them: its load classes (adapters.context: per ramp
    time, each loaded ball's total force), each with (axis letter, column 1..3) of the
    components some ball's total has non-zero. One per-atom property and one `fix addforce`
    a class (on `all`), however many loads and balls: no atom group a load."""
    return [dict(load_class, terms=[(AXES[c], c + 1) for c in range(3)
                                    if any(ball["force"][c] != 0.0 for ball in load_class["balls"])])
            for load_class in loads]


def reset_values(schedule):
    """The relaxation resets of `schedule`: step n_r and nrep, the number of whole steps of
    its averaging window (`fix ave/atom 1 nrep n_r` averages steps n_r - nrep + 1 .. n_r)."""
    return [dict(step=step, nrep=step - first + 1) for first, step in schedule.windows()]


def data_ball_values(balls):
    """Each ball as data.lmp gives it: diameter and the density that gives its mass exactly,
    or, where no double density does, the nearest one and `set_mass` (the deck then sets
    the mass outright)."""
    out = []
    for b in balls:
        density = density_for_mass(b["m"], b["r"])
        out.append(dict(b, diameter=2.0 * b["r"], set_mass=density is None,
                        density=b["m"] / (4.0 / 3.0 * math.pi * b["r"] ** 3) if density is None else density))
    return out


def deck_runs(schedule, checks):
    """The deck's runs, each from the previous stop to the next step where the deck stops: an
    equilibrium check of `checks` (a set of steps), a relaxation reset of `schedule` or its
    end. Dicts of kind "run" with start, stop, gap = stop - start (steps), check (whether the
    stop is in `checks`) and reset (the reset's number from 1, 0 for none)."""
    number = {step: j for j, step in enumerate(schedule.resets, 1)}
    stops = sorted(checks | set(number) | {schedule.end})
    return [dict(kind="run", start=start, stop=stop, gap=stop - start, check=stop in checks, reset=number.get(stop, 0))
            for start, stop in zip([0] + stops[:-1], stops)]


def _ramp(x, start):
    """The formula of max(x - start, 0) (x: a formula; start: a float, s)."""
    return f"(({x}-{float(start)!r})*(({x}-{float(start)!r})>0.0))" if start else f"({x})"


def motion_formulas(motion, normal, dt):
    """A moving wall's equal-style formulas of `time` (t_n, s, at step n), for both decks: its
    mean velocity over the step (t_n - dt, t_n] (x, y, z, and along its `normal`; m/s), which
    LIGGGHTS' fix move/mesh linear/variable moves it by, so that at t_n it is where the native
    solver puts it (the exact integral of the piecewise-linear velocity); the same over the
    next step (`next`, x, y, z); its displacement since t = 0 (`displacement`, x, y, z, m:
    LAMMPS' region move, whose velocity is the displacement's difference over the step) and
    along the normal (`shift`, m). The velocity is v_0 plus a ramp max(t - t_k, 0) per knot
    times the change of slope there, so its step mean and integral are sums of those ramps'
    (written from validated floats alone)."""
    times, velocities = motion.times, motion.velocities
    slopes = np.vstack([np.diff(velocities, axis=0) / np.diff(times)[:, None], np.zeros((1, 3))])
    kinks = np.diff(slopes, axis=0, prepend=np.zeros((1, 3)))  # change of slope at each knot, m/s^2
    normal = np.asarray(normal)

    def mean(start, changes, end="time"):
        terms = [f"{float(start)!r}"]
        for t_k, change in zip(times, changes):
            if change != 0.0:
                now, before = _ramp(end, t_k), _ramp(f"{end}-{float(dt)!r}", t_k)
                terms.append(f"({float(change)!r})*({now}+{before})*({now}-{before})/{2.0 * float(dt)!r}")
        return "+".join(terms)

    def travelled(start, changes):
        return "+".join([f"({float(start)!r})*time"] + [f"({0.5 * float(c)!r})*{_ramp('time', t_k)}*{_ramp('time', t_k)}"
                                                         for t_k, c in zip(times, changes) if c != 0.0])

    along = [float(v @ normal) for v in velocities[:1]] + [float(k @ normal) for k in kinks]
    return dict(velocity=[mean(velocities[0, c], kinks[:, c]) for c in range(3)],
                next=[mean(velocities[0, c], kinks[:, c], f"(time+{float(dt)!r})") for c in range(3)],
                normal_velocity=mean(along[0], along[1:]), shift=travelled(along[0], along[1:]),
                displacement=[travelled(velocities[0, c], kinks[:, c]) for c in range(3)])


def common_wall_values(case_walls):
    """Each wall as both decks take it, numbered k = 1.. with fix id wk: its name, point and
    normal, `letter`, the axis letter of a wall normal to an axis (None for the others),
    offset = point . normal, and `terms`, (axis letter, column 1-3, normal component) of the
    normal's non-zero components."""
    return [dict(k=k, id=f"w{k}", name=w["name"], point=w["point"], normal=w["normal"],
                 letter=None if w["axis"] is None else AXES[w["axis"]], offset=float(np.dot(w["point"], w["normal"])),
                 terms=[(AXES[c], c + 1, w["normal"][c]) for c in range(3) if w["normal"][c] != 0.0])
            for k, w in enumerate(case_walls, 1)]


def contact_dump_values(ledger, energy_every, per_step, sampled, full):
    """The ball-ball contact dumps' columns and formats, each given as (columns, format): the
    periodic dump holds `per_step` every step with the ledger, `sampled` every energy_every
    steps without it; the final and post-reset dumps hold `full`."""
    columns, line_format = per_step if ledger else sampled
    return dict(loc_every=1 if ledger else energy_every, loc_dump_columns=columns, loc_dump_format=line_format,
                loc_columns=full[0], locfmt_full=full[1])


def common_deck_values(values, schedule, box, ledger, bare_steps):
    """The derived values both decks take, from the case context `values` and its
    scarab.schedule `schedule`: the run's steps, relaxation resets, gravity, loads, the balls
    as data.lmp gives them, the simulation `box` (low, high corners, m) as xlo .. zhi, the
    neighbour skin (a quarter of the smallest radius), whether shear springs turn the balls
    (`rotation`) and rolling resistance acts (`rolling`), `ledger` (the per-step contact dump,
    see contact_dump_values) and `bare`: whether the deck is the bare one of `bare_steps`
    steps (None: the harness's deck)."""
    balls = values["balls"]
    laws = [values[law] for law in ("ball_ball", "ball_wall")]
    low, high = box
    return dict(
        n_end=schedule.end, n_ramp=schedule.ramps_end, resets=reset_values(schedule),
        **gravity_values(values["gravity"]["g"]), half_dt=0.5 * values["dt"], loads=load_values(values["loads"]),
        skin=0.25 * min(b["r"] for b in balls), balls=data_ball_values(balls),
        box={f"{c}{end}": float(corner[i]) for end, corner in (("lo", low), ("hi", high)) for i, c in enumerate(AXES)},
        rotation=any(law["shear"] for law in laws), rolling=any(law["mur"] > 0.0 for law in laws),
        mindlin=values["mindlin"],
        bare=bare_steps is not None, bare_steps=bare_steps, ledger=ledger, bb_dump=len(balls) > 1,
    )


def render_inputs(template, values, derived, **data):
    """(deck text, data file text): the deck `template` rendered with `values`, runs of blank
    lines made one, and lammps_data.j2 with the case's name, the balls and box of
    values[derived] and `data` (code, module, atom style, atom types)."""
    env = environment()
    deck = re.sub(r"\n{3,}", "\n\n", env.get_template(template).render(**values))
    return deck, env.get_template("lammps_data.j2").render(
        name=values["name"], balls=values[derived]["balls"], box=values[derived]["box"], **data)


def write_deck(folder, deck, data):
    """Write the `deck` text (file deck) and its read_data file's `data` (data.lmp) into folder."""
    (Path(folder) / "deck").write_text(deck)
    (Path(folder) / "data.lmp").write_text(data)
