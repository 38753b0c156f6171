"""MPI runs (2 ranks): a k-path split over ranks equals the serial run; one distributed PETSc matrix.

Launches ``mpiexec -n 2`` (Open MPI as root needs the two ALLOW_RUN_AS_ROOT
variables; ``--oversubscribe`` lets 2 ranks run on a busy or 1-core machine).
Small slabs keep each launch to a few seconds.
"""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from slabmodes.assembly import Slab
from slabmodes.solvers import solve, solve_path
from slabmodes.lattice import surface_path

pytestmark = pytest.mark.mpi

MPIEXEC = shutil.which("mpiexec")
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1",
           OPENBLAS_NUM_THREADS="1")


def _mpirun(args, tmp_path, timeout=240):
    if MPIEXEC is None:
        pytest.skip("mpiexec not installed (openmpi-bin)")
    pytest.importorskip("mpi4py")
    cmd = [MPIEXEC, "-n", "2", "--oversubscribe", *args]
    done = subprocess.run(cmd, cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def test_two_ranks_split_a_path_and_equal_the_serial_run(tmp_path):
    out = tmp_path / "bands.npz"
    _mpirun([sys.executable, "-m", "slabmodes.cli", "path", "--layers", "30", "--points", "9", "--window", "138.5",
             "145.4", "--backend", "scipy", "--quiet", "-o", str(out)], tmp_path)
    got = np.load(out)
    slab = Slab(30).finalized()
    ref = solve_path(slab, surface_path("Γ̄-X̄", n_points=9), (138.5, 145.4), backend="dense", comm=None)
    np.testing.assert_array_equal(got["certified_counts"], ref.certified_counts)
    np.testing.assert_array_equal(got["k_index"], ref.k_index)
    # Same modes in the same k order; 1e-10 is the sparse-vs-dense agreement bound of the issue.
    np.testing.assert_allclose(got["frequencies_hz"], ref.frequencies_hz, rtol=1e-10)
    meta = json.loads(str(got["metadata_json"]))
    assert meta["backend"] == "scipy" and meta["layers"] == 30


def test_stream_lines_from_both_ranks_cover_every_k_point(tmp_path):
    done = _mpirun([sys.executable, "-m", "slabmodes.cli", "path", "--layers", "20", "--points", "6", "--window",
                    "60", "80", "--backend", "scipy", "--quiet", "--stream", "--no-weights"], tmp_path)
    lines = [json.loads(s) for s in done.stdout.splitlines() if s.startswith("{")]
    assert sorted(r["k_index"] for r in lines) == list(range(6))


def test_one_distributed_petsc_matrix_across_two_ranks(tmp_path):
    pytest.importorskip("petsc4py")
    pytest.importorskip("slepc4py")
    script = tmp_path / "distributed.py"
    script.write_text(
        "import json, numpy as np\n"
        "from petsc4py import PETSc\n"
        "from slabmodes.assembly import Slab\n"
        "from slabmodes.solvers._distributed import solve_distributed\n"
        "m = solve_distributed(Slab(50, 'free', 'wall').finalized(), [1.9, 0.0], (138.5, 145.4))\n"
        "if PETSc.COMM_WORLD.getRank() == 0:\n"
        "    print(json.dumps({'f': m.frequencies_hz.tolist(), 'count': m.certified_count,\n"
        "                      'res': m.residuals.tolist(), 'ranks': m.info['ranks']}))\n")
    done = _mpirun([sys.executable, str(script)], tmp_path)
    got = json.loads(done.stdout.strip().splitlines()[-1])
    ref = solve(Slab(50, "free", "wall").finalized(), [1.9, 0.0], (138.5, 145.4), backend="dense")
    assert got["ranks"] == 2
    assert got["count"] == len(ref) == len(got["f"])
    np.testing.assert_allclose(got["f"], ref.frequencies_hz, rtol=1e-10)
    assert max(got["res"]) < 1e-12


def test_local_mpi_defaults_only_for_one_node():
    from slabmodes._mpi import local_mpi_defaults

    one_node = {"OMPI_COMM_WORLD_SIZE": "2", "OMPI_COMM_WORLD_LOCAL_SIZE": "2"}
    assert local_mpi_defaults(one_node) and one_node["OMPI_MCA_pml"] == "ob1"
    two_nodes = {"OMPI_COMM_WORLD_SIZE": "4", "OMPI_COMM_WORLD_LOCAL_SIZE": "2"}
    assert not local_mpi_defaults(two_nodes) and "OMPI_MCA_pml" not in two_nodes
    chosen = {"OMPI_COMM_WORLD_SIZE": "2", "OMPI_COMM_WORLD_LOCAL_SIZE": "2", "OMPI_MCA_pml": "ucx"}
    assert not local_mpi_defaults(chosen) and chosen["OMPI_MCA_pml"] == "ucx"
    slurm = {"SLURM_NTASKS": "8"}
    assert not local_mpi_defaults(slurm) and "OMPI_MCA_pml" not in slurm
    singleton = {}
    assert local_mpi_defaults(singleton) and singleton["OMPI_MCA_pml"] == "ob1"
