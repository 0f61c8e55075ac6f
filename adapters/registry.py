"""The one registry of codes: every entry point of the group `scarab.codes`
(`scarab.codenames`) loaded as a `Code`, Scarab's own (the native solver, YADE, LIGGGHTS, LAMMPS)
the same way as those a user's package registers, for the command line, compare and sweep
alike.

An entry point of another distribution that cannot be loaded, or gives no valid Code, is set
aside with its reason, naming the distribution and the entry point: the other codes work as
before, and asking for it (`--code`, `--codes`) is an error giving that reason.
"""

import importlib
import re
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

from scarab.case import PRECISION_NAMES
from scarab.codenames import GROUP, NATIVE, distribution, entry_points, is_home
from scarab.errors import NotSupportedError

NAME_PATTERN = re.compile(r"^[a-z][a-z0-9_]{0,31}\Z")
NAME_RULE = "1-32 characters: a lowercase letter, then lowercase letters, digits or '_'"
RESERVED = ("exact", "equilibrium", "sweep", "vtk")  # what a comparison's checks and folders call other things


@dataclass(frozen=True)
class Code:
    """A code Scarab can run: what an entry point of `scarab.codes` gives. `name` is the
    entry point's (the `--codes` item, the run folder DIR/<name>, and the case's
    `[tolerances.<name>]` table, which overrides the shared tolerances for this code alone);
    the adapter is `module`'s attribute `adapter`, called with no arguments (a class or
    factory returning a `scarab.adapters.base.Adapter`), imported on first use so that a
    native run loads no templates; `executable` is the program it needs on PATH (None:
    none), without which it is not available; `precisions` are the names of
    scarab.case.PRECISION_NAMES it computes in."""

    name: str
    module: str
    adapter: str
    executable: str = None
    precisions: tuple = ("double",)

    def make_adapter(self):
        """A new instance of the code's adapter."""
        return getattr(importlib.import_module(self.module), self.adapter)()


# Scarab's own codes, registered in its pyproject.toml like anyone's
NATIVE_CODE = Code(NATIVE, "scarab.adapters.base", "NativeAdapter")
YADE = Code("yade", "scarab.adapters.yade", "YadeAdapter", "yade", PRECISION_NAMES)
LIGGGHTS = Code("liggghts", "scarab.adapters.liggghts", "LiggghtsAdapter", "liggghts")
LAMMPS = Code("lammps", "scarab.adapters.lammps", "LammpsAdapter", "lmp")


def _is_text(value):
    return isinstance(value, str) and value != ""


def code_problem(name, code):
    """Why `code`, loaded from the entry point `name`, is no valid Code (None if it is)."""
    if not NAME_PATTERN.match(name):
        return f"the name {name!r} is not {NAME_RULE}"
    if name in RESERVED:
        return f"the name {name!r} is reserved ({', '.join(RESERVED)} are)"
    if not isinstance(code, Code):
        return f"it gives a {type(code).__name__}, not a scarab.adapters.Code"
    if code.name != name:
        return f"it gives the Code named {code.name!r}; the Code's name must be the entry point's"
    if not (_is_text(code.module) and _is_text(code.adapter)):
        return f"its module {code.module!r} and adapter {code.adapter!r} must be non-empty strings"
    if code.executable is not None and not _is_text(code.executable):
        return f"its executable {code.executable!r} must be None or a non-empty string"
    if not isinstance(code.precisions, tuple) or not code.precisions or \
            any(p not in PRECISION_NAMES for p in code.precisions):
        return f"its precisions {code.precisions!r} must be a non-empty tuple of {', '.join(PRECISION_NAMES)}"
    return None


def _origin(entry_point):
    return (f"entry point '{entry_point.name} = {entry_point.value}' (group {GROUP}) of distribution "
            f"{distribution(entry_point)}")


class Loaded(NamedTuple):
    """What loading the entry points gave: name -> Code of the usable codes, name -> origin
    (entry point and distribution), the names of Scarab's own, name -> why it was set aside,
    and every problem (one line each)."""

    codes: dict
    origins: dict
    home: set
    broken: dict
    problems: list


