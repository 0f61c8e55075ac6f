"""YADE adapter: a case as the data of a YADE run, run by the driver, and read back.

The program YADE runs is `yade_driver.py` (a plain module of this package, copied into the
run folder as script.py); this adapter writes the case file it reads, case.json: the case's
validated numbers and names and the steps of its schedule (scarab.schedule), no code.

Model in YADE: ViscElMat + Ip2_ViscElMat_ViscElMat_ViscElPhys +
Law2_ScGeom_ViscElPhys_Basic, a linear spring-dashpot clamped at fn >= 0 (so a
case with `damping_may_pull` is refused), with incremental shear springs (ks) and
Coulomb friction where the case has them (cs = 0; one friction coefficient, so a
case with static_friction != friction is refused). Walls normal to an axis are
`utils.wall` planes; any other wall, and with shear springs every wall, is one
fixed facet, an equilateral triangle in its plane far larger than the scene (a
facet contact has the native lever R - overlap/2, a `utils.wall` contact R -
overlap). Walls off the axes but mutually parallel or perpendicular (a rotated box,
a V-groove, an incline) are built in the frame of their normals, where they are
normal to an axis: a tilted facet's bounding box holds every ball, so the collider
keeps every ball-facet pair as a potential interaction that InteractionLoop
evaluates each step. The driver writes every output back in the case's
coordinates. Ip2 combines the two materials of a contact in series, k = k1 k2 / (k1
+ k2) for kn, cn and ks alike (also for ball-wall contacts), so the ball
material gets twice the per-contact values and the wall material the series
partner of the ball-wall values; each contact type gets its friction angle from a
MatchMaker. On balls rolling or sliding on planes YADE then agrees with the
native solver to round-off; in a packing YADE's ScGeom::rotate also twists the
shear force about the normal with the balls' mean spin, which the native solver
does not (a stated, looser tolerance in such cases). Frictionless Hertz contacts
(scarab.hertz) are FrictMat + Ip2_FrictMat_FrictMat_MindlinPhys +
Law2_ScGeom_MindlinPhys_Mindlin with betan = sqrt(5/6) beta(e) (`hertz_betan`: then the
native dashpot) and wall materials that make up for YADE's wall R* (`hertz_materials`); a
Hertz kind beside a linear one in use, Hertz with friction and a pulling Hertz dashpot are
refused (`hertz_refusals`). The driver's docstring
documents the time semantics, what differs and why, and the ledger; its bare mode
(`render_bare_script`) runs the same scene without the harness's bookkeeping, which
benchmarks time as the program's own cost.
"""

import dataclasses
import json
import math
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from scarab import hertz
from scarab.case import Wall
from scarab.columns import ledger_columns
from scarab.energy import ledger_table
from scarab.errors import NotSupportedError, RunError
from scarab.results import WALL_COLUMNS, add_wall_rows, read_result, wall_table
from scarab.schedule import schedule_of
from scarab.transform import moved

from .base import PeerAdapter, Profile, execute
from .registry import YADE
from .context import case_context, exact_argument, plane_triangle
from .yade_driver import CASE_FORMAT

PRECISIONS = dict(zip(YADE.precisions, ("yade", "yade-longdouble", "yade-float128")))  # -> executable
OUTPUTS = ("positions.csv", "contacts.csv", "energy.csv", "trace.csv")
DRIVER = Path(__file__).with_name("yade_driver.py")  # the program YADE runs, copied into each run folder
SCRIPT = "script.py"  # the driver's name in a run folder
CASE_FILE = "case.json"  # the case file it reads there
# |cos| of the angle between two wall normals up to which they count as perpendicular, and
# 1 - |cos| up to which parallel: a few ulps, so a frame never tilts a wall measurably
ORTHOGONALITY = 1e-13
RESULT_LINE = re.compile(
    r"^YADE_RESULT stop=(\w+) n=(\d+) t=(\S+) ratio=(\S+) loop_s=([\d.]+) script_s=([\d.]+)"
)
BARE_LINE = re.compile(r"^YADE_BARE n=(\d+) loop_s=([\d.]+) script_s=([\d.]+)", re.MULTILINE)
# R* that Ip2_FrictMat_FrictMat_MindlinPhys takes for a wall contact, over the ball's R (the native
# R* = R): from ScGeom's refR1 = refR2 = R of a utils.wall plane R/2, from a facet's refR1 = 2 R
# 2 R / 3 (read in YADE 2023.02a)
WALL_RADIUS_SHARE = {"wall": 0.5, "facet": 2.0 / 3.0}


