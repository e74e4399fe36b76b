"""A loose ``tol`` on a large pencil: block method kept (now) vs ARPACK fallback (before).

    OMP_NUM_THREADS=1 python benchmarks/bench_eig_tolerance.py [--subdivisions 4] [--k 30]

Times :func:`spec2shape.spectral.autograd.fem_eigenvalues` (forward, P3, ``tol=1e-6``) on a
unit icosphere, with the tolerance as passed to the eigensolver now (capped at the block
method's 1e-8 by ``solver_tol``) and as it was passed before (1e-6 as is: the block method's
final check rejects its result and the solve falls back to ARPACK); median of ``--repeats``.
"""

from __future__ import annotations

import argparse
import time
from unittest import mock

import numpy as np
import torch
import trimesh

import spec2shape.spectral.autograd as autograd


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--subdivisions", type=int, default=4)
    parser.add_argument("--k", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    s = trimesh.creation.icosphere(args.subdivisions)
    x = torch.tensor(np.asarray(s.vertices))

    def solve():
        return autograd.fem_eigenvalues(x, s.faces, args.k, order=3, tol=1e-6)

    now = median_time(solve, args.repeats)
    lam_now = solve()
    with mock.patch.object(autograd, "solver_tol", lambda tol, n: tol):
        before = median_time(solve, args.repeats)
        lam_before = solve()
    dofs = len(s.vertices) + 2 * len(s.edges_unique) + len(s.faces)
    diff = float(np.max(np.abs(lam_now.numpy() / lam_before.numpy() - 1)))
    print(f"P3 icosphere({args.subdivisions}): {dofs} DOFs, k={args.k}, tol=1e-6")
    print(f"| capped (block method) | {now:.2f} s |")
    print(f"| as passed before (ARPACK fallback) | {before:.2f} s |")
    print(f"max relative difference of the eigenvalues: {diff:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
