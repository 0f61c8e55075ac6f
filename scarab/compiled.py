"""The compiled kernel (scarab/_kernel.c) loaded through ctypes, or None where it is not
built: the leapfrog step (used by scarab.stepping) and the cell-list pair search (used by
scarab.neighbours)."""

import ctypes
import importlib.util
import os

import numpy as np


def _load(name):
    spec = importlib.util.find_spec(name)
    return None if spec is None or spec.origin is None else ctypes.CDLL(spec.origin)


def _library():
    """The baseline build, or the x86-64-v4 one (AVX-512, setup.py) where it is built and
    this processor runs it, unless SCARAB_BASELINE_KERNEL is set (to time or test the
    baseline build on such a processor)."""
    lib = _load("scarab._kernel")
    if lib is None:
        return None
    lib.scarab_runs_v4.restype = ctypes.c_int64
    if lib.scarab_runs_v4() and not os.environ.get("SCARAB_BASELINE_KERNEL"):
        lib = _load("scarab._kernel_v4") or lib
    lib.scarab_step.restype = ctypes.c_int64
    lib.scarab_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
    lib.scarab_forces.restype = None
    lib.scarab_forces.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int64]
    lib.scarab_partition.restype = ctypes.c_int64
    lib.scarab_partition.argtypes = [ctypes.c_void_p]
    lib.scarab_carry.restype = None
    lib.scarab_carry.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p,
                                 ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p]
    lib.scarab_directions.restype = None
    lib.scarab_directions.argtypes = [ctypes.c_void_p]
    lib.scarab_pairs.restype = ctypes.c_int64
    lib.scarab_pairs.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, ctypes.c_int64, ctypes.c_void_p,
                                 ctypes.c_int64]
    lib.scarab_scene_layout.restype = ctypes.c_int64
    lib.scarab_scene_layout.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p]
    return lib


LIBRARY = _library()


def scene_layout(library):
    """(sizeof(KernelState), [(field name, offset, size)]) of the C struct KernelState as the library was
    compiled (scarab_scene_layout), in bytes."""
    capacity = 128
    names, numbers, count = (ctypes.c_char_p * capacity)(), (ctypes.c_int64 * (2 * capacity))(), ctypes.c_int64()
    size = library.scarab_scene_layout(names, numbers, capacity, ctypes.byref(count))
    return size, [(names[f].decode(), numbers[2 * f], numbers[2 * f + 1]) for f in range(min(count.value, capacity))]


def cell_list_pairs(points, reach, pad):
    """Index pairs (i < j) of points ((n, 3), m) with |x_j - x_i| < reach_i + reach_j + pad
    (reach: (n,), m; pad: m), sorted by i then j, from the compiled cell list. The output
    has a fixed capacity (6 pairs a point to start with); when the kernel reports more
    pairs than fit, it runs once more with room for all."""
    points = np.ascontiguousarray(points, dtype=float)
    reach = np.ascontiguousarray(reach, dtype=float)
    n = len(points)
    capacity = 6 * n + 16
    while True:
        out = np.empty((capacity, 2), dtype=np.int64)
        found = LIBRARY.scarab_pairs(points.ctypes.data, reach.ctypes.data, float(pad), n, out.ctypes.data, capacity)
        if found < 0:
            raise MemoryError(f"the cell list of {n} points could not allocate its working arrays")
        if found <= capacity:
            return out[:found]
        capacity = found