def series_partner(target, own, what):
    """Wall material value m2 with series(own, m2) == target (YADE ignores a 0 value)."""
    if own == 0.0:
        return target
    if target == own / 2.0:
        return own
    if not 0.0 < target < own:
        raise NotSupportedError(
            f"not supported by YADE: ball-wall {what} = {target!r} cannot be made in series with the "
            f"ball material {own!r} (YADE needs 0 < ball-wall value < twice the ball-ball value)"
        )
    return 1.0 / (1.0 / target - 1.0 / own)


def friction_angle(mu):
    """The friction angle (rad) whose tangent, as YADE's Ip2 computes it, is mu exactly."""
    angle = exact_argument(math.tan, mu, math.atan(mu))
    return math.atan(mu) if angle is None else angle


def wall_axes(walls):
    """Right-handed orthonormal axes (rows, in the case's coordinates) that every wall is
    normal to, or None if two wall normals are neither parallel nor perpendicular."""
    axes = []
    for wall in walls:
        normal = np.asarray(wall.normal, dtype=float)
        cosines = [abs(float(normal @ axis)) for axis in axes]
        if any(1.0 - c <= ORTHOGONALITY for c in cosines):
            continue
        if any(c > ORTHOGONALITY for c in cosines):
            return None
        axes.append(normal)
    if len(axes) < 2:  # any axis perpendicular to the one normal
        axes.append(np.eye(3)[int(np.argmin(np.abs(axes[0])))])
    first = axes[0]
    second = axes[1] - (axes[1] @ first) * first
    second /= np.linalg.norm(second)
    return np.array([first, second, np.cross(first, second)])


def scene_frame(case):
    """The rotation (3 x 3, rows: the frame's axes in the case's coordinates) into a frame in
    which every wall is normal to an axis, for walls that are not all normal to an axis
    already but mutually parallel or perpendicular (a rotated box, a V-groove, an incline);
    else None. In that frame an off-axis wall is a `utils.wall` plane (or a facet flat along
    an axis) instead of a facet whose bounding box holds the whole scene, with which the
    collider keeps every ball as a potential interaction that InteractionLoop evaluates
    each step."""
    if all(wall.axis is not None for wall in case.walls):
        return None
    return wall_axes(case.walls)


def in_frame(case, rotation):
    """`case` turned by `rotation` (`scarab.transform.moved`), each wall normal snapped onto
    the axis it lies within ORTHOGONALITY of."""
    turned = moved(case, rotation, np.zeros(3))
    walls = []
    for wall in turned.walls:
        axis = int(np.argmax(np.abs(wall.normal)))
        normal = np.zeros(3)
        normal[axis] = math.copysign(1.0, wall.normal[axis])
        walls.append(Wall(wall.name, wall.point, normal, wall.motion))
    return dataclasses.replace(turned, walls=tuple(walls))


