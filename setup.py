"""Build of the compiled step kernel; all other metadata is in pyproject.toml."""

from setuptools import Extension, setup

setup(ext_modules=[Extension(
    "scarab._kernel", ["scarab/_kernel.c"],
    extra_compile_args=["-O3", "-fno-math-errno", "-fopenmp"],  # OpenMP: threads over the contacts
    extra_link_args=["-fopenmp"],
)])
