"""smallest_eigenpairs' block Krylov–Schur method against dense LAPACK and ARPACK."""

import logging

import numpy as np
import pytest
import scipy.linalg
import trimesh

from spec2shape.spectral import block_krylov, eigs
from spec2shape.spectral.eigs import smallest_eigenpairs
from spec2shape.spectral.fem import fem_matrices


def sphere_pencil(subdivisions, order, jitter=0.0, seed=0):
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = mesh.vertices * np.random.default_rng(seed).uniform(
        1 - jitter, 1 + jitter, (len(mesh.vertices), 1)
    )
    return fem_matrices(v, mesh.faces, order=order)


def dense_eigenvalues(K, M, n):
    return scipy.linalg.eigh(K.toarray(), M.toarray(), eigvals_only=True)[:n]


def check_pairs(K, M, evals, evecs, ref):
    """Eigenvalues against ``ref`` (λ0 = 0 absolutely), M-orthonormality, eigen-equation."""
    n = len(ref)
    assert evals.shape == (n,) and evecs.shape == (K.shape[0], n)
    assert abs(evals[0] - ref[0]) <= 1e-10 * max(abs(ref[-1]), 1.0)
    np.testing.assert_allclose(evals[1:], ref[1:], rtol=1e-10)
    np.testing.assert_allclose(evecs.T @ (M @ evecs), np.eye(n), atol=1e-8)
    resid = K @ evecs - (M @ evecs) * evals
    assert np.abs(resid).max() <= 1e-7 * abs(K).max()


@pytest.fixture
def no_fallback(caplog):
    """Fails the test if the block method fell back to ARPACK."""
    with caplog.at_level(logging.WARNING, logger=eigs.__name__):
        yield
    assert "falling back to ARPACK" not in caplog.text


@pytest.fixture(scope="module")
def jittered_p2():
    K, M = sphere_pencil(2, order=2, jitter=0.05)  # 642 DOFs: just above DENSE_MAX_DOFS
    assert K.shape[0] > eigs.DENSE_MAX_DOFS
    return K, M, dense_eigenvalues(K, M, 40)


@pytest.fixture(scope="module")
def symmetric_p1():
    K, M = sphere_pencil(3, order=1)  # 642-vertex icosphere: exactly repeated eigenvalues
    return K, M, dense_eigenvalues(K, M, 101)


def test_block_matches_dense(jittered_p2, no_fallback):
    K, M, ref = jittered_p2
    for n in (1, 12, 40):
        evals, evecs = smallest_eigenpairs(K, M, n, method="block", verify=False)
        check_pairs(K, M, evals, evecs, ref[:n])


def test_block_matches_arpack_on_p3(no_fallback):
    K, M = sphere_pencil(2, order=3, jitter=0.05, seed=1)  # 1442 DOFs
    block, vb = smallest_eigenpairs(K, M, 31, method="block")
    arpack, va = smallest_eigenpairs(K, M, 31, method="arpack")
    np.testing.assert_allclose(block[1:], arpack[1:], rtol=1e-10)
    # Simple eigenvalues: the eigenvectors agree up to sign.
    overlap = np.abs(np.einsum("ij,ij->j", vb, M @ va))
    np.testing.assert_allclose(overlap, 1.0, atol=1e-6)
    default, _ = smallest_eigenpairs(K, M, 31)  # N < BLOCK_MIN_DOFS: auto uses ARPACK
    np.testing.assert_allclose(default[1:], arpack[1:], rtol=1e-12)


def test_multiplicities_on_symmetric_mesh(symmetric_p1, no_fallback, monkeypatch):
    """The icosphere's eigenvalues come in exactly repeated groups (icosahedral symmetry,
    at most 5 copies); a block wider than the largest group finds every copy without the
    deflated pass."""
    K, M, ref = symmetric_p1
    monkeypatch.setattr(block_krylov, "BLOCK_SIZE", 6)
    groups = np.diff(np.flatnonzero(np.r_[True, np.diff(ref[:36]) > 1e-8 * ref[1:36], True]))
    assert groups.max() > 1  # the reference has repeated eigenvalues
    for seed in range(3):
        evals, evecs = smallest_eigenpairs(K, M, 36, method="block", seed=seed, verify=False)
        check_pairs(K, M, evals, evecs, ref[:36])


