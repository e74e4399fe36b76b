"""Block shift-invert Krylov–Schur for the smallest eigenpairs of ``K φ = λ M φ``.

The method behind ``smallest_eigenpairs(method="block")`` (:mod:`spec2shape.spectral.eigs`):
blocks of ``BLOCK_SIZE`` vectors, so that each step is one multi-right-hand-side solve with
the factorisation of ``K - σ M`` and the M-orthogonalisation against the basis is BLAS-3
(:func:`m_orthonormalize`); thick restarts keep the basis below
``BLOCK_BASIS_PER_EIGENPAIR · n + 4 · BLOCK_SIZE`` columns (:func:`block_shift_invert`).

Choices. The block width trades the number of vectors a block Krylov space needs (for a
Weyl-law spectrum about ``√(b n) ln(1/tol)``) against the per-column cost of a solve, which
is flat from b = 4 on, hence ``BLOCK_SIZE = 4``. Its price is paid only on exactly symmetric
meshes, whose groups of 4–5 equal eigenvalues trigger the deflated completion pass of
``smallest_eigenpairs(verify="auto")`` (a block Krylov space holds at most ``BLOCK_SIZE``
copies of an eigenvalue). With a null space given (the constants) the method runs on its
M-orthogonal complement and skips every other second Gram–Schmidt round while the measured
loss of orthogonality stays below ``SEMI_ORTHOGONALITY``. The A/B runs behind these choices
are in ``docs/benchmarks.md`` ("Eigensolver design measurements").
"""

from __future__ import annotations

import logging

import numpy as np

__all__ = ["BlockNoConvergence", "block_shift_invert", "m_orthonormalize"]

logger = logging.getLogger(__name__)

# Block width, basis size per wanted eigenpair before a thick restart (plus 4 blocks),
# restarts before giving up, default residual tolerance, rank-deficiency threshold, the block
# condition below which the orthonormalisation is repeated, and the bound on the final
# backward error ‖K x - λ M x‖ / ((‖K‖₁ + |λ| ‖M‖₁) ‖x‖).
BLOCK_SIZE = 4
BLOCK_BASIS_PER_EIGENPAIR = 4
BLOCK_MAX_RESTARTS = 10
BLOCK_RTOL = 1e-8
DROP_RTOL = 1e-10
COND_RTOL = 1e-8
RESIDUAL_CHECK_RTOL = 1e-8
# Loss of M-orthogonality tolerated while the second Gram–Schmidt round runs every other step
# (null space deflated only, see block_shift_invert), and the bound on the final
# eigenvectors' max |XᵀMX - I|.
SEMI_ORTHOGONALITY = 1e-10
ORTHOGONALITY_CHECK = 1e-9


class BlockNoConvergence(RuntimeError):
    """The block method reached ``BLOCK_MAX_RESTARTS`` or failed its final checks."""


def m_orthonormalize(W, M, Vt, local=0, mv_local=None, null=None, second=True, probe=None):
    """M-orthonormalise the block ``W`` against the M-orthonormal basis ``V`` and itself.

    Two rounds of block classical Gram–Schmidt ``W -= V (Vᵀ M W)`` (BLAS-3), then a
    symmetric orthonormalisation within the block: with ``Wᵀ M W = U S Uᵀ`` the new block is
    ``W U S^{-1/2}``. The first round may be restricted to the columns ``local:`` of ``V``
    (with ``mv_local = M V[:, local:]`` given) when ``W`` is M-orthogonal to the others up
    to round-off, as a Lanczos block is to all but the last two blocks; the second round,
    over all of ``V``, removes that round-off, and may then be skipped (``second=False``,
    see :func:`block_shift_invert`). Directions with ``s ≤ DROP_RTOL² max‖w‖²_M``
    (numerically in the span of ``V`` or of the other columns) are dropped, so the block may
    come back narrower. If the block was ill-conditioned (``S^{-1/2}`` amplifies the
    round-off left along ``V``), the whole procedure is applied once more.

    Parameters
    ----------
    W : ndarray, float64, shape (N, b)
    M : scipy.sparse matrix, shape (N, N)
    Vt : ndarray, float64, shape (m, N)
        M-orthonormal basis ``V``, transposed: as rows, the products ``Wᵀ V`` and ``cᵀ Vᵀ``
        stream through ``V`` at close to memory bandwidth (faster than ``Vᵀ W`` and ``V c``
        for narrow blocks, ``docs/benchmarks.md``).
    local : int
        First column of ``V`` of the first round (0: both rounds over all of ``V``).
    mv_local : ndarray, float64, shape (N, m - local), optional
        ``M V[:, local:]``; required when ``local > 0``.
    null : tuple (Z, MZ) of ndarrays, shape (N, p), optional
        An M-orthonormal basis ``Z`` of a subspace to stay M-orthogonal to (the null space of
        ``K``, see :func:`block_shift_invert`) and ``M Z``; projected out of ``W`` first.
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
        Q, MQ, C2, R2, _ = m_orthonormalize(Q, M, Vt, null=null)
        C, R = C + C2 @ R, R2 @ R
    return Q, MQ, C, R, omega


def block_shift_invert(K, M, n, sigma, solve, rng, rtol, block, max_basis, null=None, first=None):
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
    ``n`` smallest non-zero eigenvalues (with fewer solves, ``docs/benchmarks.md``).

    With the null space deflated, the second Gram–Schmidt round runs on every other step
    only. In exact arithmetic a Lanczos block is M-orthogonal to all but the last two blocks;
    in floating point it loses orthogonality to the older ones at a rate set by the spread
    of ``A``, and Ritz values stay accurate to round-off as long as the loss stays small
    (semi-orthogonality, Simon 1984). The loss of a block that skipped the round,
    ``max |V_oldᵀ M q|``, is measured exactly at the next step as a by-product of that
    step's product with ``V`` (the ``probe`` of :func:`m_orthonormalize`); above
    ``SEMI_ORTHOGONALITY`` every later step reorthogonalises fully. Without the deflation
    the huge ``μ₀`` amplifies the round-off so much that the loss exceeds the bound already
    on small pencils (``docs/benchmarks.md``), hence only with ``null``. A final check
    ``XᵀMX = I`` (``ORTHOGONALITY_CHECK``) guards the result either way: a spurious copy of a
    converged eigenpair would pass the residual check but not this one.

    ``first`` (optional, shape (N, block)) replaces the random start block.

    Returns ascending ``λ`` (shape (n,)) and M-orthonormal eigenvectors (shape (N, n));
    raises ``BlockNoConvergence``.
    """
    N = M.shape[0]
    Vt = np.empty((max_basis, N))  # the basis V, transposed (see m_orthonormalize)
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
            q, mq, _, _, _ = m_orthonormalize(pending, M, Vt[:m], null=null)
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
        q, mq, C, R, omega = m_orthonormalize(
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
