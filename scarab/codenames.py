"""The entry-point group through which codes register with Scarab, and the names in it.

Every code Scarab runs, its own included, is an entry point of the group `scarab.codes`
(pyproject.toml's `[project.entry-points."scarab.codes"]`): its name is the code's name, its
value the `scarab.adapters.Code` to load (`scarab.adapters.registry` loads them). Listing
the names imports nothing, so that the case model below the adapters can know them: a case's
`[tolerances.NAME]` is valid for every registered NAME.
"""

import importlib.metadata
import re
from functools import cache

GROUP = "scarab.codes"
NATIVE = "scarab"  # the native solver's name: the shared [tolerances] are its own
HOME = "scarab-dem"  # the distribution of the built-in codes; its names win a clash
OWN_ORDER = (NATIVE, "yade", "liggghts", "lammps")  # how Scarab's own codes are listed


@cache
def entry_points():
    """Every installed entry point of GROUP (each distribution once), in the order codes are
    listed: Scarab's own in OWN_ORDER, then the others by name."""
    def rank(ep):
        own = is_home(ep) and ep.name in OWN_ORDER
        return (not own, OWN_ORDER.index(ep.name) if own else 0, ep.name)

    return tuple(sorted(importlib.metadata.entry_points(group=GROUP), key=rank))


def is_home(entry_point):
    """Whether `entry_point` is one of Scarab's own (declared by the HOME distribution)."""
    return re.sub(r"[-_.]+", "-", distribution(entry_point)).lower() == HOME


def distribution(entry_point):
    """The name of the distribution that declares `entry_point` ("unknown" if none)."""
    dist = getattr(entry_point, "dist", None)
    return dist.metadata["Name"] if dist is not None else "unknown"


def peer_names():
    """The registered codes other than the native solver, in order: the codes a case can give
    tolerances of their own."""
    return tuple(dict.fromkeys(ep.name for ep in entry_points() if ep.name != NATIVE))
