"""Packings from files: a `[[balls.file]]` table read into ball arrays with no loop over
balls (CSV, NPY and Parquet tables, the last timestep of a LIGGGHTS `dump custom` file, a
YADE `export.text` / `export.textExt` file), and a packing written as such a file
(`scarab run --save-state`), so that a later case starts from a settled one.

Columns (SI): id, x, y, z (m), radius (m), mass (kg) or density (kg/m^3), vx, vy, vz (m/s),
wx, wy, wz (rad/s), inertia (kg m^2; default 2/5 m R^2). Every problem is a CaseError of the case file and the table's `path`
key, naming the data file and the row and column at fault.
"""

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow
import pyarrow.parquet

from ..columns import STATE_COLUMNS
from ..limits import MAX_BALL_FILE_BYTES
from ..runfolder import open_atomic, write_table
from ..tomlschema import MAX_INTEGER, shown
from .checks import check_ball_memory
from .files import check_bounded, read_bounded
from .model import solid_sphere_inertias, sphere_masses

FORMATS = ("csv", "npy", "parquet", "liggghts_dump", "yade_text")
SUFFIXES = {".csv": "csv", ".npy": "npy", ".parquet": "parquet", ".dump": "liggghts_dump", ".txt": "yade_text"}
SAVED_FORMATS = ("csv", "npy", "parquet")  # what --save-state writes, by the file's suffix
COLUMNS = STATE_COLUMNS + ["density"]
NATIVE_NAMES = {"liggghts_dump": {"wx": "omegax", "wy": "omegay", "wz": "omegaz"}, "yade_text": {"radius": "r"}}
YADE_FORMATS = {"x_y_z_r": "x y z r", "x_y_z_r_matId": "x y z r matId",
                "id_x_y_z_r_matId": "body_id x y z r matId"}  # and x_y_z_r_attrs, named by its last comment


@dataclass(frozen=True)
class FileBalls:
    """The balls of one `[[balls.file]]` table, in the file's row order."""

    key: str                       # the table's `path` key, which errors about its balls name
    file: Path                     # the data file
    first_line: int                # line of the first row in a text file; 0 for a binary one
    ids: np.ndarray                # (n,) int64
    positions: np.ndarray          # (n, 3) m
    velocities: np.ndarray         # (n, 3) m/s
    radii: np.ndarray              # (n,) m
    masses: np.ndarray             # (n,) kg
    angular_velocities: np.ndarray  # (n, 3) rad/s
    inertias: np.ndarray           # (n,) kg m^2: the inertia column, else 2/5 m R^2

    def row(self, k):
        """Where row k (from 0) is: the data file, its row (from 1) and, in a text file, its line."""
        line = f", line {self.first_line + k}" if self.first_line else ""
        return f"{self.file} row {k + 1}{line}"


def file_balls(entry, last_id, made):
    """The FileBalls of the `[[balls.file]]` table `entry`: its file read and checked (ids
    from first_id, default after `last_id`, where the file has none); refused before its
    columns are read if `made` balls and these will not fit in memory."""
    data_file = _data_file(entry)
    kind = entry.string("format", None)
    if kind is None:
        kind = SUFFIXES.get(data_file.suffix.lower())
        if kind is None:
            raise entry.error("format", f"is needed: the suffix of {data_file.name!r} is none of "
                                        f"{', '.join(SUFFIXES)}; valid formats: {', '.join(FORMATS)}")
    elif kind not in FORMATS:
        raise entry.error("format", f"{shown(kind)} is not known; valid: {', '.join(FORMATS)}")
    names, mapped = _column_names(entry, kind)
    defaults = {name: entry.number(name, None, positive=True) for name in ("radius", "mass", "density")}
    if defaults["mass"] is not None and defaults["density"] is not None:
        raise entry.error("density", "give mass (kg) or density (kg/m^3), not both")
    first_id = entry.integer("first_id", None, minimum=1)
    entry.finish()

    def fail(problem):
        return entry.error("path", f"{data_file}: {problem}")

    frame, first_line = _READERS[kind](data_file, fail, lambda rows: check_ball_memory(made + rows, entry, "path"))
    frame.columns = [str(column).strip() for column in frame.columns]
    if frame.columns.duplicated().any():
        raise fail(f"has the column {frame.columns[frame.columns.duplicated()][0]!r} twice")
    if not len(frame):
        raise fail("has no rows: a packing needs at least one ball")
    balls = _Columns(entry, data_file, first_line, frame, names, mapped)
    ids = balls.ids(first_id, last_id)
    positions = balls.vector("x", "y", "z", required=True)
    radii = _radii(balls, defaults["radius"])
    masses = _masses(balls, radii, defaults)
    inertias = balls.positive("inertia") if balls.has("inertia") else solid_sphere_inertias(masses, radii)
    return FileBalls(entry.key("path"), data_file, first_line, ids, positions, balls.vector("vx", "vy", "vz"),
                     radii, masses, balls.vector("wx", "wy", "wz"), inertias)


