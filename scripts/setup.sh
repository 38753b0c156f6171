#!/bin/sh
# One-command setup of slabmodes on Debian bookworm (run as root from the repository root).
# Idempotent: a second run only checks what is already there.
set -eu
cd "$(dirname "$0")/.."

# libopenblas0-pthread: Debian's BLAS/LAPACK alternatives then point PETSc, MUMPS and SLEPc at OpenBLAS
# instead of the reference BLAS (finite-sample factorizations 2.6x faster, same results; numpy and scipy
# in the venv keep their own bundled OpenBLAS). gcc builds the sector kernels (slabmodes/solvers/_ckernels.c) at install.
# The finite-box solver calls MUMPS 5.5 (libmumps-5.5, a petsc4py dependency) directly with a METIS ordering
# from pymetis (a wheel, installed by pip from pyproject.toml below).
PKGS="gcc python3-venv python3-petsc4py python3-slepc4py python3-mpi4py python3-petsc4py-real python3-slepc4py-real libosmesa6 openmpi-bin libopenblas0-pthread"
missing=""
for p in $PKGS; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
    echo "setup: installing Debian packages:$missing"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing
fi

# Debian ships PETSc/SLEPc in real and complex builds; petsc4py finds its build through
# these alternatives links, so point them at the real-scalar variant (docs/model.md §7).
PETSC_REAL=/usr/lib/petscdir/petsc3.18/x86_64-linux-gnu-real
SLEPC_REAL=/usr/lib/slepcdir/slepc3.18/x86_64-linux-gnu-real
if [ "$(readlink -f /usr/lib/petsc)" != "$(readlink -f $PETSC_REAL)" ]; then
    update-alternatives --install /usr/lib/petsc petsc "$PETSC_REAL" 100
    update-alternatives --set petsc "$PETSC_REAL"
fi
if [ "$(readlink -f /usr/lib/slepc)" != "$(readlink -f $SLEPC_REAL)" ]; then
    update-alternatives --install /usr/lib/slepc slepc "$SLEPC_REAL" 100
    update-alternatives --set slepc "$SLEPC_REAL"
fi

# The python3 first on PATH may be another interpreter that cannot see Debian's petsc4py.
if [ ! -x .venv/bin/python ]; then
    /usr/bin/python3 -m venv --system-site-packages .venv
fi
stamp=.venv/.slabmodes-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] || [ setup.py -nt "$stamp" ] \
        || [ slabmodes/solvers/_ckernels.c -nt "$stamp" ]; then
    # (builds the sector engine's C kernels, slabmodes/solvers/_ckernels.c, into the package folder)
    # (compat: a path entry instead of an import-hook finder, 10 ms less at every start-up)
    .venv/bin/pip install -q --disable-pip-version-check -e '.[dev]' --config-settings editable_mode=compat
    touch "$stamp"
fi
.venv/bin/python -c "import slabmodes, petsc4py.PETSc, slepc4py.SLEPc; print('setup: slabmodes', slabmodes.__version__, 'with PETSc/SLEPc', petsc4py.__version__)"
# The compiled sector kernels were built by the install above (gcc is in PKGS); without a compiler the
# sector engine solves each symmetry sector by LAPACK.
.venv/bin/python -c "from slabmodes.solvers._native import library; print('setup: C kernels', 'built' if library() else 'not built (LAPACK per sector)')"
