"""The common form of a run's results, shared by every code, and its files.

A run folder holds
- positions.csv  id,x,y,z[,vx,vy,vz[,wx,wy,wz]]   final positions (m), whole-step
                 velocities (m/s) and, where balls rotate, angular velocities (rad/s)
- contacts.csv   a,b,fn,overlap,nx,ny,nz[,px,py,pz][,ft,ftx,fty,ftz]   one row per contact
                 in touch: ball id a, ball id or wall name b, normal force fn (N), overlap
                 (m, > 0 when interpenetrating), unit normal n from a towards b, the contact
                 point p = r_a + (R_a - overlap/2) n (m, paper eq. 6), and where there are
                 shear springs the shear force on a (N)
- energy.csv     t and the ledger terms (J), see `scarab.energy.LEDGER_COLUMNS`
- trace.csv      t,id,x,y,z,vx,vy,vz,fx,fy,fz   traced balls over time
- run.json       code, version, case hash, dt, steps, times, equilibrium reached, ...
Floats are written with 17 significant digits (round-trip exact for float64).
"""

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

TRACE_COLUMNS = ["t", "id", "x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz"]


@dataclass
class Contacts:
    """Contacts in touch: a (ball ids), b (ball ids or wall names, as str), fn (N),
    overlap (m), normal (unit, from a to b), the contact point (m, (m, 3)) and, where
    there are shear springs, the shear force on ball a (N, (m, 3))."""

    a: np.ndarray
    b: np.ndarray
    fn: np.ndarray
    overlap: np.ndarray
    normal: np.ndarray
    shear: np.ndarray = None
    point: np.ndarray = None

    def keys(self):
        """Pair keys (a, b) with b as text, for matching contacts across codes."""
        return list(zip(self.a.tolist(), self.b.tolist()))

    def row_of(self, a, b):
        """Row index of contact a-b (ball ids, or ball id and wall name), None if absent."""
        a, b = (b, a) if isinstance(b, int) and b < a else (a, b)
        hits = np.flatnonzero((self.a == a) & (self.b == str(b)))
        return int(hits[0]) if hits.size else None

    def force_of(self, a, b):
        """Normal force (N) of contact a-b, 0.0 if the two are not in contact."""
        row = self.row_of(a, b)
        return 0.0 if row is None else float(self.fn[row])

    def overlap_of(self, a, b):
        """Overlap (m) of contact a-b, 0.0 if the two are not in contact."""
        row = self.row_of(a, b)
        return 0.0 if row is None else float(self.overlap[row])


@dataclass
class RunResult:
    """What one code produced for one case, in the common form."""

    ids: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray  # None for a static equilibrium
    contacts: Contacts
    energy: dict = None     # column name -> array over records
    trace: np.ndarray = None  # rows of TRACE_COLUMNS
    info: dict = field(default_factory=dict)
    spins: np.ndarray = None  # angular velocities (rad/s, whole step), where balls rotate

    def position_of(self, ball_id):
        return self.positions[int(np.searchsorted(self.ids, ball_id))]

    def trace_of(self, ball_id):
        """Trace rows of one ball: a dict column -> array."""
        rows = self.trace[self.trace[:, 1] == ball_id]
        return {name: rows[:, k] for k, name in enumerate(TRACE_COLUMNS)}


def _fmt(value):
    return format(float(value), ".17g")


def _write_csv(path, header, rows):
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)


def attach_contact_points(case, result):
    """Set the contact points of `result` (any code's) from its own final positions:
    p = r_a + (R_a - overlap/2) n, the paper's r_K (eq. 6)."""
    c = result.contacts
    index = case.index_of(c.a)
    lever = case.radii[index] - 0.5 * c.overlap
    c.point = result.positions[np.searchsorted(result.ids, c.a)] + lever[:, None] * c.normal
    return result


