"""Factorisation of a sparse symmetric positive definite matrix, ``b ↦ A⁻¹ b``.

The shift-invert eigensolvers of :mod:`spec2shape.spectral.eigs` factor ``K - σ M`` once and
then solve with it at every Krylov step. CHOLMOD's supernodal Cholesky (through the optional
``cholespy`` package) is used when importable; otherwise SuperLU with the COLAMD column
ordering, the fastest SuperLU ordering on FEM pencils (``docs/benchmarks.md``, "Eigensolver
design measurements").
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

__all__ = ["factorize_spd"]

logger = logging.getLogger(__name__)


def _cholmod_solver(a: sp.spmatrix) -> Callable[[np.ndarray], np.ndarray] | None:
    """CHOLMOD factorisation via ``cholespy``; None when unavailable or not SPD."""
    try:
        import cholespy
    except ImportError:
        return None
    csr = sp.csr_matrix(a)
    csr.sum_duplicates()
    csr.sort_indices()
    n = csr.shape[0]
    if n > np.iinfo(np.int32).max or csr.nnz > np.iinfo(np.int32).max:
        return None
    try:
        solver = cholespy.CholeskySolverD(
            n,
            csr.indptr.astype(np.int32),
            csr.indices.astype(np.int32),
            csr.data.astype(np.float64),
            cholespy.MatrixType.CSR,
        )
    except ValueError as err:  # raised when the matrix is not positive definite
        logger.warning("CHOLMOD factorisation failed (%s); falling back to SuperLU.", err)
        return None

    def solve(b: np.ndarray) -> np.ndarray:
        b = np.ascontiguousarray(b, dtype=np.float64)
        x = np.empty_like(b)
        solver.solve(b, x)
        return x

    return solve


def factorize_spd(a: sp.spmatrix, backend: str = "auto") -> Callable[[np.ndarray], np.ndarray]:
    """Return ``b ↦ a⁻¹ b`` for a sparse symmetric positive definite matrix.

    Parameters
    ----------
    a : scipy.sparse matrix, shape (N, N)
    backend : {"auto", "cholmod", "superlu"}
        ``"auto"`` uses CHOLMOD when ``cholespy`` is installed, else SuperLU (COLAMD).

    Returns
    -------
    solve : callable
        Maps an (N,) or (N, r) float64 array to the solution of the same shape.
    """
    if backend not in ("auto", "cholmod", "superlu"):
        raise ValueError(f"backend must be 'auto', 'cholmod' or 'superlu', got {backend!r}.")
    if backend in ("auto", "cholmod"):
        solve = _cholmod_solver(a)
        if solve is not None:
            return solve
        if backend == "cholmod":
            raise ValueError(
                "backend='cholmod' needs the optional package cholespy (pip install cholespy) "
                "and a positive definite matrix; use backend='superlu' otherwise."
            )
    return sla.splu(sp.csc_matrix(a), permc_spec="COLAMD").solve
