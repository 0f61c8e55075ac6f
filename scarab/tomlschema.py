"""Typed reading of TOML tables with errors that name the file and the key.

A `Table` wraps one TOML table. Each accessor checks a key's type and range and
remembers the key; `finish()` rejects keys that no accessor asked for, listing
the valid ones. Every error is a `CaseError(file, dotted.key, problem)`, where the file
is the one the key came from (a case may extend others: `origins`).
Integers are at most MAX_INTEGER in size, numbers finite float64s, and names match
NAME_PATTERN as a whole.
"""

import math
import re

from .errors import CaseError

NAME_PATTERN = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,31}\Z")  # \Z: unlike $, no final newline may follow
NAME_RULE = "a name of 1-32 characters: a letter, then letters, digits or '_'"
MAX_INTEGER = 2**53  # the largest integers a float64 holds exactly (ids travel in float columns)
SHOWN = 80  # characters of a value an error message shows


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _type_name(value):
    return type(value).__name__


def shown(value):
    """repr(value) for an error message, cut to SHOWN characters."""
    try:
        text = repr(value)
    except ValueError:  # it holds an integer of more digits than Python converts to text
        text = f"a {_type_name(value)} holding an integer of over 4300 digits"
    return text if len(text) <= SHOWN else text[: SHOWN - 3] + "..."


def origin_of(origins, key, default):
    """The file `key` (dotted, with [i] indices) came from: that of the key itself or of
    the nearest enclosing key in `origins` (dotted key -> file), else `default`."""
    while key:
        if key in origins:
            return origins[key]
        key = key[: max(key.rfind("."), key.rfind("["), 0)]
    return default