def write_result(result, folder):
    """Write the run folder files of `result` into `folder` (created if needed)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    header = ["id", "x", "y", "z"] + (["vx", "vy", "vz"] if result.velocities is not None else [])
    header += ["wx", "wy", "wz"] if result.spins is not None else []
    rows = []
    for k, ball in enumerate(result.ids.tolist()):
        values = list(result.positions[k]) + (list(result.velocities[k]) if result.velocities is not None else [])
        values += list(result.spins[k]) if result.spins is not None else []
        rows.append([ball] + [_fmt(v) for v in values])
    _write_csv(folder / "positions.csv", header, rows)
    c = result.contacts
    empty = np.zeros((len(c.fn), 0))
    shear = c.shear if c.shear is not None else empty
    point = c.point if c.point is not None else empty
    _write_csv(
        folder / "contacts.csv",
        ["a", "b", "fn", "overlap", "nx", "ny", "nz"] + (["px", "py", "pz"] if c.point is not None else [])
        + (["ft", "ftx", "fty", "ftz"] if c.shear is not None else []),
        [[a, b, _fmt(f), _fmt(o)] + [_fmt(v) for v in n] + [_fmt(v) for v in q]
         + ([_fmt(np.linalg.norm(t))] + [_fmt(v) for v in t] if c.shear is not None else [])
         for a, b, f, o, n, q, t in zip(c.a.tolist(), c.b.tolist(), c.fn, c.overlap, c.normal, point, shear)],
    )
    if result.energy is not None:
        names = list(result.energy)
        columns = [result.energy[name] for name in names]
        _write_csv(folder / "energy.csv", names, [[_fmt(v) for v in row] for row in zip(*columns)])
    if result.trace is not None:
        _write_csv(
            folder / "trace.csv", TRACE_COLUMNS,
            [[_fmt(row[0]), int(row[1])] + [_fmt(v) for v in row[2:]] for row in result.trace],
        )
    (folder / "run.json").write_text(json.dumps(result.info, indent=2, sort_keys=True) + "\n")


def _read_table(path):
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    if not rows:
        raise ValueError(f"{path} is empty")
    return rows[0], rows[1:]


def read_result(folder):
    """Read a run folder written by `write_result` (or by an adapter)."""
    folder = Path(folder)
    header, rows = _read_table(folder / "positions.csv")
    data = np.array([[float(v) for v in row] for row in rows]).reshape(-1, len(header))
    ids = data[:, 0].astype(np.int64)
    velocities = data[:, 4:7] if "vx" in header else None
    spins = data[:, 7:10] if "wx" in header else None
    header, rows = _read_table(folder / "contacts.csv")

    def columns(*names):
        if names[0] not in header:
            return None
        at = [header.index(name) for name in names]
        return np.array([[float(r[k]) for k in at] for r in rows]).reshape(-1, len(names))

    contacts = Contacts(
        a=np.array([int(r[0]) for r in rows], dtype=np.int64),
        b=np.array([r[1] for r in rows], dtype=object),
        fn=np.array([float(r[2]) for r in rows]),
        overlap=np.array([float(r[3]) for r in rows]),
        normal=columns("nx", "ny", "nz"),
        shear=columns("ftx", "fty", "ftz"),
        point=columns("px", "py", "pz"),
    )
    energy = trace = None
    if (folder / "energy.csv").exists():
        header, rows = _read_table(folder / "energy.csv")
        values = np.array([[float(v) for v in row] for row in rows]).reshape(-1, len(header))
        energy = {name: values[:, k] for k, name in enumerate(header)}
    if (folder / "trace.csv").exists():
        header, rows = _read_table(folder / "trace.csv")
        trace = np.array([[float(v) for v in row] for row in rows]).reshape(-1, len(TRACE_COLUMNS))
    info = json.loads((folder / "run.json").read_text()) if (folder / "run.json").exists() else {}
    return RunResult(ids, data[:, 1:4], velocities, contacts, energy, trace, info, spins)