def test_deflated_pass_recovers_copies_beyond_block_width(symmetric_p1, no_fallback, monkeypatch):
    # With blocks of 2, eigenvalues with 3 or more copies lose some; verify="auto" notices
    # the groups of BLOCK_SIZE equal values and completes them.
    K, M, ref = symmetric_p1
    monkeypatch.setattr(block_krylov, "BLOCK_SIZE", 2)
    partial, _ = smallest_eigenpairs(K, M, 25, method="block", verify=False)
    assert not np.allclose(partial[1:], ref[1:25], rtol=1e-8)
    evals, evecs = smallest_eigenpairs(K, M, 25, method="block")
    check_pairs(K, M, evals, evecs, ref[:25])


def test_thick_restart_and_large_n(symmetric_p1, jittered_p2, no_fallback, monkeypatch):
    K, M, ref = jittered_p2
    monkeypatch.setattr(block_krylov, "BLOCK_BASIS_PER_EIGENPAIR", 2)  # forces several restarts
    evals, evecs = smallest_eigenpairs(K, M, 40, method="block")
    check_pairs(K, M, evals, evecs, ref)
    monkeypatch.undo()
    # n = 101 of N = 642: the basis (6 n + 4 b = 638) nearly fills the space.
    K, M, ref = symmetric_p1
    evals, evecs = smallest_eigenpairs(K, M, 101, method="block")
    check_pairs(K, M, evals, evecs, ref)


def test_fallback_to_arpack(jittered_p2, monkeypatch, caplog):
    K, M, ref = jittered_p2
    monkeypatch.setattr(block_krylov, "BLOCK_BASIS_PER_EIGENPAIR", 1)
    monkeypatch.setattr(block_krylov, "BLOCK_MAX_RESTARTS", 0)
    with caplog.at_level(logging.WARNING, logger=eigs.__name__):
        evals, evecs = smallest_eigenpairs(K, M, 30, method="block")
    assert (
        "did not converge in 0 restarts" in caplog.text and "falling back to ARPACK" in caplog.text
    )
    check_pairs(K, M, evals, evecs, ref[:30])


def test_bad_method(jittered_p2):
    K, M, _ = jittered_p2
    with pytest.raises(ValueError, match="method must be 'auto', 'block' or 'arpack'"):
        smallest_eigenpairs(K, M, 3, method="lobpcg")


@pytest.fixture(scope="module")
def jittered_p3_large():
    """A pencil above BLOCK_MIN_DOFS (5762 DOFs), with ARPACK's λ1..λ40 as the reference."""
    K, M = sphere_pencil(3, order=3, jitter=0.05, seed=2)
    assert K.shape[0] >= eigs.BLOCK_MIN_DOFS
    ref, _ = smallest_eigenpairs(K, M, 41, method="arpack")
    return K, M, ref


def check_deflated(K, M, evals, evecs, ref):
    """λ1..λn against ``ref`` = λ0..λn, M-orthonormal and M-orthogonal to the constants."""
    n = len(evals)
    np.testing.assert_allclose(evals, ref[1 : n + 1], rtol=1e-10)
    np.testing.assert_allclose(evecs.T @ (M @ evecs), np.eye(n), atol=1e-9)
    assert np.abs(np.ones(K.shape[0]) @ (M @ evecs)).max() <= 1e-10
    resid = K @ evecs - (M @ evecs) * evals
    assert np.abs(resid).max() <= 1e-7 * abs(K).max()


def test_nullspace_deflation_all_methods(jittered_p2, jittered_p3_large, no_fallback):
    K, M, ref = jittered_p2  # dense reference λ0..λ39
    ones = np.ones(K.shape[0])
    for method in ("arpack", "block"):
        evals, evecs = smallest_eigenpairs(K, M, 30, method=method, nullspace=ones)
        check_deflated(K, M, evals, evecs, ref)
    K, M, ref = jittered_p3_large
    evals, evecs = smallest_eigenpairs(K, M, 40, nullspace=np.ones((K.shape[0], 1)))
    check_deflated(K, M, evals, evecs, ref)