def _data_file(entry):
    """The data file of `path` (relative to the case file that gives the key): an existing
    regular file of at most MAX_BALL_FILE_BYTES."""
    text = entry.string("path", required=True)
    if not text or "\0" in text:
        raise entry.error("path", f"must be the path of a data file (a non-empty string without NUL characters), "
                                  f"got {shown(text)}")
    data_file = Path(entry.file_of(entry.key("path"))).parent / text
    check_bounded(data_file, MAX_BALL_FILE_BYTES, "a ball file",
                  lambda problem: entry.error("path", f"{data_file}: {problem}"))
    return data_file


def _column_names(entry, kind):
    """(our column -> the file's: the format's own names, then `columns = {ours = "theirs"}`;
    the columns the table names)."""
    names = dict(NATIVE_NAMES.get(kind, {}))
    table = entry.table("columns")
    mapped = set()
    if table is not None:
        for ours in COLUMNS:
            theirs = table.string(ours, None)
            if theirs is not None:
                names[ours] = theirs
                mapped.add(ours)
        table.finish()
    return names, mapped


def _radii(balls, default):
    """Radii (m): the radius column, else the table's radius."""
    if not balls.has("radius"):
        if default is None:
            raise balls.fail(f"has no radius column (its columns: {balls.listing()}): name it with "
                             "columns.radius or give radius = R (m) in the table")
        return np.full(balls.rows, default)
    if default is not None:
        raise balls.unused("radius", "radius")
    return balls.positive("radius")


def _masses(balls, radii, defaults):
    """Masses (kg): the mass column, else 4/3 pi R^3 times the density column, else the
    table's mass or 4/3 pi R^3 times its density."""
    given = [name for name in ("mass", "density") if defaults[name] is not None]
    column = next((name for name in ("mass", "density") if balls.has(name)), None)
    if column is not None and given:
        raise balls.unused(given[0], column)
    if column == "mass":
        return balls.positive("mass")
    if column is None and not given:
        raise balls.fail(f"has no mass or density column (its columns: {balls.listing()}): name one with "
                         "columns.mass or columns.density, or give mass = m (kg) or density = rho (kg/m^3) "
                         "in the table")
    if given == ["mass"]:
        return np.full(balls.rows, defaults["mass"])
    density = balls.positive("density") if column == "density" else defaults["density"]
    return sphere_masses(radii, density)


class _Columns:
    """The columns of one data file as float64 arrays, each checked as it is taken."""

    def __init__(self, entry, data_file, first_line, frame, names, mapped):
        self.entry, self.data_file, self.first_line, self.frame = entry, data_file, first_line, frame
        self.names, self.rows = names, len(frame)
        for ours in sorted(mapped):
            if names[ours] not in frame.columns:
                raise entry.error(f"columns.{ours}", f"{data_file} has no column {names[ours]!r}; its columns: "
                                                     f"{self.listing()}")

    def name(self, ours):
        return self.names.get(ours, ours)

    def has(self, ours):
        return self.name(ours) in self.frame.columns

    def listing(self):
        return ", ".join(self.frame.columns)

    def fail(self, problem, k=None, ours=None):
        """The CaseError of row k (from 0) and column `ours`, or of the whole file."""
        where = str(self.data_file)
        if k is not None:
            line = f", line {self.first_line + k}" if self.first_line else ""
            where += f" row {k + 1}{line}, column {self.name(ours)!r}"
        return self.entry.error("path", f"{where}: {problem}")

    def unused(self, key, ours):
        """The error of a table default `key` that the file's column `ours` overrides."""
        return self.entry.error(key, f"{self.data_file} has a {ours} column ({self.name(ours)!r}): "
                                     f"the table's {key} would never be used")

    def column(self, ours):
        """The column as float64 (None if the file has none); a value that is no finite
        number is refused with its row."""
        if not self.has(ours):
            return None
        raw = self.frame[self.name(ours)]
        if raw.dtype.kind in "iuf":
            values = raw.to_numpy(dtype=float)
        else:
            values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float, na_value=np.nan)
        bad = ~np.isfinite(values)
        if bad.any():
            k = int(np.argmax(bad))
            value = raw.iloc[k]
            raise self.fail(f"{shown(value.item() if isinstance(value, np.generic) else value)} is not a finite "
                            "number (nan where a value is missing)", k, ours)
        return values

    def ids(self, first_id, last_id):
        """Ball ids: the id column (whole numbers from 1 to 2**53), else first_id (default
        last_id + 1) onwards in row order."""
        if not self.has("id"):
            start = last_id + 1 if first_id is None else first_id
            if start + self.rows - 1 > MAX_INTEGER:
                raise self.entry.error("first_id", f"ids from {start} run beyond 2**53 = {MAX_INTEGER} over "
                                                   f"the {self.rows} rows of {self.data_file}")
            return np.arange(start, start + self.rows, dtype=np.int64)
        if first_id is not None:
            raise self.unused("first_id", "id")
        raw = self.frame[self.name("id")]
        exact = raw.dtype.kind in "iu"
        values = raw.to_numpy() if exact else self.column("id")
        bad = (values < 1) | (values > MAX_INTEGER)
        if not exact:
            bad |= values != np.floor(values)
        if bad.any():
            k = int(np.argmax(bad))
            raise self.fail(f"{values[k].item()!r} is not a ball id (a whole number from 1 to 2**53)", k, "id")
        return values.astype(np.int64)

    def positive(self, ours):
        """The column's values, each > 0."""
        values = self.column(ours)
        bad = ~(values > 0.0)
        if bad.any():
            k = int(np.argmax(bad))
            raise self.fail(f"{float(values[k])!r} must be > 0", k, ours)
        return values

    def vector(self, *components, required=False):
        """(n, 3) from three columns; all three or none (zeros) unless `required`."""
        columns = [self.column(ours) for ours in components]
        missing = [self.name(ours) for ours, column in zip(components, columns) if column is None]
        if not missing:
            return np.stack(columns, axis=1)
        if required or len(missing) < 3:
            raise self.fail(f"has no column {', '.join(map(repr, missing))} (its columns: {self.listing()}); "
                            f"name them with columns.{components[0]} etc."
                            + ("" if required else ", or leave out all three"))
        return np.zeros((self.rows, 3))