def case_data(case, bare_steps=None):
    """The case file the driver reads (adapters/yade_driver.py): the case's validated numbers
    and names in the scene's frame (see `scene_frame`; `frame` turns its vectors back into
    the case's coordinates, None: the case's own), YADE's material values, a facet for each
    wall that is not normal to an axis there (with shear springs: for every wall, see the
    module docstring), the steps of its schedule (scarab.schedule) and the ledger's measured
    columns. With `bare_steps` the bare run of that many steps (`render_bare_script`)."""
    steps = schedule_data(case)  # of the case itself: turning it changes no time
    rotation = scene_frame(case)
    if rotation is not None:
        case = in_frame(case, rotation)
    values = case_context(case)
    bb, bw = values["ball_ball"], values["ball_wall"]
    shear = bb["kt"] > 0.0 or bw["kt"] > 0.0
    facets = [w for w in values["walls"] if shear or w["axis"] is None]
    contact_hertz = {} if not case.hertz else {"hertz": {
        "materials": hertz_materials(case), "elastic_share": hertz.ELASTIC_SHARE,
        "kh": {kind: values[kind].get("kh", 0.0) for kind in ("ball_ball", "ball_wall")},
        "betan": {kind: hertz_betan(values[kind]) for kind in ("ball_ball", "ball_wall")}}}
    return {
        "format": CASE_FORMAT,
        "name": values["name"],
        "mode": "harness" if bare_steps is None else "bare",
        **({} if bare_steps is None else {"bare_steps": int(bare_steps)}),
        "dt": values["dt"],
        "steps": steps,
        "frame": None if rotation is None else rotation.T.tolist(),
        "balls": [{"id": b["id"], "position": [b["x"], b["y"], b["z"]], "radius": b["r"], "mass": b["m"],
                   "inertia": b["inertia"], "velocity": [b["vx"], b["vy"], b["vz"]],
                   "spin": [b["wx"], b["wy"], b["wz"]]} for b in values["balls"]],
        "planes": [{"name": w["name"], "axis": w["axis"], "sense": w["sense"], "position": w["position"],
                    "motion": motion_data(w["motion"])} for w in values["walls"] if w not in facets],
        "facets": [{"name": w["name"], "vertices": v, "motion": motion_data(w["motion"])}
                   for w, v in zip(facets, facet_triangles(case, facets))],
        "materials": materials(bb, bw),
        "friction_angle": {"ball_ball": friction_angle(bb["mu"]), "ball_wall": friction_angle(bw["mu"])},
        "contact_laws": {kind: {"kn": law["kn"], "cn": law["cn"], "ks": law["kt"], "mu": law["mu"]}
                         for kind, law in (("ball_ball", bb), ("ball_wall", bw))},
        "shear": shear,
        "gravity": {"vector": values["gravity"]["g"], "ramp_time": values["gravity"]["ramp_time"]},
        "loads": values["loads"],
        "equilibrium_tolerance": None if values["equilibrium"] is None else values["equilibrium"]["tolerance"],
        "trace": values["trace"],
        "energy_every": values["energy_every"],
        "ledger_columns": measured_columns(shear, bool(case.moving_walls)),
        **contact_hertz,
    }


def motion_data(motion):
    """A wall's motion as the driver reads it: its knots' times (s) and velocities (m/s, in the
    scene's frame); None for a fixed wall."""
    if motion is None:
        return None
    return {"times": [float(t) for t in motion.times], "velocities": [[float(c) for c in v] for v in motion.velocities]}


def schedule_data(case):
    """The whole steps of `case`'s run, computed once by scarab.schedule.schedule_of: the last
    step, the first at full load, the relaxation's averaging windows (first, reset) and the
    equilibrium checks (the first one and their interval; None without an equilibrium stop)."""
    schedule = schedule_of(case)
    checks = schedule.checks()
    return {"end": schedule.end, "ramps_end": schedule.ramps_end, "windows": schedule.windows(),
            "checks": {"first": checks.start, "every": checks.step} if len(checks) else None}


def materials(ball_ball, ball_wall):
    """kn (N/m), cn (N s/m) and ks (N/m) of the ball and wall materials: Ip2 combines the two
    materials of a contact in series, so the balls get twice the ball-ball values and the
    walls the series partners of the ball-wall values."""
    kb, cb, sb = 2.0 * ball_ball["kn"], 2.0 * ball_ball["cn"], 2.0 * ball_ball["kt"]
    return {"ball": {"kn": kb, "cn": cb, "ks": sb},
            "wall": {"kn": series_partner(ball_wall["kn"], kb, "kn"), "cn": series_partner(ball_wall["cn"], cb, "cn"),
                     "ks": series_partner(ball_wall["kt"], sb, "ks")}}


def hertz_betan(law):
    """MindlinPhys' betan (-) that makes Law2_ScGeom_MindlinPhys_Mindlin's dashpot, 2 betan
    sqrt(m* kn) with kn = 3/2 kno sqrt(delta) = S_n, the native one (scarab.hertz.dashpot_ratio:
    sqrt(5/6) beta(e) for LIGGGHTS' dashpot, Thornton et al.'s fit for theirs, which is what
    YADE 2023.02a's Ip2 `en` computes); 0 for a linear law (unused). Given as betan, not as
    `en`, so that both dashpots are the native arithmetic to the bit."""
    return law["betan"] if law["hertz"] else 0.0