def test_skipped_rounds_are_measured(jittered_p3_large, no_fallback, monkeypatch):
    """With the null space deflated every other step skips the second Gram–Schmidt round, and
    the next step measures the skipped block's loss of orthogonality."""
    K, M, ref = jittered_p3_large
    calls = []
    original = block_krylov.m_orthonormalize

    def spy(*args, **kwargs):
        out = original(*args, **kwargs)
        calls.append((args[6] if len(args) > 6 else kwargs.get("second", True), out[4]))
        return out

    monkeypatch.setattr(block_krylov, "m_orthonormalize", spy)
    evals, evecs = smallest_eigenpairs(K, M, 40, nullspace=np.ones(K.shape[0]))
    check_deflated(K, M, evals, evecs, ref)
    skipped = sum(1 for second, _ in calls if not second)
    omegas = [omega for _, omega in calls if omega is not None]
    assert skipped >= 5 and len(omegas) >= skipped - 1
    assert max(omegas) <= block_krylov.SEMI_ORTHOGONALITY


def test_lost_orthogonality_switches_to_full_rounds(jittered_p3_large, monkeypatch, caplog):
    K, M, ref = jittered_p3_large
    monkeypatch.setattr(block_krylov, "SEMI_ORTHOGONALITY", 0.0)  # any measured loss is too much
    with caplog.at_level(logging.DEBUG, logger=block_krylov.__name__):
        evals, evecs = smallest_eigenpairs(K, M, 40, nullspace=np.ones(K.shape[0]))
    assert "reorthogonalising fully" in caplog.text
    assert "falling back to ARPACK" not in caplog.text
    check_deflated(K, M, evals, evecs, ref)


def test_final_orthogonality_check(jittered_p3_large, monkeypatch, caplog):
    K, M, ref = jittered_p3_large
    monkeypatch.setattr(block_krylov, "ORTHOGONALITY_CHECK", 0.0)
    with caplog.at_level(logging.WARNING, logger=eigs.__name__):
        evals, evecs = smallest_eigenpairs(K, M, 20, nullspace=np.ones(K.shape[0]))
    assert "M-orthogonality" in caplog.text and "falling back to ARPACK" in caplog.text
    check_deflated(K, M, evals, evecs, ref)


def test_bad_nullspace(jittered_p2):
    K, M, _ = jittered_p2
    N = K.shape[0]
    with pytest.raises(ValueError, match="nullspace must have shape"):
        smallest_eigenpairs(K, M, 3, nullspace=np.ones(N + 1))
    with pytest.raises(ValueError, match="not annihilated by K"):
        smallest_eigenpairs(K, M, 3, nullspace=np.random.default_rng(0).normal(size=N))
    with pytest.raises(ValueError, match="linearly dependent"):
        smallest_eigenpairs(K, M, 3, nullspace=np.ones((N, 2)))
    with pytest.raises(ValueError, match="NaN or inf"):
        smallest_eigenpairs(K, M, 3, nullspace=np.full(N, np.nan))


def test_warm_start_from_a_neighbouring_shape(jittered_p3_large, no_fallback):
    """``start=``: a neighbour's eigenvectors (same mesh, other jitter) change only the work."""
    K, M, ref = jittered_p3_large
    K2, M2 = sphere_pencil(3, order=3, jitter=0.05, seed=3)
    ones = np.ones(K.shape[0])
    _, neighbour = smallest_eigenpairs(K2, M2, 40, nullspace=ones)
    for method in ("block", "arpack"):
        evals, evecs = smallest_eigenpairs(K, M, 40, nullspace=ones, start=neighbour, method=method)
        check_deflated(K, M, evals, evecs, ref)
    # A start inside the deflated null space carries nothing: random columns replace it.
    evals, evecs = smallest_eigenpairs(K, M, 40, nullspace=ones, start=ones)
    check_deflated(K, M, evals, evecs, ref)
    with pytest.raises(ValueError, match=r"start must be a finite \(N=5762, r\) array"):
        smallest_eigenpairs(K, M, 4, start=np.ones((10, 2)))
