"""Warm starts across shapes in correspondence against the cold eigensolver (ICT faces).

    python benchmarks/bench_warm_start.py --ict-dir ../shared/data/ict-facekit/FaceXModel \
        [--shapes 12] [--k 60 30] [--with-warm-block]

Real ICT-FaceKit faces (identities × expressions on the 5,000-vertex template, the
``bench_spectra.py --ict-dir`` family, consecutive shapes = neighbours) through cubic FEM,
one thread. For every shape, in this order, every method solves the same pencil
(interleaved A/B, the order alternating between shapes: load on a shared machine hits
all methods alike):

* ``cold`` — today's solver, ``smallest_eigenpairs(K, M, k, nullspace=1)``;
* ``warm-start`` — the same block Krylov–Schur, its start block drawn from the span of the
  previous shape's eigenvectors (``start=``) instead of random vectors;
* ``warm-block`` — block Krylov–Schur restarted from the previous shape's Ritz vectors:
  the whole previous eigenbasis (+ one block) is the first block, so every step is a
  (N, k + 4) solve; basis capped at 4 such blocks. Opt-in (``--with-warm-block``): it
  is several times slower than ``cold`` (docs/benchmarks.md).

Each warm method is fed its own previous result (as a preparation run would be). Times
include the FEM assembly (what a prepared shape costs); accuracy is the max relative
eigenvalue difference to ``cold``. Also printed: the figures behind the Chebyshev-filter
estimate (``λ_max / λ_k`` of the pencil, the cost of one M⁻¹K product by CG on M), since
a filter with sparse products only must damp ``[λ_{k+extra}, λ_max]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.sparse.linalg as sla  # noqa: E402
import threadpoolctl  # noqa: E402

from spec2shape.spectral import block_krylov, eigs  # noqa: E402
from spec2shape.spectral.fem import fem_matrices  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_spectra import ict_family  # noqa: E402


def cold(K, M, k, prev):
    return eigs.smallest_eigenpairs(K, M, k, nullspace=np.ones(K.shape[0]))


def warm_start(K, M, k, prev):
    return eigs.smallest_eigenpairs(K, M, k, nullspace=np.ones(K.shape[0]), start=prev)


def warm_block(K, M, k, prev):
    """Block Krylov–Schur whose first block is the previous eigenbasis plus 4 random columns."""
    if prev is None:
        return cold(K, M, k, prev)
    N = K.shape[0]
    null = eigs._m_orthonormal_nullspace(K, M, np.ones(N), k)
    sigma = -0.1 / float(M.sum())
    solve = eigs.factorize_spd(K - sigma * M)
    rng = np.random.default_rng(0)
    first = np.hstack([prev, rng.uniform(-1, 1, (N, block_krylov.BLOCK_SIZE))])
    block = first.shape[1]
    try:
        return block_krylov.block_shift_invert(
            K, M, k, sigma, solve, rng, block_krylov.BLOCK_RTOL, block, 4 * block, null, first
        )
    except block_krylov.BlockNoConvergence as err:  # the cold solver is the fallback
        print(f"    warm-block: {err}; cold fallback", flush=True)
        return cold(K, M, k, prev)


METHODS = {"cold": cold, "warm-start": warm_start, "warm-block": warm_block}

# Solved right-hand-side columns, a load-independent measure of the Krylov work.
SOLVED = [0]
_factorize = eigs.factorize_spd


def counting_factorize(a, backend="auto"):
    solve = _factorize(a, backend)

    def counted(b):
        SOLVED[0] += 1 if b.ndim == 1 else b.shape[1]
        return solve(b)

    return counted


eigs.factorize_spd = counting_factorize


def chebyshev_figures(K, M, k, evals):
    """λ_max / λ_k of the pencil and the cost of one M⁻¹ K x product by Jacobi-CG on M."""
    lam_max = float(sla.eigsh(K, 1, M, which="LA", tol=1e-3, return_eigenvectors=False)[0])
    x = np.random.default_rng(0).standard_normal(K.shape[0])
    d = 1.0 / M.diagonal()
    its = []

    def count(_):
        its[-1] += 1

    its.append(0)
    t0 = time.perf_counter()
    sla.cg(M, K @ x, rtol=1e-12, M=sla.LinearOperator(M.shape, lambda r: d * r), callback=count)
    t_cg = time.perf_counter() - t0
    return lam_max / evals[-1], its[-1], t_cg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ict-dir", required=True, help="ICT-FaceKit FaceXModel/ folder")
    parser.add_argument("--shapes", type=int, default=12, help="consecutive faces (default 12)")
    parser.add_argument("--k", type=int, nargs="+", default=[60, 30], help="eigenvalue counts")
    parser.add_argument("--with-warm-block", action="store_true", help="also time warm-block")
    args = parser.parse_args()
    if not args.with_warm_block:
        del METHODS["warm-block"]
    threadpoolctl.threadpool_limits(1)
    vertices, faces = ict_family(args.ict_dir, args.shapes)
    print(f"{len(vertices)} ICT faces, {vertices.shape[1]} vertices, P3, one thread", flush=True)
    for k in args.k:
        times = {m: [] for m in METHODS}
        errors = {m: [] for m in METHODS}
        solved = {m: [] for m in METHODS}
        prev = dict.fromkeys(METHODS)
        for i, v in enumerate(vertices):
            results = {}
            # ABBA: the order alternates between shapes, so that neither side profits from
            # running second (warm caches) or suffers a load trend.
            names = list(METHODS) if i % 2 == 0 else list(METHODS)[::-1]
            for name in names:
                method = METHODS[name]
                SOLVED[0] = 0
                t0 = time.perf_counter()
                K, M = fem_matrices(v.astype(np.float64), faces, order=3)
                evals, evecs = method(K, M, k, prev[name])
                times[name].append(time.perf_counter() - t0)
                solved[name].append(SOLVED[0])
                results[name] = evals
                prev[name] = evecs
            ref = results["cold"]
            for name, evals in results.items():
                errors[name].append(float(np.max(np.abs(evals - ref) / ref)))
            print(f"  k={k} shape {i}: " + ", ".join(
                f"{n} {times[n][-1]:.3f} s {solved[n][-1]} cols ({errors[n][-1]:.1e})"
                for n in METHODS), flush=True)  # fmt: skip
        ratio, its, t_cg = chebyshev_figures(K, M, k, ref)
        print(f"\nk = {k}: per-shape medians over shapes 1..{len(vertices) - 1} (shape 0 is cold "
              "for every method)\n")  # fmt: skip
        print("| method | median time [s] | cold / method (median of paired ratios) | "
              "solved columns (median) | max rel. eigenvalue diff to cold |")  # fmt: skip
        print("|---|---:|---:|---:|---:|")
        for name in METHODS:
            t = times[name][1:]
            paired = statistics.median(c / w for c, w in zip(times["cold"][1:], t, strict=True))
            print(f"| {name} | {statistics.median(t):.3f} | {paired:.2f} | "
                  f"{statistics.median(solved[name][1:]):.0f} | "
                  f"{max(errors[name][1:]):.1e} |")  # fmt: skip
        print(f"\nChebyshev-filter figures (last face): λ_max/λ_{k} = {ratio:.3g}; one "
              f"M⁻¹K x by Jacobi-CG to 1e-12: {its} iterations, {t_cg * 1e3:.1f} ms\n",
              flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