def _bytes(data_file, fail):
    """The whole data file, within MAX_BALL_FILE_BYTES."""
    return read_bounded(data_file, MAX_BALL_FILE_BYTES, "a ball file", fail)


def _table(data, fail, what, **options):
    """The DataFrame pandas parses from the bytes `data` (`options` of read_csv)."""
    try:
        return pd.read_csv(io.BytesIO(data), **options)
    except (ValueError, UnicodeDecodeError) as exc:  # the parser's errors, an empty file
        raise fail(f"not a readable {what}: {' '.join(str(exc).split())}") from None


def _read_csv(data_file, fail, check_rows):
    """A CSV table with a header row of column names."""
    data = _bytes(data_file, fail)
    check_rows(data.count(b"\n"))
    return _table(data, fail, "CSV table with a header row"), 2


def _read_npy(data_file, fail, check_rows):
    """A structured array (its field names the columns) or a 2-D numeric array whose
    columns are, in order, id, x, y, z, radius, mass, vx, vy, vz, wx, wy, wz (the first 4 to 12)."""
    try:
        array = np.load(data_file, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise fail(f"not a readable .npy array: {' '.join(str(exc).split())}") from None
    if not isinstance(array, np.ndarray):
        raise fail("not a single .npy array")
    if array.dtype.names is not None and array.ndim == 1:
        check_rows(len(array))
        fields = {name: array[name] for name in array.dtype.names}
    elif array.dtype.names is None and array.ndim == 2 and 4 <= array.shape[1] <= len(STATE_COLUMNS):
        check_rows(len(array))
        fields = {name: array[:, j] for j, name in enumerate(STATE_COLUMNS[: array.shape[1]])}
    else:
        raise fail(f"holds a {array.ndim}-D array of {array.dtype} with shape {array.shape}: give a structured "
                   f"array or a 2-D one of 4 to {len(STATE_COLUMNS)} columns ({', '.join(STATE_COLUMNS)})")
    for name, values in fields.items():
        if values.ndim != 1 or values.dtype.kind not in "iuf":
            raise fail(f"field {name!r} is {values.dtype} of shape {values.shape[1:]}: columns are plain numbers")
    return pd.DataFrame({name: np.array(values) for name, values in fields.items()}), 0


def _read_parquet(data_file, fail, check_rows):
    """A Parquet table."""
    try:
        table = pyarrow.parquet.ParquetFile(data_file)
        check_rows(table.metadata.num_rows)
        return table.read().to_pandas(), 0
    except (OSError, ValueError, pyarrow.ArrowException) as exc:
        raise fail(f"not a readable Parquet table: {' '.join(str(exc).split())}") from None


def _read_liggghts_dump(data_file, fail, check_rows):
    """The last timestep of a LIGGGHTS `dump custom` file: ITEM: TIMESTEP, ITEM: NUMBER OF
    ATOMS, ITEM: BOX BOUNDS (3 lines), then `ITEM: ATOMS id type x y z ...` and its rows."""
    data = _bytes(data_file, fail)
    start = data.rfind(b"ITEM: TIMESTEP")
    if start < 0:
        raise fail("has no 'ITEM: TIMESTEP' line: not a LIGGGHTS dump custom file")
    head = data[start:].split(b"\n", 9)
    line = data.count(b"\n", 0, start) + 1  # of the last ITEM: TIMESTEP
    layout = ((2, b"ITEM: NUMBER OF ATOMS"), (4, b"ITEM: BOX BOUNDS"), (8, b"ITEM: ATOMS"))
    if len(head) < 9 or not all(head[k].startswith(item) for k, item in layout) or not head[3].strip().isdigit():
        raise fail(f"the timestep at line {line} is not TIMESTEP, NUMBER OF ATOMS, BOX BOUNDS and ATOMS "
                   "items as LIGGGHTS' dump custom writes them")
    count = int(head[3])
    check_rows(count)
    names = head[8].decode("ascii", "replace").split()[2:]
    rows = head[9] if len(head) > 9 else b""
    frame = _table(rows, fail, "LIGGGHTS dump", sep=r"\s+", header=None, names=names, index_col=False)
    if len(frame) != count:
        raise fail(f"the last timestep ({head[1].strip().decode('ascii', 'replace')}, line {line}) lists "
                   f"{len(frame)} atoms, not the {count} of its NUMBER OF ATOMS")
    return frame, line + 9


def _read_yade_text(data_file, fail, check_rows):
    """A YADE `export.text` or `export.textExt` file: '#format NAME' (x_y_z_r when absent),
    comment lines, then one sphere a line; `x_y_z_r_attrs` names its columns in its last
    comment line ('# x y z r ...')."""
    data = _bytes(data_file, fail)
    comments, at = [], 0
    while data.startswith(b"#", at):
        end = data.find(b"\n", at)
        end = len(data) if end < 0 else end
        comments.append(data[at:end])
        at = end + 1
    header = [c.decode("utf-8", "replace").lstrip("#").split() for c in comments]
    kind = header[0][1] if header and len(header[0]) == 2 and header[0][0] == "format" else "x_y_z_r"
    if kind == "x_y_z_r_attrs" and len(header) > 1:
        names = header[-1]
    elif kind in YADE_FORMATS:
        names = YADE_FORMATS[kind].split()
    else:
        raise fail(f"#format {kind} is not one Scarab reads; valid: {', '.join(YADE_FORMATS)}, x_y_z_r_attrs "
                   "(with its column names in the last comment line)")
    check_rows(data.count(b"\n"))
    frame = _table(data, fail, f"YADE {kind} file", sep=r"\s+", header=None, names=names, index_col=False,
                   skiprows=len(comments))
    return frame, len(comments) + 1


_READERS = {"csv": _read_csv, "npy": _read_npy, "parquet": _read_parquet, "liggghts_dump": _read_liggghts_dump,
            "yade_text": _read_yade_text}


def saved_format(path):
    """The format --save-state writes to `path`, by its suffix, or None if it writes none there."""
    kind = SUFFIXES.get(Path(path).suffix.lower())
    return kind if kind in SAVED_FORMATS else None


def write_packing(path, ids, positions, velocities, radii, masses, spins, inertias=None):
    """Write a packing atomically as STATE_COLUMNS, in the format of `path`'s suffix (CSV, each
    float in the shortest form that reads back exactly, a structured .npy array or Parquet): ids, positions (m),
    velocities (m/s), radii (m), masses (kg), angular velocities (rad/s), moments of
    inertia (kg m^2; None: 2/5 m R^2)."""
    masses, radii = np.asarray(masses, dtype=float), np.asarray(radii, dtype=float)
    inertias = solid_sphere_inertias(masses, radii) if inertias is None else np.asarray(inertias, dtype=float)
    columns = dict(zip(STATE_COLUMNS, [np.asarray(ids, dtype=np.int64), *np.asarray(positions, dtype=float).T,
                                       radii, masses, *np.asarray(velocities, dtype=float).T,
                                       *np.asarray(spins, dtype=float).T, inertias]))
    kind = saved_format(path)
    if kind == "csv":
        write_table(path, pd.DataFrame(columns))
    elif kind == "npy":
        array = np.empty(len(ids), dtype=[(name, np.int64 if name == "id" else float) for name in STATE_COLUMNS])
        for name, values in columns.items():
            array[name] = values
        with open_atomic(path, binary=True) as handle:
            np.save(handle, array, allow_pickle=False)
    else:
        with open_atomic(path, binary=True) as handle:
            pd.DataFrame(columns).to_parquet(handle, index=False)
