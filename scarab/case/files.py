"""Case files as TOML tables: each file read within its limits, `case.extends` chains
merged, and the file every key came from (so that an error names the file that gave the
key). Nothing here knows what the tables mean: `scarab.case.reading` reads them.
"""

import hashlib
import stat
import tomllib

from ..errors import CaseError
from ..limits import MAX_CASE_BYTES, MAX_EXTENDS
from ..tomlschema import shown


def read_tables(path):
    """(data: the merged tables of the case file `path` and the files it extends, origins:
    dotted key -> the file that gave it, the sha256 hex digest of all texts read, the
    deepest base first)."""
    data, origins, digest = _read_chain(path, ())
    return data, origins, digest.hexdigest()


def _read_chain(path, chain):
    """The file's tables, with `case.extends = "other.toml"` (a path relative to the file)
    resolved: the other case's tables, overridden key by key by this file's (a table
    merges, any other value replaces). `chain`: the files that extend this one, each
    (file, resolved path). Returns (data, origins: dotted key -> the file that gave it,
    sha256 of all texts read, the deepest base first)."""
    text = _read_case_file(path, chain)
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:  # TOMLDecodeError is a ValueError, as are over-long integers
        raise CaseError(path, None, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise CaseError(path, None, "not valid TOML here: arrays or tables nested deeper than the parser's "
                                    "recursion can follow") from None
    base = _base_of(path, data, chain)
    origins = _origins(data, path, "")
    if base is None:
        return data, origins, hashlib.sha256(text)
    base_data, base_origins, digest = _read_chain(base, chain + ((path, path.resolve()),))
    digest.update(text)
    return merged(base_data, data), {**base_origins, **origins}, digest


def _read_case_file(path, chain):
    """The bytes of a case file: a regular file of at most MAX_CASE_BYTES. A base that
    cannot be read is an error of the file and key that point at it."""
    def error(problem):
        if not chain:
            return CaseError(path, None, f"cannot read the case file: {problem}")
        pointing = chain[-1][0]
        return CaseError(pointing, "case.extends", f"the base case file {str(path)!r} {problem}")

    return read_bounded(path, MAX_CASE_BYTES, "a case file", error,
                        " (generate many balls with [[balls.grid]] or [[balls.random]], or read them with [[balls.file]])")


def check_bounded(path, limit, what, error, hint=""):
    """Refuse `path` unless it is a regular file of at most `limit` bytes; error(problem)
    makes the exception, `what` names the kind of file ("a case file")."""
    try:
        status = path.stat()
    except OSError as exc:
        raise error(f"cannot be read: {exc.strerror}") from None
    if not stat.S_ISREG(status.st_mode):
        raise error("is not a regular file")
    if status.st_size > limit:
        raise error(f"has {status.st_size} bytes, more than the {limit} {what} may have{hint}")


def read_bounded(path, limit, what, error, hint=""):
    """The bytes of `path`, a regular file of at most `limit` bytes (check_bounded)."""
    check_bounded(path, limit, what, error, hint)
    try:
        with open(path, "rb") as handle:
            text = handle.read(limit + 1)
    except OSError as exc:
        raise error(f"cannot be read: {exc.strerror}") from None
    if len(text) > limit:
        raise error(f"grew beyond the {limit} bytes {what} may have while it was read")
    return text


def _base_of(path, data, chain):
    """The file `case.extends` names (removed from `data`), or None; refused if it closes a
    cycle or the chain would pass through more than MAX_EXTENDS files."""
    meta = data.get("case")
    base = meta.pop("extends", None) if isinstance(meta, dict) else None
    if base is None:
        return None

    def error(problem):
        return CaseError(path, "case.extends", problem)

    if not isinstance(base, str) or not base or "\0" in base:
        raise error(f"must be the path of another case file (a non-empty string without NUL characters), "
                    f"got {shown(base)}")
    try:
        other = (path.parent / base).resolve()
        here = path.resolve()
    except (OSError, RuntimeError) as exc:  # a loop of symbolic links
        raise error(f"{base!r} cannot be resolved: {exc}") from None
    files = [resolved for _, resolved in chain] + [here]
    if other in files:
        cycle = " -> ".join(str(f) for f in files[files.index(other):] + [other])
        raise error(f"{base!r} closes a cycle of case files: {cycle}")
    if len(chain) >= MAX_EXTENDS:
        raise error(f"{base!r} would make the chain of extended case files from {files[0]} longer than "
                    f"{MAX_EXTENDS} files")
    return path.parent / base


def _origins(data, path, prefix):
    """Dotted key -> path for every key of `data` and of its tables (arrays are leaves)."""
    origins = {}
    for key, value in data.items():
        dotted = f"{prefix}.{key}" if prefix else key
        origins[dotted] = path
        if isinstance(value, dict):
            origins.update(_origins(value, path, dotted))
    return origins


def merged(base, override):
    """`base`'s tables overridden key by key by `override`'s: a table merges, any other
    value replaces."""
    result = dict(base)
    for key, value in override.items():
        both_tables = isinstance(value, dict) and isinstance(result.get(key), dict)
        result[key] = merged(result[key], value) if both_tables else value
    return result
