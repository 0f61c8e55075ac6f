"""What a ParaView frame costs to write: one 1e5-ball frame (positions, radius, velocity,
spin, id) as VTU with pyevtk and with meshio (binary, uncompressed and zlib), the median of
`--repeats` writes. Figures, not a test; the README's "Choices" quotes them.

    pip install pyevtk && python benchmarks/vtk_writers.py [--balls 100000] [--repeats 15]
"""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import meshio
import numpy as np
from pyevtk.hl import pointsToVTK


def median_seconds(write, repeats):
    write()  # warm up
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        write()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--balls", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    n = args.balls
    x, v, w = (rng.random((n, 3)) for _ in range(3))
    radius, ids = rng.random(n), np.arange(1, n + 1, dtype=np.int64)
    folder = Path(tempfile.mkdtemp())

    def by_component(a):
        return tuple(np.ascontiguousarray(a[:, k]) for k in range(3))

    def pyevtk():
        pointsToVTK(str(folder / "pyevtk"), *by_component(x),
                    data={"radius": radius, "velocity": by_component(v), "spin": by_component(w), "id": ids})
        return folder / "pyevtk.vtu"

    def with_meshio(compression):
        def write():
            path = folder / f"meshio_{compression}.vtu"
            mesh = meshio.Mesh(x, [("vertex", np.arange(n).reshape(-1, 1))],
                               point_data={"radius": radius, "velocity": v, "spin": w, "id": ids})
            meshio.write(path, mesh, binary=True, compression=compression)
            return path
        return write

    for name, write in (("pyevtk", pyevtk), ("meshio", with_meshio(None)), ("meshio zlib", with_meshio("zlib"))):
        seconds = median_seconds(write, args.repeats)
        print(f"{name:12s} {1e3 * seconds:7.1f} ms  {write().stat().st_size / 1e6:5.1f} MB")


if __name__ == "__main__":
    main()
