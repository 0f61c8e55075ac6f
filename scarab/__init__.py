"""Scarab: a vectorised discrete element method (DEM) solver and a harness for
verifying DEM codes (YADE, LIGGGHTS) against each other and exact references.

After Solodyankin, Tkach, Shashenko (2003): spheres, fixed planar walls, linear
contact springs, leapfrog integration and an energy balance. SI units throughout.

As a library (README.md, "Python API"):

    import scarab
    case = scarab.load_case("reference_cases/paper_50_balls.toml")
    run = scarab.run(case, code="yade", out="runs/paper_yade")   # a Run: DataFrames and run.json
    comparison, exit_code = scarab.compare(case, out="runs/paper")
    comparison.checks_table()                                     # the verdict as a DataFrame

These names load their modules on first use, so that `import scarab` stays cheap.
"""

from .version import __version__

API = ("load_case", "run", "read_run", "compare", "Run")
__all__ = ["__version__", *API]


def __getattr__(name):
    if name in API:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'scarab' has no attribute {name!r}")
