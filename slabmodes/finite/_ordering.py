"""Fill-reducing elimination orders of box matrices: METIS nested dissection on the compressed graph (private).

Rows of H with identical sparsity patterns (the six components of a bead; the columns of one
orbit in a symmetry sector) are one supervariable: METIS orders the graph of supervariables
(six times smaller) and every supervariable's rows are eliminated together.  On the 20 736-DOF
box this order needs 7.6 Gflop against PORD's 8.4 and its analysis takes 0.1 s against PORD's
0.6 s (BENCHMARKS.md, "Finite samples").
"""
from __future__ import annotations

import numpy as np

__all__ = ["metis_available", "nested_dissection"]


def metis_available() -> bool:
    """Whether pymetis (METIS 5) is installed."""
    try:
        import pymetis  # noqa: F401
    except ImportError:
        return False
    return True


def supervariables(H) -> np.ndarray:
    """Label of every row's sparsity pattern, shape=(n,) (equal labels: identical patterns)."""
    pattern = H.tocsr().copy()
    pattern.data[:] = 1.0
    # Two random projections of the pattern: equal sets give bit-identical sums (same sorted order).
    weights = np.random.default_rng(0).random((H.shape[1], 2))
    keys = pattern @ weights
    _, labels = np.unique(keys, axis=0, return_inverse=True)
    return labels.ravel()


def nested_dissection(H, groups=None) -> np.ndarray:
    """METIS nested-dissection elimination order of symmetric ``H``, shape=(n,) (0-based, ``order[k]``
    is eliminated k-th).

    Parameters
    ----------
    H : scipy.sparse matrix, shape=(n, n)
    groups : ndarray of int, shape=(n,), optional
        Rows eliminated together (a bead's six components, an orbit's columns in a sector); default:
        rows with identical sparsity patterns (:func:`supervariables`).  Exact zeros inside 6 x 6 bond
        blocks make a bead's rows differ in pattern, so the caller's grouping is the faster one
        (METIS on 20 736 rows: 1.0 s; on their 3 456 beads: 0.1 s).
    """
    import pymetis
    import scipy.sparse as sp

    labels = supervariables(H) if groups is None else np.unique(np.asarray(groups), return_inverse=True)[1].ravel()
    n_groups = int(labels.max()) + 1 if labels.size else 0
    S = sp.csr_matrix((np.ones(len(labels)), (np.arange(len(labels)), labels)), shape=(len(labels), n_groups))
    pattern = abs(sp.csr_matrix(H))
    G = (S.T @ pattern @ S).tocsr()
    G.setdiag(0)
    G.eliminate_zeros()
    perm, _ = pymetis.nested_dissection(pymetis.CSRAdjacency(G.indptr.astype(np.int32),
                                                             G.indices.astype(np.int32)))
    rank = np.empty(n_groups, dtype=np.int64)
    rank[np.asarray(perm)] = np.arange(n_groups)
    return np.argsort(rank[labels], kind="stable")