class Table:
    """One TOML table at `prefix` in file `path`."""

    def __init__(self, path, prefix, data, origins=None):
        self.path, self.prefix, self.origins = path, prefix, origins or {}
        if not isinstance(data, dict):
            raise CaseError(self.file_of(prefix), prefix, f"must be a table, got {_type_name(data)}")
        self.data = data
        self.known = []

    def key(self, name):
        return f"{self.prefix}.{name}" if self.prefix else name

    def file_of(self, key):
        """The file a dotted key came from (this table's file unless another gave it)."""
        return origin_of(self.origins, key, self.path)

    def error(self, name, problem):
        return self.error_at(self.key(name), problem)

    def error_at(self, key, problem):
        """The error of a dotted key anywhere in the case, named with the file that gave it."""
        return CaseError(self.file_of(key), key, problem)

    def child(self, key, data):
        """The table `data` at dotted `key`, with this table's file and origins."""
        return Table(self.path, key, data, self.origins)

    def has(self, name):
        return name in self.data

    def raw(self, name, default=None, required=False):
        self.known.append(name)
        if name not in self.data:
            if required:
                raise self.error(name, "is required but missing")
            return default
        return self.data[name]

    def number(self, name, default=None, required=False, minimum=None, positive=False):
        value = self.raw(name, default, required)
        if value is None:
            return None
        return self.check_number(name, value, minimum, positive)

    def check_number(self, name, value, minimum=None, positive=False):
        if not _is_number(value):
            raise self.error(name, f"must be a number, got {_type_name(value)} {shown(value)}")
        try:
            value = float(value)
        except OverflowError:
            raise self.error(name, f"must be a finite float64 (below 1.8e308), got {shown(value)}") from None
        if not math.isfinite(value):
            raise self.error(name, f"must be finite, got {value!r}")
        if positive and value <= 0:
            raise self.error(name, f"must be > 0, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(name, f"must be >= {minimum!r}, got {value!r}")
        return value

    def integer(self, name, default=None, required=False, minimum=None):
        value = self.raw(name, default, required)
        if value is None:
            return None
        if not isinstance(value, int) or isinstance(value, bool):
            raise self.error(name, f"must be an integer, got {_type_name(value)} {shown(value)}")
        if minimum is not None and value < minimum:
            raise self.error(name, f"must be >= {minimum}, got {shown(value)}")
        self.check_integer_size(name, value)
        return value

    def check_integer_size(self, name, value):
        """Refuse an integer a float64 (or an int64 array) cannot hold exactly."""
        if abs(value) > MAX_INTEGER:
            raise self.error(name, f"must be at most 2**53 = {MAX_INTEGER} in size (the largest integer a "
                                   f"float64 holds exactly), got {shown(value)}")

    def boolean(self, name, default=None):
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"must be true or false, got {shown(value)}")
        return value

    def string(self, name, default=None, required=False, pattern=None, rule=None):
        value = self.raw(name, default, required)
        if value is None:
            return None
        if not isinstance(value, str):
            raise self.error(name, f"must be a string, got {_type_name(value)} {shown(value)}")
        if pattern is not None and not pattern.fullmatch(value):
            raise self.error(name, f"{shown(value)} is not valid: use {rule}")
        return value

    def name(self, name, default=None, required=False):
        return self.string(name, default, required, NAME_PATTERN, NAME_RULE)

    def vector(self, name, default=None, required=False, length=3):
        value = self.raw(name, default, required)
        if value is None:
            return None
        if not isinstance(value, list) or len(value) != length:
            raise self.error(name, f"must be a list of {length} numbers, got {shown(value)}")
        return [self.check_number(f"{name}[{i}]", v) for i, v in enumerate(value)]

    def vectors(self, name, count, length=3, required=False):
        """A list of `count` vectors, e.g. the three points of a plane."""
        value = self.raw(name, None, required)
        if value is None:
            return None
        shape_ok = isinstance(value, list) and len(value) == count and all(
            isinstance(v, list) and len(v) == length for v in value
        )
        if not shape_ok:
            example = ", ".join(["[x, y, z]"] * count)
            raise self.error(name, f"must be {count} points [{example}], got {shown(value)}")
        return [[self.check_number(f"{name}[{i}][{k}]", c) for k, c in enumerate(v)] for i, v in enumerate(value)]

    def numbers(self, name, default=None, required=False, minimum=None, positive=False):
        """A list of numbers (a single number is accepted as a list of one)."""
        value = self.raw(name, default, required)
        if value is None:
            return None
        if _is_number(value):
            value = [value]
        if not isinstance(value, list) or not value:
            raise self.error(name, f"must be a number or a non-empty list of numbers, got {shown(value)}")
        return [self.check_number(f"{name}[{i}]", v, minimum, positive) for i, v in enumerate(value)]

    def integers(self, name, default=None, required=False):
        value = self.raw(name, default, required)
        if value is None:
            return None
        if not isinstance(value, list) or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in value
        ):
            raise self.error(name, f"must be a list of integers, got {shown(value)}")
        for i, v in enumerate(value):
            self.check_integer_size(f"{name}[{i}]", v)
        return list(value)

    def strings(self, name, default=None, required=False):
        """A non-empty list of strings (a single string is accepted as a list of one)."""
        value = self.raw(name, default, required)
        if value is None:
            return None
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise self.error(name, f"must be a string or a non-empty list of strings, got {shown(value)}")
        return list(value)

    def table(self, name, required=False):
        value = self.raw(name, None, required)
        if value is None:
            return None
        return self.child(self.key(name), value)

    def tables(self, name):
        """An array of tables (`[[name]]`), possibly empty."""
        value = self.raw(name, [])
        if not isinstance(value, list):
            raise self.error(name, f"must be an array of tables ([[{self.key(name)}]])")
        return [self.child(f"{self.key(name)}[{i}]", v) for i, v in enumerate(value)]

    def finish(self):
        unknown = sorted(set(self.data) - set(self.known))
        if unknown:
            valid = ", ".join(sorted(set(self.known)))
            raise self.error(unknown[0], f"unknown key; valid keys here: {valid}")