def hertz_materials(case):
    """FrictMat Young's modulus (Pa) and Poisson's ratio of the balls, the plane walls and the
    facets of a Hertz case, for Ip2_FrictMat_FrictMat_MindlinPhys: it combines two materials
    as the native solver, 1/E* = (1 - nu_1^2)/E_1 + (1 - nu_2^2)/E_2, and sets kno = 4/3 E*
    sqrt(R*) and the dashpot's alpha from the same E* sqrt(R*), but takes a wall contact's R*
    as WALL_RADIUS_SHARE s of the ball's R, not R. The balls get the Hertz law's material, each
    wall kind the Poisson's ratio 0 and the modulus E_w with E* sqrt(s) = the native E*_bw
    (1/E_w = sqrt(s) / E*_bw - (1 - nu^2)/E), so that kno and alpha are the native K and D."""
    own = case.ball_ball if case.ball_ball.hertz else case.ball_wall  # the other is then unused
    ball = {"young": float(own.young_modulus), "poisson": float(own.poisson_ratio)}
    out = {"ball": ball}
    for kind, share in WALL_RADIUS_SHARE.items():
        out[kind] = ball
        if case.walls and case.ball_wall.hertz:
            inverse = math.sqrt(share) / hertz.effective_modulus(case.ball_wall) - (1.0 - own.poisson_ratio**2) / own.young_modulus
            if not inverse > 0.0:
                raise NotSupportedError(
                    f"not supported by YADE: a Hertz ball-wall E* of {hertz.effective_modulus(case.ball_wall):.6g} Pa "
                    f"with balls of E = {own.young_modulus!r} Pa, nu = {own.poisson_ratio!r} (in series with the ball "
                    f"material, a {kind}'s material cannot give it at YADE's wall R* = {share:.4g} R)")
            out[kind] = {"young": 1.0 / inverse, "poisson": 0.0}
    return out


def hertz_refusals(case):
    """NotSupportedError for the Hertz cases YADE cannot run as the native solver: a Hertz kind
    with a linear kind in use (a ball has one material, which picks one Ip2 for all its
    contacts), Hertz with friction (Law2_ScGeom_MindlinPhys_Mindlin's tangential law is not
    verified against the native Mindlin law yet) and a pulling Hertz dashpot (the law
    clamps the normal force at >= 0)."""
    used = [(kind, law) for kind, law, meets in (("ball-ball", case.ball_ball, case.n_balls > 1),
                                                 ("ball-wall", case.ball_wall, bool(case.walls))) if meets]
    for kind, law in used:
        if not law.hertz:
            raise NotSupportedError(
                f"not supported by YADE: linear {kind} contacts with Hertz ones (a ball has one material, which "
                f"picks the contact law of all its contacts: ViscElMat or FrictMat with MindlinPhys)")
        if law.friction > 0.0:
            raise NotSupportedError(
                f"not supported by YADE: Hertz {kind} contacts with friction (Law2_ScGeom_MindlinPhys_Mindlin's "
                f"tangential law, Mindlin's, is not verified against the native solver yet)")
    if case.damping_may_pull and any(law.dashpot for _, law in used):
        raise NotSupportedError("not supported by YADE: damping_may_pull = true (Law2_ScGeom_MindlinPhys_Mindlin "
                                "always clamps the normal force at >= 0)")


def facet_triangles(case, walls):
    """The facet of each of `walls` (case_context's wall data, in the scene's frame): an
    equilateral triangle in the wall's plane whose inscribed circle, 100 times the scene's
    size, holds the whole scene, so a ball meets the wall's plane, never the facet's edge."""
    low = (case.positions - case.radii[:, None]).min(axis=0)
    high = (case.positions + case.radii[:, None]).max(axis=0)
    inradius = 100.0 * float(np.linalg.norm(high - low))
    return [plane_triangle(w["point"], w["normal"], 0.5 * (low + high), inradius) for w in walls]


def measured_columns(shear, moving_walls=False):
    """The ledger columns the driver writes: every measured term of a scene with (or without)
    shear springs and rotation, and moving walls; the adapter adds balance_error
    (scarab.energy.with_balance)."""
    return [name for name in ledger_columns(rotation=shear, moving_walls=moving_walls) if name != "balance_error"]


