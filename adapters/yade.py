"""YADE adapter: a case as a YADE script (`yade -n -x`), run, and read back.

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
evaluates each step. The script writes every output back in the case's
coordinates. Ip2 combines the two materials of a contact in series, k = k1 k2 / (k1
+ k2) for kn, cn and ks alike (measured, also for ball-wall contacts), so the ball
material gets twice the per-contact values and the wall material the series
partner of the ball-wall values; each contact type gets its friction angle from a
MatchMaker. On balls rolling or sliding on planes YADE then agrees with the
native solver to round-off; in a packing YADE's ScGeom::rotate also twists the
shear force about the normal with the balls' mean spin, which the native solver
does not (a stated, looser tolerance in such cases). The template
(`templates/yade_script.py.j2`) documents the time semantics, what differs and
why, and the ledger; it also renders the bare script (`render_bare_script`), the
same scene without the harness's bookkeeping, which benchmarks time as the
program's own cost.
"""

import dataclasses
import functools
import math
import re
from pathlib import Path

import numpy as np

from scarab.case import Wall
from scarab.errors import NotSupportedError, RunError
from scarab.results import read_result
from scarab.transform import moved

from .base import CODES, PeerAdapter, Profile, execute
from .context import case_context, exact_argument, plane_triangle
from .templating import environment

PRECISIONS = dict(zip(CODES["yade"].precisions, ("yade", "yade-longdouble", "yade-float128")))  # -> executable
OUTPUTS = ("positions.csv", "contacts.csv", "energy.csv", "trace.csv")
# |cos| of the angle between two wall normals up to which they count as perpendicular, and
# 1 - |cos| up to which parallel: a few ulps, so a frame never tilts a wall measurably
ORTHOGONALITY = 1e-13
RESULT_LINE = re.compile(
    r"^YADE_RESULT stop=(\w+) n=(\d+) t=(\S+) ratio=(\S+) loop_s=([\d.]+) script_s=([\d.]+)"
)
BARE_LINE = re.compile(r"^YADE_BARE n=(\d+) loop_s=([\d.]+) script_s=([\d.]+)", re.MULTILINE)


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
        walls.append(Wall(wall.name, wall.point, normal))
    return dataclasses.replace(turned, walls=tuple(walls))


def template_values(case):
    """The template's variables: the case context in the scene's frame (see `scene_frame`;
    `frame` turns its vectors back into the case's coordinates, None: the case's own), YADE's
    material values, and a facet for each wall that is not normal to an axis there (with
    shear springs: for every wall, see the module docstring)."""
    rotation = scene_frame(case)
    if rotation is not None:
        case = in_frame(case, rotation)
    values = case_context(case)
    values["frame"] = None if rotation is None else rotation.T.tolist()
    bb, bw = values["ball_ball"], values["ball_wall"]
    values["shear"] = shear = bb["kt"] > 0.0 or bw["kt"] > 0.0
    low = (case.positions - case.radii[:, None]).min(axis=0)
    high = (case.positions + case.radii[:, None]).max(axis=0)
    values["facet_inradius"] = inradius = 100.0 * float(np.linalg.norm(high - low))
    for w in values["walls"]:
        w["facet"] = shear or w["axis"] is None
    values["facets"] = [
        {"name": w["name"], "vertices": plane_triangle(w["point"], w["normal"], 0.5 * (low + high), inradius)}
        for w in values["walls"] if w["facet"]
    ]
    kb, cb, sb = 2.0 * bb["kn"], 2.0 * bb["cn"], 2.0 * bb["kt"]
    values["mat_ball"] = {"kn": kb, "cn": cb, "ks": sb}
    values["mat_wall"] = {"kn": series_partner(bw["kn"], kb, "kn"), "cn": series_partner(bw["cn"], cb, "cn"),
                          "ks": series_partner(bw["kt"], sb, "ks")}
    values["friction_angle"] = {"ball_ball": friction_angle(bb["mu"]), "ball_wall": friction_angle(bw["mu"])}
    return values


@functools.lru_cache(maxsize=1)
def script_template():
    """The compiled script template (compiling takes longer than rendering: keep it)."""
    return environment().get_template("yade_script.py.j2")


def render_script(case):
    """The YADE script text for `case`: the scene, the harness's bookkeeping and its outputs."""
    return script_template().render(bare=False, **template_values(case))


