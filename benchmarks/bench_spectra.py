"""Spectrum benchmark: our P1/P3 FEM vs LaPy (linear FEM) and robust_laplacian, same run.

Meshes: a ~5k-vertex open mesh (the upper half of a unit icosphere, a cap with boundary)
and the ~10k-vertex closed unit icosphere (subdivision 5), both with their vertices moved
randomly along the sphere (then projected back onto it): an icosphere's exact symmetry
makes repeated eigenvalues that no scanned mesh has, and that cost every Krylov solver an
extra deflation pass. Everything runs on one thread (``OMP_NUM_THREADS=1``, as in the
data-preparation workers). For each method it reports the
median wall time of ``--repeats`` runs and, on the closed sphere, the maximum relative error
of λ1..λk against the analytic l(l+1) (multiplicity 2l+1). It then times data preparation:
``compute_spectra`` (K = ``--prep-k``, default 60; order 3) over a file of ~5k-vertex meshes
in correspondence, with 1 and 2 worker processes: anisotropic scalings of the open cap and,
with ``--ict-dir``, real faces (ICT-FaceKit identities × expressions on a 5,000-vertex
template).

Usage::

    python benchmarks/bench_spectra.py [--k 30] [--repeats 3] [--prep-meshes 12]
        [--prep-k 60] [--skip-prep] [--ict-dir ../shared/data/ict-facekit/FaceXModel]

Prints a Markdown table (paste into docs/benchmarks.md).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before numpy/scipy load their BLAS

import argparse
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy
import scipy.sparse.linalg as sla
import trimesh

import spec2shape
from spec2shape.data.spectra import compute_spectra
from spec2shape.data.store import write_dataset
from spec2shape.spectral import mesh_spectrum
from spec2shape.spectral.eigs import smallest_eigenpairs


def sphere_reference(k: int) -> np.ndarray:
    """λ1..λk of the unit sphere: l(l+1) repeated 2l+1 times, l ≥ 1."""
    values = [lam for l in range(1, 40) for lam in [l * (l + 1)] * (2 * l + 1)]
    return np.asarray(values[:k], dtype=float)


def jittered_sphere(subdivisions: int = 5, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere with vertices moved by ~10 % of an edge and projected back onto the
    sphere: same analytic spectrum, no exact symmetry."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    edge = float(sphere.edges_unique_length.mean())
    rng = np.random.default_rng(seed)
    v = np.asarray(sphere.vertices) + 0.1 * edge * rng.standard_normal(sphere.vertices.shape)
    return v / np.linalg.norm(v, axis=1, keepdims=True), np.asarray(sphere.faces)


def open_cap(subdivisions: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Faces of the jittered unit sphere whose centroid has z > 0, re-indexed (an open cap)."""
    sphere = trimesh.Trimesh(*jittered_sphere(subdivisions), process=False)
    keep = sphere.triangles_center[:, 2] > 0.0
    cap = sphere.submesh([np.flatnonzero(keep)], append=True)
    return np.asarray(cap.vertices), np.asarray(cap.faces)


def lapy_spectrum(vertices, faces, k):
    from lapy import Solver, TriaMesh

    evals, _ = Solver(TriaMesh(vertices, faces), lump=False).eigs(k=k + 1)
    return np.sort(evals)[1:]


def robust_laplacian_spectrum(vertices, faces, k):
    import robust_laplacian

    stiffness, mass = robust_laplacian.mesh_laplacian(vertices, faces)
    evals, _ = smallest_eigenpairs(stiffness.tocsr(), mass.tocsr(), k + 1)
    return evals[1:]


def superlu_p3_spectrum(vertices, faces, k):
    """Order 3 with the SuperLU (COLAMD) factorisation instead of CHOLMOD."""
    from spec2shape.spectral.fem import fem_matrices

    stiffness, mass = fem_matrices(vertices, faces, order=3)
    evals, _ = smallest_eigenpairs(stiffness, mass, k + 1, backend="superlu")
    return evals[1:]


METHODS = {
    "ours P1": lambda v, f, k: mesh_spectrum(v, f, k=k, order=1),
    "ours P3 (CHOLMOD)": lambda v, f, k: mesh_spectrum(v, f, k=k, order=3),
    "ours P3 (SuperLU)": superlu_p3_spectrum,
    "LaPy P1": lapy_spectrum,
    "robust_laplacian": robust_laplacian_spectrum,
}


