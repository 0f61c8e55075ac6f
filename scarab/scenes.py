"""TOML text of common scene parts, for benchmarks and tests that write cases on the fly
(case files stay the one input format: these only write it)."""


def open_box_walls(side):
    """[[walls]] of an open-topped square box: a floor at z = 0 and side walls at x = 0,
    x = side, y = 0 and y = side (m), every normal pointing into the box."""
    s = repr(float(side))
    return f"""[[walls]]
name = "floor"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
[[walls]]
name = "x0"
points = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
[[walls]]
name = "x1"
points = [[{s}, 0.0, 0.0], [{s}, 0.0, 1.0], [{s}, 1.0, 0.0]]
[[walls]]
name = "y0"
points = [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
[[walls]]
name = "y1"
points = [[0.0, {s}, 0.0], [1.0, {s}, 0.0], [0.0, {s}, 1.0]]
"""
