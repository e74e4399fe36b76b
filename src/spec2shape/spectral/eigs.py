"""Smallest eigenpairs of the generalised symmetric problem ``K φ = λ M φ``.

Shift-invert: with a shift ``σ < 0`` the operator ``A = (K - σ M)⁻¹ M`` maps the smallest
eigenvalues ``λ ≥ 0`` of the pencil to its largest, well separated eigenvalues
``μ = 1 / (λ - σ)``. ``K - σ M`` is symmetric positive definite (``K`` is positive
semi-definite and ``M`` positive definite), so it is factored once (:func:`factorize_spd`:
CHOLMOD's Cholesky through the optional ``cholespy`` package, else SuperLU with
the COLAMD ordering); every Krylov step then costs a pair of triangular solves. Two Krylov
solvers share the factorisation:

* the block Krylov–Schur method of :func:`_block_shift_invert` (default for
  ``N ≥ BLOCK_MIN_DOFS``): blocks of ``BLOCK_SIZE`` vectors, so that each step is one
  multi-right-hand-side solve and the M-orthogonalisation against the basis is BLAS-3;
* ARPACK (:func:`scipy.sparse.linalg.eigsh`, mode 3), single-vector implicitly restarted
  Lanczos with ``ncv ≈ 5k/3``, for smaller pencils and as the fallback; pencils up to
  ``DENSE_MAX_DOFS`` are solved densely with LAPACK.

Choices. The block width trades the number of vectors a block Krylov space needs (for a
Weyl-law spectrum about ``√(b n) ln(1/tol)``) against the per-column cost of a solve, which
is flat from b = 4 on: ``BLOCK_SIZE = 4`` needs 20–25 % fewer solves than 8 at the same cost
per right-hand side. Its price is paid only on exactly symmetric meshes, whose groups of 4–5
equal eigenvalues trigger the deflated completion pass of ``verify="auto"`` (Krylov methods
can miss copies of a repeated eigenvalue); scanned and jittered meshes have at most 2–3
copies. For small pencils ARPACK is as fast or faster, hence ``BLOCK_MIN_DOFS``. With
``nullspace=`` (the constants, passed by ``mesh_spectrum``) the block method runs on the
M-orthogonal complement of K's null space and skips every other second Gram–Schmidt round
while the measured loss of orthogonality stays below ``SEMI_ORTHOGONALITY``. The timings and
A/B runs behind each of these choices are in ``docs/benchmarks.md`` ("Eigensolver design
measurements").
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from spec2shape.errors import InputError

__all__ = ["smallest_eigenpairs", "factorize_spd"]

logger = logging.getLogger(__name__)

# Consecutive eigenvalues closer than this (relative) count as one repeated eigenvalue.
REPEATED_RTOL = 1e-8

# ARPACK tolerance of the cheap first probe of the deflated check.
PROBE_RTOL = 1e-4

# Pencils up to this size (and requests for all N eigenpairs, which ARPACK cannot do) are
# solved densely with LAPACK.
DENSE_MAX_DOFS = 600

# Block method (see module notes): block width, basis size per wanted eigenpair before a
# thick restart (plus 4 blocks), restarts before falling back to ARPACK, default residual
# tolerance, rank-deficiency threshold, the block condition below which the orthonormalisation
# is repeated, the bound on the final backward error
# ‖K x - λ M x‖ / ((‖K‖₁ + |λ| ‖M‖₁) ‖x‖), and the pencil size from which method="auto"
# prefers it to ARPACK.
BLOCK_SIZE = 4
BLOCK_BASIS_PER_EIGENPAIR = 4
BLOCK_MAX_RESTARTS = 10
BLOCK_RTOL = 1e-8
DROP_RTOL = 1e-10
COND_RTOL = 1e-8
RESIDUAL_CHECK_RTOL = 1e-8
# Loss of M-orthogonality tolerated while the second Gram–Schmidt round runs every other step
# (null space deflated only, see _block_shift_invert), and the bound on the final
# eigenvectors' max |XᵀMX - I|.
SEMI_ORTHOGONALITY = 1e-10
ORTHOGONALITY_CHECK = 1e-9
# Largest relative ‖K z‖ / (‖K‖₁ ‖z‖) accepted for a given null-space vector z.
NULLSPACE_RTOL = 1e-10
BLOCK_MIN_DOFS = 5000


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
        raise InputError(f"backend must be 'auto', 'cholmod' or 'superlu', got {backend!r}.")
    if backend in ("auto", "cholmod"):
        solve = _cholmod_solver(a)
        if solve is not None:
            return solve
        if backend == "cholmod":
            raise InputError(
                "backend='cholmod' needs the optional package cholespy (pip install cholespy) "
                "and a positive definite matrix; use backend='superlu' otherwise."
            )
    return sla.splu(sp.csc_matrix(a), permc_spec="COLAMD").solve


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
        ``"block"``: block shift-invert Krylov–Schur (:func:`_block_shift_invert`), falling
        back to ARPACK if it does not converge; ``"arpack"``: ``scipy.sparse.linalg.eigsh``.
        ``"auto"`` uses the block method for ``N ≥ BLOCK_MIN_DOFS`` (see module notes).
        Pencils with ``N ≤ DENSE_MAX_DOFS`` or ``n = N`` are always solved densely.
    nullspace : ndarray, float64, shape (N, p), optional
        A basis of the null space of ``K`` (for a Laplacian with natural boundary conditions
        on a connected domain: the constant vector, ``p = 1``). Its eigenvalue 0 is then
        excluded: the result is the ``n`` smallest eigenpairs on the M-orthogonal
        complement, i.e. the ``n`` smallest non-zero eigenvalues. The block method works on
        that complement (faster, see :func:`_block_shift_invert`); the others solve for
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
    max_basis = BLOCK_BASIS_PER_EIGENPAIR * n + 4 * BLOCK_SIZE
    if method == "block" or (method == "auto" and N >= BLOCK_MIN_DOFS):
        if max_basis > N:
            logger.info("Block basis (%d) exceeds N=%d; using ARPACK.", max_basis, N)
        else:
            try:
                first = (
                    None
                    if start is None
                    else start @ rng.uniform(-1.0, 1.0, (start.shape[1], BLOCK_SIZE))
                )
                evals, evecs = _block_shift_invert(
                    K,
                    M,
                    n,
                    sigma,
                    solve,
                    rng,
                    tol or BLOCK_RTOL,
                    BLOCK_SIZE,
                    max_basis,
                    null,
                    first,
                )
            except BlockNoConvergence as err:
                logger.warning("%s; falling back to ARPACK.", err)
            else:
                if verify is True or (verify == "auto" and _longest_repeat(evals) >= BLOCK_SIZE):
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


class BlockNoConvergence(RuntimeError):
    """The block method reached ``BLOCK_MAX_RESTARTS`` or failed its final checks."""


def _m_orthonormalize(W, M, Vt, local=0, mv_local=None, null=None, second=True, probe=None):
    """M-orthonormalise the block ``W`` against the M-orthonormal basis ``V`` and itself.

    Two rounds of block classical Gram–Schmidt ``W -= V (Vᵀ M W)`` (BLAS-3), then a
    symmetric orthonormalisation within the block: with ``Wᵀ M W = U S Uᵀ`` the new block is
    ``W U S^{-1/2}``. The first round may be restricted to the columns ``local:`` of ``V``
    (with ``mv_local = M V[:, local:]`` given) when ``W`` is M-orthogonal to the others up
    to round-off, as a Lanczos block is to all but the last two blocks; the second round,
    over all of ``V``, removes that round-off, and may then be skipped (``second=False``,
    see :func:`_block_shift_invert`). Directions with ``s ≤ DROP_RTOL² max‖w‖²_M``
    (numerically in the span of ``V`` or of the other columns) are dropped, so the block may
    come back narrower. If the block was ill-conditioned (``S^{-1/2}`` amplifies the
    round-off left along ``V``), the whole procedure is applied once more.

    Parameters
    ----------
    W : ndarray, float64, shape (N, b)
    M : scipy.sparse matrix, shape (N, N)
    Vt : ndarray, float64, shape (m, N)
        M-orthonormal basis ``V``, transposed: as rows, the products ``Wᵀ V`` and ``cᵀ Vᵀ``
        stream through ``V`` at close to memory bandwidth (measured ~1.7x faster than
        ``Vᵀ W`` and ``V c`` with OpenBLAS for narrow blocks).
    local : int
        First column of ``V`` of the first round (0: both rounds over all of ``V``).
    mv_local : ndarray, float64, shape (N, m - local), optional
        ``M V[:, local:]``; required when ``local > 0``.
    null : tuple (Z, MZ) of ndarrays, shape (N, p), optional
        An M-orthonormal basis ``Z`` of a subspace to stay M-orthogonal to (the null space of
        ``K``, see :func:`_block_shift_invert`) and ``M Z``; projected out of ``W`` first.
    second : bool
        Run the second round (only meaningful with ``local > 0``).
    probe : tuple (MP, stop), optional
        ``M P`` for M-orthonormal columns ``P`` (shape (N, r)) and a row count: the second
        round's product with ``V`` then also yields ``Vᵀ M P`` at no extra pass over ``V``,
        and ``max |V[:, :stop]ᵀ M P|`` is returned as ``omega``.

    Returns
    -------
    Q, MQ : ndarray, float64, shape (N, k), k ≤ b
        New M-orthonormal columns (M-orthogonal to ``V``) and ``M Q``.
    C : ndarray, float64, shape (m, b)
    R : ndarray, float64, shape (k, b)
        ``W = V C + Q R`` up to the dropped directions (and the part along ``Z``).
    omega : float or None
        The probe's loss of M-orthogonality (None without a probe or second round).
    """
    b = W.shape[1]
    C = np.zeros((Vt.shape[0], b))
    if null is not None:
        Z, MZ = null
        W = W - Z @ (MZ.T @ W)
    MW = M @ W
    scale2 = float(np.max(np.einsum("ij,ij->j", W, MW)))  # max ‖w‖²_M
    omega = None
    rounds = (local, 0) if second or local == 0 else (local,)
    for i, first in enumerate(rounds):
        if probe is not None and first == 0 and i == len(rounds) - 1:
            both = (np.hstack([MW, probe[0]]).T @ Vt.T).T
            c, omega = both[:, :b], float(np.max(np.abs(both[: probe[1], b:]), initial=0.0))
        else:
            c = (MW.T @ Vt[first:].T).T
        W = W - (c.T @ Vt[first:]).T
        C[first:] += c
        MW = MW - mv_local @ c if first > 0 else M @ W
    s, U = np.linalg.eigh(W.T @ MW)
    keep = s > DROP_RTOL**2 * scale2
    if not keep.any():
        return W[:, :0], MW[:, :0], C, np.zeros((0, b)), omega
    R = np.sqrt(s[keep])[:, None] * U[:, keep].T
    U = U[:, keep] / np.sqrt(s[keep])
    Q, MQ = W @ U, MW @ U
    if s[keep].min() < COND_RTOL * s.max():
        Q, MQ, C2, R2, _ = _m_orthonormalize(Q, M, Vt, null=null)
        C, R = C + C2 @ R, R2 @ R
    return Q, MQ, C, R, omega


def _block_shift_invert(K, M, n, sigma, solve, rng, rtol, block, max_basis, null=None, first=None):
    """Block shift-invert Krylov–Schur for the ``n`` largest eigenvalues of ``A = B⁻¹ M``.

    ``B = K - σ M`` and ``A`` is self-adjoint in the M-inner product with eigenvalues
    ``μ = 1 / (λ - σ)``. The basis ``V`` (M-orthonormal) grows by one block
    ``A V_last = B⁻¹ (M V_last)`` per step: one multi-right-hand-side solve, whose cost per
    column is a fraction of a single solve's. Throughout,

        A V[:, :done] = V[:, :m] T[:m, :done]

    with ``T`` the projected operator (the Gram–Schmidt coefficients); Rayleigh–Ritz on its
    symmetrised leading ``done × done`` part gives Ritz pairs ``(μ, V y)`` whose residual
    ``A x - μ x`` has M-norm ``‖T[done:m, :done] y‖``. Converged when this is at most
    ``rtol μ`` for the ``n`` largest ``μ``. When the basis would exceed ``max_basis`` it is
    thick-restarted from the best ``n + block`` Ritz vectors ``X`` and the last block, which
    keeps the relation (``A X = X diag(μ) + V_last T[last, :done] Y``). Columns lost to
    rank deficiency (invariant subspaces) are replaced by random directions.

    ``null = (Z, M Z)`` (optional) is an M-orthonormal basis of the null space of ``K``:
    its eigenvalue ``μ₀ = 1/|σ|`` is by far the largest of ``A``, so it dominates the
    round-off that Gram–Schmidt must remove. ``A`` maps the M-orthogonal complement of ``Z``
    into itself, and the method runs there (every new block is projected off ``Z``), for the
    ``n`` smallest non-zero eigenvalues (and needs ~6 % fewer solves: 188–192 instead of 204
    for n = 60 on the 44 344-DOF P3 pencils of ICT-FaceKit faces).

    With the null space deflated, the second Gram–Schmidt round runs on every other step
    only. In exact arithmetic a Lanczos block is M-orthogonal to all but the last two blocks;
    in floating point it loses orthogonality to the older ones at a rate set by the spread
    of ``A``, and Ritz values stay accurate to round-off as long as the loss stays small
    (semi-orthogonality, Simon 1984). The loss of a block that skipped the round,
    ``max |V_oldᵀ M q|``, is measured exactly at the next step as a by-product of that
    step's product with ``V`` (the ``probe`` of :func:`_m_orthonormalize`); above
    ``SEMI_ORTHOGONALITY`` every later step reorthogonalises fully. Measured: with the
    constant deflated the loss after a skipped round is 1e-15 – 4e-12 on the face pencil
    for n = 30 – 100; without the deflation it is 1e-9 – 2e-7 already on the 642-DOF sphere
    pencils of the test suite (the huge ``μ₀`` amplifies the round-off), hence only with
    ``null``. A final check ``XᵀMX = I`` (``ORTHOGONALITY_CHECK``) guards the
    result either way: a spurious copy of a converged eigenpair would pass the residual
    check but not this one.

    ``first`` (optional, shape (N, block)) replaces the random start block.

    Returns ascending ``λ`` (shape (n,)) and M-orthonormal eigenvectors (shape (N, n));
    raises ``BlockNoConvergence``.
    """
    N = M.shape[0]
    Vt = np.empty((max_basis, N))  # the basis V, transposed (see _m_orthonormalize)
    T = np.zeros((max_basis, max_basis))
    m = done = restarts = solves = local = 0
    mv_local = np.empty((N, 0))  # M V[:, local:m]
    # A Lanczos block is M-orthogonal to all but the last two blocks up to round-off; the kept
    # Ritz vectors of a restart and random fill-ins are coupled to the last block, so after
    # these the first Gram–Schmidt round covers the whole basis.
    full_first = True
    # With a null space, the second Gram–Schmidt round is skipped on every other step while
    # the blocks stay semi-orthogonal; `unchecked` is the number of leading rows of V the
    # last block was not orthogonalised against (None if it was against all).
    alternate, unchecked = null is not None, None
    # Columns to add without a T relation.
    pending = rng.uniform(-1.0, 1.0, (N, block)) if first is None else first
    while True:
        if pending is not None:
            q, mq, _, _, _ = _m_orthonormalize(pending, M, Vt[:m], null=null)
            Vt[m : m + q.shape[1]] = q.T
            mv_local = np.hstack([mv_local[:, done - local :], mq])
            m += q.shape[1]
            pending, local, full_first = None, done, True
        if done >= n:
            mu, Y = np.linalg.eigh(0.5 * (T[:done, :done] + T[:done, :done].T))
            order = np.argsort(-mu)
            mu, Y = mu[order], Y[:, order]
            resid = np.linalg.norm(T[done:m, :done] @ Y[:, :n], axis=0)
            if (resid <= rtol * mu[:n]).all():
                break
        if m + block > max_basis:
            if restarts == BLOCK_MAX_RESTARTS:
                raise BlockNoConvergence(
                    f"block Krylov–Schur did not converge in {restarts} restarts "
                    f"(largest relative residual {np.max(resid / mu[:n]):.2e})"
                )
            restarts += 1
            keep, width = min(done, n + block), m - done
            coupling = T[done:m, :done] @ Y[:, :keep]
            ritz = Y[:, :keep].T @ Vt[:done]
            Vt[keep : keep + width] = Vt[done:m]
            Vt[:keep] = ritz
            T[:] = 0.0
            T[:keep, :keep] = np.diag(mu[:keep])
            T[keep : keep + width, :keep] = coupling
            mv_local = mv_local[:, done - local :]
            done, m, local, full_first = keep, keep + width, keep, True
            unchecked = None if unchecked is None else keep
            logger.debug("Block Krylov–Schur restart %d, keeping %d Ritz vectors.", restarts, keep)
        last_mv = np.ascontiguousarray(mv_local[:, done - local :])
        W = solve(last_mv)
        solves += m - done
        first = 0 if full_first else local
        second = first == 0 or unchecked is not None or not alternate
        probe = None if unchecked is None else (last_mv, unchecked)
        q, mq, C, R, omega = _m_orthonormalize(
            W, M, Vt[:m], first, mv_local if first else None, null, second, probe
        )
        if omega is not None and omega > SEMI_ORTHOGONALITY:
            alternate = False
            logger.debug("Block Krylov–Schur: orthogonality %.1e; reorthogonalising fully.", omega)
        full_first, unchecked = False, None if second else first
        k = q.shape[1]
        T[:m, done:m], T[m : m + k, done:m] = C, R
        Vt[m : m + k] = q.T
        mv_local = np.hstack([last_mv, mq])
        local, done, m = done, m, m + k
        if k < block:
            pending = rng.uniform(-1.0, 1.0, (N, block - k))

    X = np.ascontiguousarray((Y[:, :n].T @ Vt[:done]).T)
    evals = sigma + 1.0 / mu[:n]
    # Independent check with the true operators: the backward error
    # ‖K x - λ M x‖ / ((‖K‖ + |λ| ‖M‖) ‖x‖) in the 1-norms of the matrices.
    KX, MX = K @ X, M @ X
    norm_k, norm_m = (float(abs(a).sum(axis=0).max()) for a in (K, M))
    KX -= MX * evals
    scale = (norm_k + np.abs(evals) * norm_m) * np.sqrt(np.einsum("ij,ij->j", X, X))
    worst = float(np.max(np.sqrt(np.einsum("ij,ij->j", KX, KX)) / scale))
    # A lost orthogonality would show as a spurious copy of a converged eigenpair (small
    # residual, but nearly parallel to the true eigenvector): check XᵀMX = I as well.
    ortho = float(np.max(np.abs(X.T @ MX - np.eye(n))))
    logger.debug(
        "Block Krylov–Schur: %d solves, basis %d, %d restarts, backward error %.1e, "
        "orthogonality %.1e.",
        solves,
        m,
        restarts,
        worst,
        ortho,
    )
    if worst > RESIDUAL_CHECK_RTOL or ortho > ORTHOGONALITY_CHECK:
        raise BlockNoConvergence(
            f"block Krylov–Schur final check failed (backward error {worst:.2e}, "
            f"M-orthogonality {ortho:.2e})"
        )
    return evals, X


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
    and ARPACK can stop before they are. Measured: on the P1 pencil of a 642-vertex
    icosphere, 14 of 20 random starts returned a wrong λ1..λ30 (a copy of a 5-fold
    eigenvalue missing). The remedy is a second run on the M-orthogonal complement of the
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
