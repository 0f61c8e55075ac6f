"""One interface for every code: the native solver, YADE, LIGGGHTS and any a package
registers through the entry-point group `scarab.codes` (`Code`, `scarab.adapters.registry`).

Each adapter writes a case's input into a run folder, executes its code, and
reads the results back into the common `RunResult` form and files
(`scarab.results`). `run_case(case, code, folder)` treats all codes alike.
"""

from .base import run_case
from .registry import CODES, Code, availability, get_adapter

__all__ = ["CODES", "Code", "availability", "get_adapter", "run_case"]