def wall_history(case, path):
    """walls.csv's columns (scarab.results.WALL_COLUMNS) from the driver's wall_forces.csv: each
    wall's force from the balls at the ledger's rows, its place then from the case (as the
    native rows give it); None without walls."""
    if not case.walls:
        return None
    rows = pd.read_csv(path)
    expected = {w.name for w in case.walls}
    if set(rows["wall"]) != expected or len(rows) % len(expected):
        raise RunError(f"{path} does not hold one row per wall ({', '.join(sorted(expected))}) at each time")
    table = {name: [] for name in WALL_COLUMNS}
    for t, group in rows.groupby("t", sort=True):
        force = group.set_index("wall")[["fx", "fy", "fz"]]
        add_wall_rows(table, float(t), case.walls, [force.loc[w.name].to_numpy(dtype=float) for w in case.walls])
    return wall_table(table)


def data_text(data):
    """`data` as JSON text; NotSupportedError for a number that is not finite (JSON has none)."""
    try:
        return json.dumps(data, indent=1, allow_nan=False) + "\n"
    except ValueError as exc:
        raise NotSupportedError(f"case {data['name']!r} holds a number YADE cannot be given: {exc}") from None


def render_script(case):
    """The input of a YADE run of `case`: the text of the case file (JSON) the driver reads."""
    return data_text(case_data(case))


def render_bare_script(case, n_steps):
    """The case file of the bare run of `case`: the scene of `render_script(case)` as a YADE
    user would run it for `n_steps` steps of the case's dt (s), the same bodies, materials,
    walls, ramps and relaxation resets, none of the harness's bookkeeping. The driver then
    writes only the final positions (positions.csv, m) and a line `YADE_BARE n=... loop_s=...
    script_s=...`. The anchor of the benchmarks. As a user would, it gives YADE the initial
    velocities and spins as its half-step ones and keeps the shear increment Law2 adds at
    iteration 0 (the harness corrects both): where the initial forces are not zero its path
    is offset from the harness's (free fall: by g dt/2 per second); from rest under zero
    load, as in the paper case, it is the same to round-off."""
    return data_text(case_data(case, bare_steps=n_steps))


def install_driver(folder):
    """Copy the driver into `folder` as script.py, so that the folder holds everything the run
    ran (the package's copy may change after it; YADE's Python cannot import scarab)."""
    shutil.copyfile(DRIVER, folder / SCRIPT)


