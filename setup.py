"""The package's one compiled piece: the sector engine's banded kernels (slabmodes/solvers/_ckernels.c).

Everything else is in pyproject.toml.  The extension is optional: on a machine without a C compiler
the install succeeds and the sector engine solves each symmetry sector by LAPACK instead.  Built
here, at install time, into the package folder (``pip install -e .`` builds it in place): nothing is
compiled when slabmodes runs, and nothing is loaded from a folder other than the package's own.
"""
from setuptools import Extension, setup

# -ffp-contract=off, -fno-fast-math: no FMA contraction, IEEE arithmetic in the written order.
CFLAGS = ["-O3", "-ffp-contract=off", "-fno-fast-math", "-std=c99"]

setup(ext_modules=[Extension("slabmodes.solvers._ckernels", ["slabmodes/solvers/_ckernels.c"],
                             define_macros=[("SLABMODES_EXTENSION", "1")], extra_compile_args=CFLAGS,
                             libraries=["m"], optional=True)])