def render_bare_script(case, n_steps):
    """The scene of `render_script(case)` as a YADE user would run it for `n_steps` steps of
    the case's dt (s): the same bodies, materials, walls, ramps and relaxation resets, none
    of the harness's bookkeeping. It writes only the final positions (positions.csv, m) and
    a line `YADE_BARE n=... loop_s=... script_s=...`. The anchor of the benchmarks. As a user
    would, it gives YADE the initial velocities and spins as its half-step ones and keeps the
    shear increment Law2 adds at iteration 0 (the harness corrects both): where the initial
    forces are not zero its path is offset from the harness's (free fall: by g dt/2 per
    second); from rest under zero load, as in the paper case, it is the same to round-off."""
    values = template_values(case)
    values["n_steps"] = int(n_steps)
    return script_template().render(bare=True, **values)


def run_bare_script(case, folder, n_steps, timeout=3600.0):
    """Write the bare script (`render_bare_script`) into `folder` and run it as the adapter
    runs YADE (`yade -j1 -n -x bare.py`); returns (wall-clock s of the yade process, s of its
    O.run loop). The final positions are in folder/positions.csv."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "bare.py").write_text(render_bare_script(case, n_steps))
    wall = execute([Profile("yade").path(), "-j1", "-n", "-x", "bare.py"], folder, timeout, label="YADE (bare script)")
    match = BARE_LINE.search((folder / "stdout.log").read_text(errors="replace"))
    if match is None or int(match.group(1)) != n_steps:
        raise RunError(f"the bare YADE script did not finish its {n_steps} steps; see {folder / 'stdout.log'}")
    return wall, float(match.group(2))


class YadeAdapter(PeerAdapter):
    """Runs a case in YADE 2023.02a (Debian), double or higher precision."""

    name = "yade"
    label = "YADE"

    def check_supported(self, case):
        if case.bonds is not None:
            raise NotSupportedError("not supported by YADE: bonds are not exported to YADE yet")
        for kind, law in (("ball-ball", case.ball_ball), ("ball-wall", case.ball_wall)):
            if law.shear_stiffness > 0.0 and law.static_limit != law.friction:
                raise NotSupportedError(
                    f"not supported by YADE: {kind} static_friction {law.static_limit!r} different from friction "
                    f"{law.friction!r} (Law2_ScGeom_ViscElPhys_Basic has one friction angle)"
                )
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
        damped = case.ball_ball.normal_damping > 0.0 or case.ball_wall.normal_damping > 0.0
        if case.damping_may_pull and damped:
            raise NotSupportedError(
                "not supported by YADE: damping_may_pull = true (Law2_ScGeom_ViscElPhys_Basic always "
                "clamps the normal force at >= 0)"
            )
        template_values(case)  # walls, series combination

    def profile(self, precision):
        if precision not in PRECISIONS:
            raise NotSupportedError(f"YADE precision {precision!r} is not one of {', '.join(PRECISIONS)}")
        return Profile(PRECISIONS[precision], version_args=("--version",))

    def write_input(self, case, folder, ledger):
        """script.py, and the folder yade_output/ where it writes its files at YADE's precision."""
        raw = folder / "yade_output"
        raw.mkdir(exist_ok=True)
        (folder / "script.py").write_text(render_script(case))
        return raw

    def arguments(self, raw, ledger, procs):
        # without the ledger, no per-step contact loop: the work terms are NaN
        return [f"-j{int(procs)}", "-n", "-x", "script.py", str(raw), *([] if ledger else ["--no-energy"])]

    def read_results(self, case, folder, raw):
        stop, steps, t_end, ratio, loop_s = self._summary(folder)
        missing = [name for name in OUTPUTS if not (raw / name).exists()]
        if missing:
            raise RunError(f"YADE exited 0 but did not write {', '.join(missing)} in {raw}; see {folder / 'stdout.log'}")
        result = read_result(raw)
        result.info = {"steps": steps, "simulated_time": t_end, "loop_s": loop_s,
                       "equilibrium_reached": stop == "equilibrium", "unbalanced_ratio": ratio}
        return result

    @staticmethod
    def _summary(folder):
        """(stop reason, steps, end time, unbalanced ratio, loop seconds) from stdout.log."""
        for line in (folder / "stdout.log").read_text(errors="replace").splitlines():
            match = RESULT_LINE.match(line)
            if match:
                ratio = match.group(4)
                return (
                    match.group(1), int(match.group(2)), float(match.group(3)),
                    None if ratio == "None" else float(ratio), float(match.group(5)),
                )
        raise RunError(f"YADE finished without its summary line; see {folder / 'stdout.log'} and {folder / 'stderr.log'}")