def timed(fn, repeats):
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def bench_methods(k: int, repeats: int) -> list[str]:
    cap_v, cap_f = open_cap()
    sphere_v, sphere_f = jittered_sphere()
    meshes = {
        f"open cap ({len(cap_v)} v)": (cap_v, cap_f),
        f"closed sphere ({len(sphere_v)} v)": (sphere_v, sphere_f),
    }
    reference = sphere_reference(k)
    rows = [
        f"| method | {' | '.join(meshes)} [s] | sphere max rel. err λ1..λ{k} |",
        "|---|---|---|---|",
    ]
    print("\n".join(rows), flush=True)
    for name, fn in METHODS.items():
        cells, err = [], ""
        for mesh_name, (v, f) in meshes.items():
            seconds, evals = timed(lambda fn=fn, v=v, f=f: fn(v, f, k), repeats)
            cells.append(f"{seconds:.3f}")
            if mesh_name.startswith("closed"):
                err = f"{np.max(np.abs(evals - reference) / reference):.2e}"
        rows.append(f"| {name} | {' | '.join(cells)} | {err} |")
        print(rows[-1], flush=True)
    return rows


def cap_family(n_meshes: int) -> tuple[np.ndarray, np.ndarray]:
    """~5k-vertex open caps sharing connectivity: random anisotropic scalings of the cap."""
    v, f = open_cap()
    rng = np.random.default_rng(0)
    # Smooth random anisotropic scalings keep the meshes valid and their spectra distinct.
    scales = 1.0 + 0.2 * rng.uniform(-1, 1, size=(n_meshes, 1, 3))
    return (v[None] * scales).astype(np.float32), f


def ict_family(raw_dir: str, n_meshes: int) -> tuple[np.ndarray, np.ndarray]:
    """Real faces in correspondence: ICT-FaceKit identities × expressions on a 5k template."""
    from spec2shape.sources.ict_facekit import (
        ICTFaceConfig,
        load_face_model,
        sample_face_factors,
    )

    model = load_face_model(raw_dir, n_identity_modes=30).to_template(5000)
    per = 4
    cfg = ICTFaceConfig(n_identities=-(-n_meshes // per), expressions_per_identity=per)
    factors = sample_face_factors(cfg, len(model.identity_modes), model.expression_names)
    shapes = model.shapes(factors["identity_weights"], factors["expression_weights"])
    return shapes[:n_meshes].astype(np.float32), model.faces


def bench_prep(vertices: np.ndarray, faces: np.ndarray, repeats: int, k: int) -> list[str]:
    """compute_spectra throughput (K=k, order 3) with 1 and 2 workers."""
    n_meshes = len(vertices)
    rows = ["| workers | meshes | median time [s] | meshes/s |", "|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            times = []
            for rep in range(repeats):
                path = Path(tmp) / f"prep_{workers}_{rep}.h5"
                write_dataset(path, vertices=vertices, faces=faces, K=k)
                start = time.perf_counter()
                compute_spectra(path, order=3, k=k, workers=workers, progress=False)
                times.append(time.perf_counter() - start)
            median = statistics.median(times)
            rows.append(f"| {workers} | {n_meshes} | {median:.2f} | {n_meshes / median:.2f} |")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--k", type=int, default=30, help="eigenvalues λ1..λk (default 30)")
    parser.add_argument("--repeats", type=int, default=3, help="timing repeats (median)")
    parser.add_argument("--prep-meshes", type=int, default=12, help="meshes in the prep test")
    parser.add_argument("--prep-k", type=int, default=60, help="K of the prep test (default 60)")
    parser.add_argument("--skip-prep", action="store_true", help="skip the prep throughput")
    parser.add_argument(
        "--ict-dir",
        help="ICT-FaceKit FaceXModel/ folder: also time prep on real faces (5k-vertex template)",
    )
    args = parser.parse_args()

    print(
        f"machine: {platform.machine()} {platform.processor() or ''}, "
        f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"spec2shape {spec2shape.__version__}; ARPACK via scipy.sparse.linalg "
        f"({sla.eigsh.__module__})\n"
    )
    bench_methods(args.k, args.repeats)
    if not args.skip_prep:
        families = {"open caps": lambda: cap_family(args.prep_meshes)}
        if args.ict_dir:
            families["ICT faces"] = lambda: ict_family(args.ict_dir, args.prep_meshes)
        for name, make in families.items():
            vertices, faces = make()
            print(
                f"\nData preparation (compute_spectra, K={args.prep_k}, order 3), {name}, "
                f"{vertices.shape[1]} vertices, {len(faces)} faces:\n"
            )
            print("\n".join(bench_prep(vertices, faces, args.repeats, args.prep_k)), flush=True)


if __name__ == "__main__":
    from spec2shape.cli import user_errors

    with user_errors("bench_spectra"):  # bad input: one message, exit status 2
        main()
