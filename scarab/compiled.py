"""The compiled kernel (scarab/_kernel.c) loaded through ctypes, or None where it is not
built: the leapfrog step (used by scarab.stepping), the cell-list pair search (used by
scarab.neighbours) and FIRE energy minimisation (scarab/_fire.c, used by scarab.fire)."""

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
    lib.scarab_carry.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                 ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    lib.scarab_directions.restype = None
    lib.scarab_directions.argtypes = [ctypes.c_void_p]
    lib.scarab_pairs.restype = ctypes.c_int64
    lib.scarab_pairs.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, ctypes.c_int64, ctypes.c_void_p,
                                 ctypes.c_int64]
    for layout in (lib.scarab_scene_layout, lib.scarab_fire_layout):
        layout.restype = ctypes.c_int64
        layout.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p]
    lib.scarab_fire.restype = ctypes.c_int64
    lib.scarab_fire.argtypes = [ctypes.c_void_p]
    return lib


LIBRARY = _library()


def struct_layout(function):
    """(sizeof, [(field name, offset, size)]) in bytes of a C struct as the library was compiled,
    from its layout function (scarab_scene_layout: KernelState; scarab_fire_layout: Fire)."""
    capacity = 128
    names, numbers, count = (ctypes.c_char_p * capacity)(), (ctypes.c_int64 * (2 * capacity))(), ctypes.c_int64()
    size = function(names, numbers, capacity, ctypes.byref(count))
    return size, [(names[f].decode(), numbers[2 * f], numbers[2 * f + 1]) for f in range(min(count.value, capacity))]


def check_layout(structure, layout, c_struct):
    """Raise RuntimeError unless the ctypes `structure` has the fields, in order, offsets,
    sizes and total size of `layout` (struct_layout's, of the C struct named `c_struct`)."""
    size, fields = layout
    mirror = [(name, getattr(structure, name).offset, getattr(structure, name).size) for name, _ in structure._fields_]
    if mirror == fields and ctypes.sizeof(structure) == size:
        return
    differ = next((f"{theirs} in C against {mine} in ctypes" for mine, theirs in zip(mirror, fields)
                   if mine != theirs), f"{len(fields)} fields in C against {len(mirror)} in ctypes")
    raise RuntimeError(f"the ctypes mirror {structure.__name__} ({structure.__module__}) does not match the C struct "
                       f"{c_struct}: field (name, offset, size) {differ}; sizes {size} (C) and "
                       f"{ctypes.sizeof(structure)} (ctypes). Change both sides alike and rebuild the kernel")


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
