"""The native ensemble of a case judged by statistics: its natural variability.

Member k is the case with a round-off-level change seeded by k (the case's [statistics]
perturbation): every ball's initial position moved by 1e-12 of its radius along a normal
random vector, or the balls numbered in a random order (`scarab.transform.relabelled`:
the native solver then sums each ball's forces in another order). A chaotic run (a pour)
amplifies either into a different packing of the same physics; the spread of each bulk
measure over the members is what a peer's value is judged against (scarab.bulk). Members
run through `scarab.executors` (local processes, or a dask cluster), each into
OUT/member_<k>/, and each worker returns only the member's bulk measures.
"""

import dataclasses
import os
from pathlib import Path

import numpy as np

from .bulk import measure
from .executors import executor
from .transform import relabelled

POSITION_JITTER = 1e-12  # of a ball's radius: member k's initial displacement


def member_case(case, k):
    """Member `k` (>= 0) of the ensemble of `case` (its Statistics' perturbation)."""
    rng = np.random.default_rng(k)
    if case.statistics.perturbation == "relabel":
        return relabelled(case, rng.permutation(case.n_balls) + 1, name=case.name)
    positions = case.positions + POSITION_JITTER * case.radii[:, None] * rng.standard_normal(case.positions.shape)
    positions.setflags(write=False)
    return dataclasses.replace(case, positions=positions)


def _run_member(case, k, folder, overwrite):
    """In a worker: run member k natively into `folder`; return (k, its BulkMeasures, run.json's info)."""
    from scarab.adapters import run_case

    member = member_case(case, k)
    result = run_case(member, "scarab", folder, overwrite=overwrite)
    return k, measure(member, result, case.statistics), result.info


def run_ensemble(case, out, scheduler=None, workers=None, overwrite=False, progress=print, first=0):
    """The BulkMeasures of the members first, first + 1, ... of `case`'s ensemble (as many as
    its Statistics asks, in member order), run into OUT/member_<k>/ on local processes
    (`workers`, default one per core) or on the dask cluster at `scheduler`."""
    out, members = Path(out), range(first, first + case.statistics.ensemble)
    with executor(scheduler, workers or min(len(members), os.cpu_count() or 1)) as pool:
        futures = [pool.submit(_run_member, case, k, str(out / f"member_{k:03d}"), overwrite) for k in members]
        measures = []
        for future in futures:
            k, bulk, info = future.result()
            measures.append(bulk)
            progress(f"  ensemble member {k}: {info.get('steps')} steps in {info.get('wall_clock_s', 0.0):.1f} s")
    return measures
