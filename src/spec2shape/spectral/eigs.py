"""Smallest eigenpairs of the generalised symmetric problem ``K φ = λ M φ``.

Shift-invert: with a shift ``σ < 0`` the operator ``A = (K - σ M)⁻¹ M`` maps the smallest
eigenvalues ``λ ≥ 0`` of the pencil to its largest, well separated eigenvalues
``μ = 1 / (λ - σ)``. ``K - σ M`` is symmetric positive definite (``K`` is positive
semi-definite and ``M`` positive definite), so it is factored once (:func:`factorize_spd`,
:mod:`spec2shape.spectral.factorization`); every Krylov step then costs a pair of triangular
solves. Two Krylov solvers share the factorisation:

* the block Krylov–Schur method of :func:`block_shift_invert` (default for
  ``N ≥ BLOCK_MIN_DOFS``): blocks of ``BLOCK_SIZE`` vectors, so that each step is one
  multi-right-hand-side solve and the M-orthogonalisation against the basis is BLAS-3;
* ARPACK (:func:`scipy.sparse.linalg.eigsh`, mode 3), single-vector implicitly restarted
  Lanczos with ``ncv ≈ 5k/3``, for smaller pencils and as the fallback; pencils up to
  ``DENSE_MAX_DOFS`` are solved densely with LAPACK.

Choices. ``method="auto"`` uses the block method from ``BLOCK_MIN_DOFS`` on, since for
smaller pencils ARPACK is as fast or faster. Krylov methods can miss copies of a repeated
eigenvalue (exactly symmetric meshes: spheres, grids), so ``verify="auto"`` runs a deflated
completion pass (:func:`_complete_multiplicities`) whenever the first pass may have missed one.
With ``nullspace=`` (the constants, passed by ``mesh_spectrum``) K's null space is excluded:
the block method runs on its M-orthogonal complement, the others solve for ``n + p`` and drop
the zeros. The block method's own choices are in :mod:`spec2shape.spectral.block_krylov`; the
timings and A/B runs behind every choice are in ``docs/benchmarks.md`` ("Eigensolver design
measurements").
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from spec2shape.errors import InputError
from spec2shape.spectral import block_krylov
from spec2shape.spectral.block_krylov import BlockNoConvergence, block_shift_invert
from spec2shape.spectral.factorization import factorize_spd

__all__ = ["smallest_eigenpairs", "factorize_spd"]

logger = logging.getLogger(__name__)

# Consecutive eigenvalues closer than this (relative) count as one repeated eigenvalue.
REPEATED_RTOL = 1e-8

# ARPACK tolerance of the cheap first probe of the deflated check.
PROBE_RTOL = 1e-4

# Pencils up to this size (and requests for all N eigenpairs, which ARPACK cannot do) are
# solved densely with LAPACK.
DENSE_MAX_DOFS = 600

# Largest relative ‖K z‖ / (‖K‖₁ ‖z‖) accepted for a given null-space vector z.
NULLSPACE_RTOL = 1e-10
# The pencil size from which method="auto" prefers the block method to ARPACK.
BLOCK_MIN_DOFS = 5000


def smallest_eigenpairs(
    K: sp.spmatrix,
    M: sp.spmatrix,
    n: int,
    *,
    shift: float = -0.1,
    ncv: int | None = None,
    tol: float = 0.0,
    max_retries: int = 3,
    backend: str = "auto",
    seed: int = 0,
    verify: bool | str = "auto",
    method: str = "auto",
    nullspace: np.ndarray | None = None,
    start: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The ``n`` smallest eigenpairs of ``K φ = λ M φ`` by shift-invert Krylov iteration.

    Parameters
    ----------
    K : scipy.sparse matrix, float64, shape (N, N)
        Symmetric positive semi-definite (stiffness).
    M : scipy.sparse matrix, float64, shape (N, N)
        Symmetric positive definite (mass).
    n : int
        Number of eigenpairs, ``1 ≤ n ≤ N``.
    shift : float
        Negative, dimensionless. The shift is ``σ = shift / (1ᵀ M 1)``, i.e. relative to the
        inverse total measure (area), which is the scale of the low spectrum of a Laplacian,
        so the result does not depend on the mesh's length unit.
    ncv : int, optional
        ARPACK Lanczos basis size; default ``min(N, max(5 n / 3 + 1, 20))`` (module notes).
    tol : float
        Relative residual tolerance ``‖A x - μ x‖_M ≤ tol μ`` of the Ritz pairs ``(μ, x)`` of
        ``A = (K - σ M)⁻¹ M``. 0 means machine precision for ARPACK and ``BLOCK_RTOL`` for
        the block method (eigenvalue errors are of the order of the squared residual).
    max_retries : int
        On ``ArpackNoConvergence`` the ARPACK solve is retried this many times, each time
        doubling ``ncv`` and ``maxiter`` and moving the shift ten times further from zero.
    backend : {"auto", "cholmod", "superlu"}
        Factorisation of ``K - σ M``, see :func:`factorize_spd`.
    seed : int
        Seed of the deterministic starting vectors.
    verify : bool or "auto"
        Run a deflated second pass that recovers copies of repeated eigenvalues missed by
        the first (see :func:`_complete_multiplicities`). ``"auto"`` does so only when the
        first pass may have missed one: for ARPACK when it found any repeated eigenvalue
        (relative gap below ``REPEATED_RTOL``), for the block method when it found one
        with ``BLOCK_SIZE`` or more copies (a block Krylov space holds as many copies of
        an eigenvalue as the block has columns).
    method : {"auto", "block", "arpack"}
        ``"block"``: block shift-invert Krylov–Schur (:func:`block_shift_invert`), falling
        back to ARPACK if it does not converge; ``"arpack"``: ``scipy.sparse.linalg.eigsh``.
        ``"auto"`` uses the block method for ``N ≥ BLOCK_MIN_DOFS`` (see module notes).
        Pencils with ``N ≤ DENSE_MAX_DOFS`` or ``n = N`` are always solved densely.
    nullspace : ndarray, float64, shape (N, p), optional
        A basis of the null space of ``K`` (for a Laplacian with natural boundary conditions
        on a connected domain: the constant vector, ``p = 1``). Its eigenvalue 0 is then
        excluded: the result is the ``n`` smallest eigenpairs on the M-orthogonal
        complement, i.e. the ``n`` smallest non-zero eigenvalues. The block method works on
        that complement (faster, see :func:`block_shift_invert`); the others solve for
        ``n + p`` and drop the ``p`` zeros. ``‖K z‖`` must be round-off.
    start : ndarray, float64, shape (N, r), optional
        Vectors spanning an approximation of the wanted eigenspace, e.g. the eigenvectors of
        the previous shape of a collection in correspondence (same mesh connectivity). The
        Krylov methods then start from random combinations of them (``BLOCK_SIZE`` for the
        block method, one for ARPACK) instead of random vectors; convergence tests, checks
        and fallbacks are unchanged, so only the work differs. Measured gain on ICT faces:
        ``docs/benchmarks.md`` (warm starts).

    Returns
    -------
    evals : ndarray, float64, shape (n,)
        Ascending eigenvalues (units of ``K / M``).
    evecs : ndarray, float64, shape (N, n)
        ``M``-orthonormal eigenvectors, column ``i`` for ``evals[i]``.

    Raises
    ------
    ValueError
        Shapes mismatch, ``n`` out of range, ``shift`` not negative, an unknown option or a
        ``nullspace`` that ``K`` does not annihilate.
    scipy.sparse.linalg.ArpackNoConvergence
        When all ARPACK retries fail.
    """
    N = K.shape[0]
    if K.shape != (N, N) or M.shape != (N, N):
        raise InputError(f"K and M must be square of equal shape, got {K.shape} and {M.shape}.")
    if not 1 <= n <= N:
        raise InputError(f"n must be in [1, {N}] (the number of degrees of freedom), got {n}.")
    if verify not in (True, False, "auto"):
        raise InputError(f"verify must be True, False or 'auto', got {verify!r}.")
    if method not in ("auto", "block", "arpack"):
        raise InputError(f"method must be 'auto', 'block' or 'arpack', got {method!r}.")
    if not shift < 0:
        raise InputError(f"shift must be negative (so K - σM is positive definite), got {shift}.")
    null = None if nullspace is None else _m_orthonormal_nullspace(K, M, nullspace, n)
    p = 0 if null is None else null[0].shape[1]
    if N <= DENSE_MAX_DOFS or n + p == N:
        evals, evecs = scipy.linalg.eigh(
            sp.csr_matrix(K).toarray(), sp.csr_matrix(M).toarray(), subset_by_index=(0, n + p - 1)
        )
        return evals[p:], evecs[:, p:]

    if start is not None:
        start = np.asarray(start, dtype=np.float64)
        start = start[:, None] if start.ndim == 1 else start
        if start.ndim != 2 or start.shape[0] != N or not np.isfinite(start).all():
            raise InputError(
                f"start must be a finite (N={N}, r) array (e.g. a previous shape's "
                f"eigenvectors on the same mesh), got shape {start.shape}."
            )
    sigma = shift / float(M.sum())
    rng = np.random.default_rng(seed)
    solve = factorize_spd(K - sigma * M, backend=backend)
    block = block_krylov.BLOCK_SIZE
    max_basis = block_krylov.BLOCK_BASIS_PER_EIGENPAIR * n + 4 * block
    if method == "block" or (method == "auto" and N >= BLOCK_MIN_DOFS):
        if max_basis > N:
            logger.info("Block basis (%d) exceeds N=%d; using ARPACK.", max_basis, N)
        else:
            try:
                first = (
                    None
                    if start is None
                    else start @ rng.uniform(-1.0, 1.0, (start.shape[1], block))
                )
                evals, evecs = block_shift_invert(
                    K,
                    M,
                    n,
                    sigma,
                    solve,
                    rng,
                    tol or block_krylov.BLOCK_RTOL,
                    block,
                    max_basis,
                    null,
                    first,
                )
            except BlockNoConvergence as err:
                logger.warning("%s; falling back to ARPACK.", err)
            else:
                if verify is True or (verify == "auto" and _longest_repeat(evals) >= block):
                    # The null space joins the found eigenvectors (eigenvalue 0, the
                    # smallest) so that the deflated pass stays M-orthogonal to it too.
                    if p:
                        evals = np.concatenate([np.zeros(p), evals])
                        evecs = np.hstack([null[0], evecs])
                    evals, evecs = _complete_multiplicities(
                        K, M, sigma, solve, evals, evecs, rng, tol
                    )
                    evals, evecs = evals[p:], evecs[:, p:]
                return evals, evecs

    n += p
    ncv = min(N, max(5 * n // 3 + 1, 20)) if ncv is None else ncv
    maxiter = 20 * N
    v0 = None if start is None else start @ rng.uniform(-1.0, 1.0, start.shape[1])
    for attempt in range(max_retries + 1):
        try:
            evals, evecs = _shift_invert(K, M, n, sigma, solve, rng, ncv, tol, maxiter, v0=v0)
            if verify is True or (verify == "auto" and _longest_repeat(evals) > 1):
                evals, evecs = _complete_multiplicities(K, M, sigma, solve, evals, evecs, rng, tol)
            break
        except sla.ArpackNoConvergence as err:
            if attempt == max_retries:
                raise
            logger.warning(
                "ARPACK did not converge (%s) with sigma=%.3g, ncv=%d; retrying with a larger "
                "shift and basis.",
                err,
                sigma,
                ncv,
            )
            sigma *= 10.0
            ncv = min(N, 2 * ncv)
            maxiter *= 2
            solve = factorize_spd(K - sigma * M, backend=backend)
    return evals[p:], evecs[:, p:]


def _m_orthonormal_nullspace(K, M, Z, n):
    """Validate a null-space basis of ``K`` and return it M-orthonormalised, with ``M Z``."""
    N = K.shape[0]
    Z = np.asarray(Z, dtype=np.float64)
    Z = Z[:, None] if Z.ndim == 1 else Z
    if Z.ndim != 2 or Z.shape[0] != N or not 1 <= Z.shape[1] <= N - n:
        raise InputError(
            f"nullspace must have shape (N={N}, p) with 1 ≤ p ≤ N - n = {N - n}, got {Z.shape}."
        )
    if not np.isfinite(Z).all():
        raise InputError("nullspace contains NaN or inf.")
    norm_k = float(abs(K).sum(axis=0).max())
    leak = np.linalg.norm(K @ Z, axis=0) / (norm_k * np.linalg.norm(Z, axis=0))
    if not (leak <= NULLSPACE_RTOL).all():
        raise InputError(
            f"nullspace is not annihilated by K: ‖K z‖ / (‖K‖₁ ‖z‖) = {leak.max():.2e} > "
            f"{NULLSPACE_RTOL:g} (column {int(np.argmax(leak))}); pass the exact null space or "
            "none."
        )
    s, U = np.linalg.eigh(Z.T @ (M @ Z))
    if s.min() <= 1e-12 * s.max():
        raise InputError("nullspace columns are linearly dependent; pass a basis.")
    Z = Z @ (U / np.sqrt(s))
    return Z, M @ Z


def _longest_repeat(evals: np.ndarray) -> int:
    """Largest number of consecutive ascending eigenvalues equal to ``REPEATED_RTOL``."""
    same = np.diff(evals) <= REPEATED_RTOL * np.abs(evals[1:])
    longest = run = 1
    for s in same:
        run = run + 1 if s else 1
        longest = max(longest, run)
    return longest


def _shift_invert(K, M, n, sigma, solve, rng, ncv, tol, maxiter, project=None, v0=None):
    """One ARPACK shift-invert run; ``project`` (optional) maps into an M-invariant subspace."""
    N = K.shape[0]
    v0 = rng.uniform(-1.0, 1.0, N) if v0 is None else v0
    if project is None:
        matvec = solve
    else:
        v0 = project(v0)

        def matvec(y):
            return project(solve(y))

    op_inv = sla.LinearOperator((N, N), matvec=matvec, dtype=np.float64)
    evals, evecs = sla.eigsh(
        K, n, M, sigma=sigma, which="LM", OPinv=op_inv, v0=v0, ncv=ncv, tol=tol, maxiter=maxiter
    )
    order = np.argsort(evals)
    return evals[order], evecs[:, order]


def _complete_multiplicities(K, M, sigma, solve, evals, evecs, rng, tol, probe=3, rounds=5):
    """Recover eigenvalue copies that single-vector Lanczos missed.

    In exact arithmetic a Krylov space holds one vector of each eigenspace, so copies of a
    repeated eigenvalue (symmetric meshes: spheres, grids) are found only through round-off
    and ARPACK can stop before they are (``docs/benchmarks.md``, "Eigensolver design
    measurements", multiplicities). The remedy is a second run on the M-orthogonal complement of the
    eigenvectors found, with the operator ``P (K - σM)⁻¹ M P``, ``P = I - V Vᵀ M``: any
    eigenvalue it finds below the largest one kept was missing and is merged in. A few
    probe vectors are enough because it repeats until nothing below is found.
    """
    N, n = evecs.shape
    probe = min(probe, N - n - 1)
    ncv = min(N, max(2 * probe + 1, 20))
    for _ in range(rounds):
        if probe < 1:
            break
        mv = M @ evecs

        def project(x, vecs=evecs, mv=mv):
            return x - vecs @ (mv.T @ x)

        # A loose pass first (Ritz values of the pencil are upper bounds of the eigenvalues
        # they approximate, and ~3x cheaper): only if something may lie below λ_max is the
        # pass repeated at full accuracy.
        loose, _ = _shift_invert(
            K, M, probe, sigma, solve, rng, ncv, max(tol, PROBE_RTOL), 20 * N, project=project
        )
        if not (loose < evals[-1] * (1.0 + 10 * PROBE_RTOL)).any():
            break
        extra_vals, extra_vecs = _shift_invert(
            K, M, probe, sigma, solve, rng, ncv, tol, 20 * N, project=project
        )
        missing = extra_vals < evals[-1] * (1.0 - REPEATED_RTOL)
        if not missing.any():
            break
        logger.info("Lanczos missed %d eigenvalue copies; merged them in.", int(missing.sum()))
        vals = np.concatenate([evals, extra_vals[missing]])
        vecs = np.hstack([evecs, extra_vecs[:, missing]])
        order = np.argsort(vals, kind="stable")[:n]
        evals, evecs = vals[order], vecs[:, order]
    return evals, evecs