def _load(points):
    """The Loaded of the entry points `points`, in their order; the first of a name wins
    (scarab.codenames puts Scarab's own first)."""
    codes, origins, home, broken, problems = {}, {}, set(), {}, []
    for point in points:
        origin, ours = _origin(point), is_home(point)
        if point.name in codes:
            problems.append(f"{origin} is ignored: code {point.name!r} is already registered by {origins[point.name]}")
            continue
        try:
            code, problem = point.load(), None
        except Exception as exc:  # anything a third-party module raises on import
            if ours:  # a failure of Scarab's own is a bug: it is not set aside
                raise
            code, problem = None, f"it cannot be loaded ({type(exc).__name__}: {exc})"
        problem = problem or code_problem(point.name, code)
        if problem is not None:
            broken[point.name] = f"{origin} cannot be used: {problem}"
            problems.append(broken[point.name])
            continue
        codes[point.name], origins[point.name] = code, origin
        if ours:
            home.add(point.name)
    return Loaded(codes, origins, home, broken, problems)


class Registry(Mapping):
    """Code name -> Code of every usable registered code, the native solver first, then
    Scarab's other codes, then those of other packages (each by name), loaded on first use from `points` (default: every installed entry point of
    `scarab.codes`)."""

    def __init__(self, points=None):
        self._points = points

    @cached_property
    def _loaded(self):
        return _load(entry_points() if self._points is None else self._points)

    def __getitem__(self, name):
        return self._loaded.codes[name]

    def __iter__(self):
        return iter(self._loaded.codes)

    def __len__(self):
        return len(self._loaded.codes)

    def origin(self, name):
        """The entry point and distribution that registered the code `name`."""
        return self._loaded.origins[name]

    def is_own(self, name):
        """Whether `name` is one of Scarab's own codes."""
        return name in self._loaded.home

    @property
    def problems(self):
        """One line for each entry point set aside or ignored, and why."""
        return list(self._loaded.problems)

    def unusable(self, codes):
        """None if every name of `codes` is a usable code, else a message saying which are not
        and why: unknown, or registered but set aside (its distribution and entry point)."""
        broken = [self._loaded.broken[name] for name in codes if name in self._loaded.broken]
        unknown = [name for name in codes if name not in self and name not in self._loaded.broken]
        if not (broken or unknown):
            return None
        lines = broken
        if unknown:
            hint = "" if NATIVE in self else (f"; Scarab's own codes are not registered in the entry-point group {GROUP}: "
                                              "reinstall scarab-dem (pip install -e .) to declare them")
            lines = [f"unknown code(s) {unknown}; available: {', '.join(self) or 'none'}{hint}", *broken]
        return "; ".join(lines)


CODES = Registry()


def availability(code, case):
    """None if `code` can run `case` here, else the reason it cannot: its program is not on
    PATH, its adapter cannot be made (a third-party code) or it cannot express the case."""
    entry = CODES[code]
    if entry.executable is not None and shutil.which(entry.executable) is None:
        return f"{entry.executable} is not installed (not found on PATH)"
    try:
        get_adapter(code).check_supported(case)
    except NotSupportedError as exc:
        return str(exc)
    return None


def get_adapter(code):
    """A new adapter of the registered `code`; NotSupportedError if there is no such code, or
    a third-party code's adapter cannot be made (the message names its entry point)."""
    problem = CODES.unusable([code])
    if problem is not None:
        raise NotSupportedError(problem)
    entry = CODES[code]
    if CODES.is_own(code):
        return entry.make_adapter()
    try:
        return entry.make_adapter()
    except Exception as exc:  # anything a third-party module raises
        raise NotSupportedError(f"the adapter {entry.module}:{entry.adapter} of code {code!r} ({CODES.origin(code)}) "
                                f"cannot be made: {type(exc).__name__}: {exc}") from None