def run_bare_script(case, folder, n_steps, timeout=3600.0):
    """Write the driver and the bare run's case file (`render_bare_script`) into `folder` and
    run it as the adapter runs YADE (`yade -j1 -n -x script.py . bare.json`); returns
    (wall-clock s of the yade process, s of its O.run loop). The final positions are in
    folder/positions.csv."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    install_driver(folder)
    (folder / "bare.json").write_text(render_bare_script(case, n_steps))
    wall = execute([Profile("yade").path(), "-j1", "-n", "-x", SCRIPT, ".", "bare.json"], folder, timeout,
                   label="YADE (bare run)")
    match = BARE_LINE.search((folder / "stdout.log").read_text(errors="replace"))
    if match is None or int(match.group(1)) != n_steps:
        raise RunError(f"the bare YADE run did not finish its {n_steps} steps; see {folder / 'stdout.log'}")
    return wall, float(match.group(2))


@dataclass(frozen=True)
class Inputs:
    """What write_input leaves for the later steps: the output folder of the driver (its
    files at YADE's precision) and the ledger's columns in order."""

    output: Path
    columns: tuple


class YadeAdapter(PeerAdapter):
    """Runs a case in YADE 2023.02a (Debian), double or higher precision."""

    name = "yade"
    label = "YADE"
    step_log = ("stdout.log", r"^YADE_STEP (\d+)$")  # the driver's (StepReport)
    exports_hertz = True
    exports_motion = True
    damping_fits = tuple(hertz.DAMPING_FITS)  # MindlinPhys takes any betan (hertz_betan)

    def check_supported(self, case):
        if case.hertz:  # first: a frictional Hertz case is refused for its tangential law, not for a coefficient
            hertz_refusals(case)
        self.refuse_shared_gaps(case, "Law2_ScGeom_ViscElPhys_Basic")
        for kind, law in (("ball-ball", case.ball_ball), ("ball-wall", case.ball_wall)):
            if law.rolling_friction > 0.0:
                raise NotSupportedError(
                    f"not supported by YADE: {kind} rolling_friction (Law2_ScGeom_ViscElPhys_Basic has no "
                    f"rolling resistance; CohFrictMat's elastic-plastic rolling spring is a different model)"
                )
            if law.tangential_damping > 0.0:
                raise NotSupportedError(
                    f"not supported by YADE: {kind} tangential_damping (not exported: ViscElMat's cs is not "
                    f"verified against the native tangential dashpot yet)"
                )
        if case.moving_walls and any(law.shear_spring for law in (case.ball_ball, case.ball_wall)):
            raise NotSupportedError(
                "not supported by YADE: shear springs with moving walls (ScGeom::rotate twists the shear force "
                "about the normal with the balls' spin, which the native law does not: under a moving lid a "
                "frictional packing's paths part, 6.8e-5 m on uniaxial_compression; frictionless moving-wall "
                "cases agree to 6e-12 m)")
        damped = case.ball_ball.normal_damping > 0.0 or case.ball_wall.normal_damping > 0.0
        if case.damping_may_pull and damped:
            raise NotSupportedError(
                "not supported by YADE: damping_may_pull = true (Law2_ScGeom_ViscElPhys_Basic always "
                "clamps the normal force at >= 0)"
            )
        case_data(case)  # walls, series combination

    def profile(self, precision):
        if precision not in PRECISIONS:
            raise NotSupportedError(f"YADE precision {precision!r} is not one of {', '.join(PRECISIONS)}")
        return Profile(PRECISIONS[precision], version_args=("--version",))

    def write_input(self, case, folder, ledger):
        """The driver (script.py), its case file (case.json), and the folder yade_output/ where
        it writes its files at YADE's precision."""
        data = case_data(case)
        raw = folder / "yade_output"
        raw.mkdir(exist_ok=True)
        install_driver(folder)
        (folder / CASE_FILE).write_text(data_text(data))
        return Inputs(raw, tuple(ledger_columns(rotation=data["shear"], moving_walls=bool(case.moving_walls))))

    def arguments(self, inputs, ledger, procs):
        # OUTDIR first: a stand-in yade in the tests takes the fifth argument as its output folder.
        # Without the ledger, no per-step contact loop: the work terms are NaN
        return [f"-j{int(procs)}", "-n", "-x", SCRIPT, str(inputs.output), CASE_FILE,
                *([] if ledger else ["--no-energy"])]

    def read_results(self, case, folder, inputs):
        """The driver's files, the ledger completed from its measured terms by
        scarab.energy.ledger_table, as every peer's."""
        stop, steps, t_end, ratio, loop_s = self._summary(folder)
        missing = [name for name in OUTPUTS if not (inputs.output / name).exists()]
        if missing:
            raise RunError(f"YADE exited 0 but did not write {', '.join(missing)} in {inputs.output}; "
                           f"see {folder / 'stdout.log'}")
        result = read_result(inputs.output)
        result.energy = ledger_table(result.energy, inputs.columns)
        result.walls = wall_history(case, inputs.output / "wall_forces.csv")
        result.info = {"steps": steps, "simulated_time": t_end, "loop_s": loop_s,
                       "equilibrium_reached": stop == "equilibrium", "unbalanced_ratio": ratio}
        return result

    @staticmethod
    def _summary(folder):
        """(stop reason, steps, end time, unbalanced ratio, loop seconds) from stdout.log; the
        ratio is None where the run checked none or found no overlapping contact (inf)."""
        for line in (folder / "stdout.log").read_text(errors="replace").splitlines():
            match = RESULT_LINE.match(line)
            if match:
                ratio = None if match.group(4) == "None" else float(match.group(4))
                return (
                    match.group(1), int(match.group(2)), float(match.group(3)),
                    ratio if ratio is not None and math.isfinite(ratio) else None, float(match.group(5)),
                )
        raise RunError(f"YADE finished without its summary line; see {folder / 'stdout.log'} and {folder / 'stderr.log'}")
