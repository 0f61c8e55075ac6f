"""A run folder belongs to one run: what it may hold before, and what a run leaves in it.

A run writes only into its folder, and its run.json says how it ended (`status`:
running, completed, failed or interrupted; `reason` where it did not complete) and lists
every file it left there (`files`, paths relative to the folder). A later run into the same
folder removes exactly the files that list names, first. A folder that holds anything else
is refused, unless the run is told to `overwrite`: then it goes ahead and leaves those
other files as they are (listed in run.json as `not_ours`); it never deletes a file no run
wrote. Files are written atomically, a temporary file in the folder and then a rename, so
each is either the old one or the new one, whole.
"""

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import UsageError

MANIFEST = "run.json"
STATUSES = ("running", "completed", "failed", "interrupted")


def usable_folder(folder, option="--out"):
    """`folder` as a Path, if it is or can become a writable directory; UsageError (exit 2)
    naming the option otherwise. Creates nothing."""
    folder = Path(folder)
    for part in [folder, *folder.parents]:
        if part.exists():
            if not part.is_dir():
                where = "is a file" if part == folder else f"lies under {part}, which is a file"
                raise UsageError(f"{option} {folder}: {where}; give a folder")
            if not os.access(part, os.W_OK | os.X_OK):
                raise UsageError(f"{option} {folder}: {part} is not writable")
            return folder
    return folder


def usable_file(path, option="--report"):
    """`path` as a Path, if a file can be written there; UsageError (exit 2) otherwise."""
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{option} {path}: is a folder; give a file name")
    usable_folder(path.parent, option)
    return path


def _listed(folder):
    """The files the last run in `folder` wrote (all but the ones it said were not its, if it
    never finished: it died while running), and the ones it said were not its."""
    try:
        data = json.loads((folder / MANIFEST).read_text())
    except (OSError, ValueError):
        return set(), set()
    if not isinstance(data, dict) or not isinstance(data.get("files"), list):
        return set(), set()
    not_ours = {str(f) for f in data.get("not_ours", [])}
    if data.get("status") == "running":
        return present(folder) - not_ours, not_ours
    return {str(f) for f in data["files"]} | {MANIFEST}, not_ours


def present(folder):
    """Relative paths of every file under `folder`."""
    return {str(p.relative_to(folder)) for p in Path(folder).rglob("*") if p.is_file() or p.is_symlink()}


def claim(folder, overwrite=False, option="--out"):
    """Make `folder` this run's: remove the files the previous run listed, refuse a folder
    that holds other files (unless `overwrite`), and write run.json with status running."""
    folder = usable_folder(folder, option)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{option} {folder}: cannot be made a folder ({exc.strerror})") from None
    here = present(folder)
    listed, not_ours = _listed(folder)
    ours = listed & here
    foreign = here - ours
    if foreign and not overwrite:
        shown = ", ".join(sorted(foreign)[:5]) + (", ..." if len(foreign) > 5 else "")
        raise UsageError(f"{option} {folder} holds files no run of this folder wrote ({shown}); "
                         "give an empty or new folder, or --overwrite to run beside them")
    for name in sorted(ours, key=lambda n: -n.count("/")):
        (folder / name).unlink(missing_ok=True)
    _remove_empty_folders(folder)
    write_manifest(folder, {}, "running", not_ours=sorted(foreign | (not_ours & here)))
    return folder


def _remove_empty_folders(folder):
    for sub in sorted((p for p in folder.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts)):
        if not any(sub.iterdir()):
            sub.rmdir()


@contextmanager
def atomic_path(path):
    """A temporary path beside `path` to write a file to: it replaces `path` when the block
    ends cleanly and is removed otherwise. Every atomic write goes through here."""
    path = Path(path)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    os.close(handle)
    try:
        yield temporary
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


@contextmanager
def open_atomic(path, binary=False):
    """A text (or `binary`) file to write that replaces `path` when the block ends cleanly."""
    with atomic_path(path) as temporary, open(temporary, "wb" if binary else "w",
                                              **({} if binary else {"newline": ""})) as handle:
        yield handle


def write_text(path, text):
    """Write `text` to `path` atomically."""
    with open_atomic(path) as handle:
        handle.write(text)


def write_table(path, table):
    """A pandas DataFrame written atomically as CSV: every float in the shortest form that
    reads back bit for bit (at most 17 significant digits), a value not measured as nan. The
    one CSV writer of the run folders, the reports and saved packings. pyarrow's writer: a
    1e5-ball run's contacts (3e5 rows) take 0.6 s, pandas' to_csv at "%.17g" 8.7 s."""
    import pyarrow
    import pyarrow.csv

    texts = {name: values.astype(object).where(values.notna(), "nan").astype(str)  # True, False and nan as
             for name, values in table.items() if values.dtype.kind not in "iuf"}  # pandas writes them
    if any(text.str.contains('[",\r\n]').any() for text in texts.values()):
        table = table.assign(**{name: text.str.replace("\r\n?", "\n", regex=True) for name, text in texts.items()})
        with open_atomic(path) as handle:  # free text (the reports' checks), its line ends as \n: pandas
            table.to_csv(handle, index=False, na_rep="nan", lineterminator="\n")  # quotes only the fields
        return  # that need it, pyarrow all
    columns = {str(name): pyarrow.array(texts[name] if name in texts else values.to_numpy())
               for name, values in table.items()}
    with open_atomic(path, binary=True) as handle:
        handle.write((",".join(columns) + "\n").encode())
        pyarrow.csv.write_csv(pyarrow.table(columns), handle,
                              pyarrow.csv.WriteOptions(include_header=False, quoting_style="none"))


def write_manifest(folder, info, status, reason=None, not_ours=None):
    """run.json of `folder`: `info` with the run's status, its reason, and the files it left
    (everything in the folder but run.json and the files that are not the run's)."""
    folder = Path(folder)
    if status not in STATUSES:
        raise ValueError(f"status {status!r} is not one of {STATUSES}")
    if not_ours is None:
        not_ours = sorted(_listed(folder)[1])
    files = sorted(n for n in present(folder) if n != MANIFEST and n not in not_ours and not n.endswith(".part"))
    data = {**info, "status": status, "files": files}
    if reason is not None:
        data["reason"] = reason
    if not_ours:
        data["not_ours"] = list(not_ours)
    write_text(folder / MANIFEST, json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")
