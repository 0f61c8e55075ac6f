"""ParaView (VTK) files of a state: the balls as points, the contacts as lines.

- balls: one point per ball at its centre (m) with point data `id`, `radius` (m),
  `velocity` (m/s, whole step; not for a static equilibrium) and, where balls rotate,
  `spin` (rad/s, whole step);
- contacts: one line per contact in touch, from ball a's centre to ball b's centre or, for
  a wall, to the contact point r_a + (R_a - overlap/2) n (m, paper eq. 6), with cell data
  `a` (ball id), `fn` (N), `overlap` (m) and, where there are shear springs, `ft` (N, the
  magnitude of the shear force).

A time series (`Frames`) puts each frame's two files into RUN/vtk/ (balls_<step>.vtu,
contacts_<step>.vtu) and lists them with their times in RUN/balls.pvd and RUN/contacts.pvd,
which ParaView opens; the .pvd files are rewritten at every frame, so a run that stops
keeps a series of what it wrote. Files are meshio's binary VTU, uncompressed: float64 and
int64 arrays round-trip exactly. Every file is written atomically (scarab.runfolder).
"""

from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from .results import contact_points
from .runfolder import atomic_path, open_atomic

KINDS = ("balls", "contacts")


def _rows(ids, wanted):
    """Rows of `ids` that hold the ball ids `wanted`."""
    order = np.argsort(ids, kind="stable")
    return order[np.searchsorted(ids, np.asarray(wanted, dtype=np.int64), sorter=order)]


def _write(path, mesh):
    with atomic_path(path) as temporary:
        meshio.write(temporary, mesh, file_format="vtu", binary=True, compression=None)


def write_balls(path, ids, positions, radii, velocities=None, spins=None):
    """A VTU file of the balls at `positions` ((n, 3), m) with their ids, radii (m) and,
    where given, velocities (m/s) and spins (rad/s), (n, 3) each."""
    data = {"id": np.asarray(ids, dtype=np.int64), "radius": np.ascontiguousarray(radii, dtype=float)}
    for name, values in (("velocity", velocities), ("spin", spins)):
        if values is not None:
            data[name] = np.ascontiguousarray(values, dtype=float)
    vertices = np.arange(len(data["id"])).reshape(-1, 1)
    _write(path, meshio.Mesh(np.ascontiguousarray(positions, dtype=float), [("vertex", vertices)], point_data=data))


def write_contacts(path, ids, positions, radii, contacts, wall_names):
    """A VTU file of `contacts` (scarab.results.Contacts) as lines between the balls at
    `positions` ((n, 3), m, radii (m), rows as `ids`), or from a ball to its wall contact point."""
    c = contacts
    a = _rows(ids, c.a)
    wall = np.isin(c.b, list(wall_names))
    ends = np.empty((len(c.fn), 3))
    ends[~wall] = positions[_rows(ids, c.b[~wall].astype(np.int64))]
    ends[wall] = contact_points(positions[a[wall]], radii[a[wall]], c.overlap[wall], c.normal[wall])
    m = len(c.fn)
    data = {"a": np.asarray(c.a, dtype=np.int64), "fn": np.asarray(c.fn, dtype=float),
            "overlap": np.asarray(c.overlap, dtype=float)}
    if c.shear is not None:
        data["ft"] = np.linalg.norm(c.shear, axis=1)
    lines = np.column_stack([np.arange(m), m + np.arange(m)])
    points = np.concatenate([positions[a], ends])
    _write(path, meshio.Mesh(points, [("line", lines)], cell_data={k: [v] for k, v in data.items()}))


def write_state(paths, ids, positions, radii, velocities, spins, contacts, wall_names):
    """The balls' and the contacts' VTU files of one state, at `paths` (a pair)."""
    balls, lines = (Path(p) for p in paths)
    balls.parent.mkdir(parents=True, exist_ok=True)
    write_balls(balls, ids, positions, radii, velocities, spins)
    write_contacts(lines, ids, positions, radii, contacts, wall_names)


def _state_of(case, result):
    """The arguments of `write_state` after the paths for a RunResult of `case`, any code's."""
    return (result.ids, result.positions, case.radii[case.index_of(result.ids)], result.velocities, result.spins,
            result.contacts, case.wall_names())


def write_result_state(paths, case, result):
    """The two VTU files (`write_state`) of a RunResult of `case`, any code's."""
    write_state(paths, *_state_of(case, result))


def write_series(path, frames):
    """A ParaView collection (.pvd) at `path` of `frames`: (time in s, file relative to it)."""
    lines = [f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(name)}/>' for t, name in frames]
    with open_atomic(path) as out:
        out.write('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                  "  <Collection>\n" + "".join(line + "\n" for line in lines) + "  </Collection>\n</VTKFile>\n")


class Frames:
    """The ParaView time series of a run into run folder `folder`: a frame every `every`
    steps (and the last), its files named by the step (at least 6 digits, zero padded)."""

    def __init__(self, folder, every, n_steps):
        self.folder, self.every = Path(folder), int(every)
        self.width = max(6, len(str(int(n_steps))))
        self.written = []  # (t, step label) of each frame

    def write(self, step, t, ids, positions, radii, velocities, spins, contacts, wall_names):
        """Frame `step` at time t (s): its two VTU files; the two .pvd files are brought up to
        date at the 1st, 2nd, 4th, 8th ... frame (a run killed outright keeps a series of at
        least half its frames, and rewriting them costs no more than twice the frames) and
        by `close`."""
        label = f"{int(step):0{self.width}d}"
        write_state([self.folder / "vtk" / f"{kind}_{label}.vtu" for kind in KINDS], ids, positions, radii,
                    velocities, spins, contacts, wall_names)
        self.written.append((float(t), label))
        count = len(self.written)
        if count & (count - 1) == 0:
            self.close()

    def close(self):
        """Write the two .pvd files of every frame written."""
        for kind in KINDS:
            write_series(self.folder / f"{kind}.pvd", [(t, f"vtk/{kind}_{name}.vtu") for t, name in self.written])

    def write_result(self, case, result):
        """A frame of a RunResult of `case` (any code's) at its last step."""
        self.write(result.info["steps"], result.info["simulated_time"], *_state_of(case, result))


def frame_every(case):
    """Steps between a run's frames: the case's [output] vtk_every, else a hundredth of its
    steps (at least 1)."""
    return case.vtk_every if case.vtk_every is not None else max(1, case.n_steps // 100)
