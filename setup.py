"""Build of the compiled step kernel; all other metadata is in pyproject.toml.

scarab/_kernel.c (with scarab/_fire.c) is built twice: scarab._kernel for the baseline of the processor family
(x86-64: SSE2), which every machine runs, and, where the compiler takes the flags,
scarab._kernel_v4 for x86-64-v4 (AVX-512: the pair loop runs 8 pairs a SIMD instruction,
with hardware gathers of the balls' data). scarab/compiled.py loads the second only where
the processor has those instructions (scarab_runs_v4)."""

import os
import tempfile

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

SOURCES = ["scarab/_kernel.c", "scarab/_fire.c"]  # the step kernel; FIRE energy minimisation
BASE = ["-O3", "-fno-math-errno", "-fopenmp"]  # OpenMP: threads over the contacts
# no fused multiply-adds in either build: the kernel's arithmetic is the NumPy reference's
# (to round-off), and the two builds give the same numbers
NO_FMA = "-ffp-contract=off"
# GCC's generic tuning loads a SIMD gather lane by lane; the hardware gathers are faster here
WIDE = ["-march=x86-64-v4", "-mtune-ctrl=use_gather", "-DKERNEL_MODULE=_kernel_v4"]


class BuildKernel(build_ext):
    """build_ext that adds NO_FMA where the compiler takes it and builds the x86-64-v4
    library only where the compiler takes its flags (elsewhere the baseline one is all)."""

    def build_extensions(self):
        no_fma = [NO_FMA] if self._accepts([NO_FMA]) else []
        wide_ok = self._accepts(WIDE[:2])
        self.extensions = [e for e in self.extensions if wide_ok or not e.name.endswith("_v4")]
        for extension in self.extensions:
            extension.extra_compile_args = extension.extra_compile_args + no_fma
        super().build_extensions()

    def _accepts(self, flags):
        with tempfile.TemporaryDirectory() as folder:
            source = os.path.join(folder, "probe.c")
            with open(source, "w") as f:
                f.write("int main(void) { return 0; }\n")
            try:
                self.compiler.compile([source], output_dir=folder, extra_postargs=flags + ["-Werror"])
            except Exception:
                return False
        return True


setup(ext_modules=[
    Extension("scarab._kernel", SOURCES, extra_compile_args=BASE, extra_link_args=["-fopenmp"],
              depends=["scarab/_layout.h"]),
    Extension("scarab._kernel_v4", SOURCES, extra_compile_args=BASE + WIDE, extra_link_args=["-fopenmp"],
              depends=["scarab/_layout.h"]),
], cmdclass={"build_ext": BuildKernel})
