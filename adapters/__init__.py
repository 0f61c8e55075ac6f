"""One interface, three codes: the native solver, YADE and LIGGGHTS.

Each adapter writes a case's input into a run folder, executes its code, and
reads the results back into the common `RunResult` form and files
(`scarab.results`). `run_case(case, code, folder)` treats all codes alike.
"""

from .base import CODES, availability, get_adapter, run_case

__all__ = ["CODES", "availability", "get_adapter", "run_case"]
