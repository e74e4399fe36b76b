"""Synthetic 2D family ("synthetic2d"): star-shaped planar domains.

Star-shaped planar domains with a smooth random boundary ``r(θ) = s (1 + Σ_{m=1}^{M}
a_m cos mθ + b_m sin mθ)``, ``a_m, b_m ~ N(0, (σ/m)²)`` (draws with ``min r < 0.35 s`` are
redrawn), sampled at ``n_boundary`` equally spaced angles, so boundary vertex ``j`` of every
shape lies at angle ``2πj/n_boundary``. Their spectra are the Neumann eigenvalues of the
domain, :func:`spec2shape.spectral.planar_spectrum`.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from spec2shape.errors import InputError
from spec2shape.sources.common import PrepOptions, matches_existing, random_split

__all__ = [
    "Synthetic2DConfig",
    "star_contour",
    "sample_contour_factors",
    "generate_synthetic2d",
    "prepare_synthetic2d",
    "SYNTHETIC2D_OPTIONS",
    "polygon_area",
]

log = logging.getLogger(__name__)
# Synthetic shapes have no physical size; they are declared metres (shapes of unit size,
# eigenvalues of order 10-10^3 like COMA's faces in metres), so the objective in metres
# weighs their terms as the paper's alpha does on COMA.
LENGTH_UNIT = "m"


@dataclass
class Synthetic2DConfig:
    """Parameters of the 2D synthetic family (stored as provenance in the file).

    Attributes
    ----------
    n_shapes : int
    n_boundary : int
        Boundary vertices per contour (in correspondence: vertex j at angle 2πj/n_boundary).
    n_harmonics : int
        Fourier terms ``M`` of the radius function.
    sigma : float
        Standard deviation of the first harmonic's coefficients; harmonic ``m`` has ``σ/m``.
    scale_range : (float, float)
        Uniform range of the overall scale ``s``.
    min_radius : float
        Draws with ``min r(θ) < min_radius · s`` are redrawn (keeps the domain fat).
    target_triangles : int
        The interior triangulation of the spectrum uses triangles of area at most
        ``polygon area / target_triangles``. Measured on these domains (P3, K = 60) against
        ``area / 6000``: max relative eigenvalue error 5e-4 at 200, 1e-4 at 400, 2e-5 at 800.
    """

    n_shapes: int = 2000
    n_boundary: int = 128
    n_harmonics: int = 6
    sigma: float = 0.15
    scale_range: tuple[float, float] = (0.8, 1.25)
    min_radius: float = 0.35
    target_triangles: int = 400
    seed: int = 0
    fractions: tuple[float, float, float] = (0.8, 0.1, 0.1)

    def __post_init__(self):
        if self.n_boundary < 8:
            raise InputError(
                f"synthetic2d: n_boundary={self.n_boundary} is too small; use at least 8 "
                "boundary vertices (4x n_harmonics or more resolves the contour)."
            )
        if self.n_shapes < 1 or self.n_harmonics < 1:
            raise InputError(
                f"synthetic2d: n_shapes={self.n_shapes} and n_harmonics={self.n_harmonics} "
                "must both be >= 1."
            )


def star_contour(a: np.ndarray, b: np.ndarray, scale: float, n_boundary: int) -> np.ndarray:
    """Boundary polygon of the star-shaped domain ``r(θ) = s (1 + Σ a_m cos mθ + b_m sin mθ)``.

    Parameters
    ----------
    a, b : ndarray, float, shape (M,)
        Cosine and sine coefficients of harmonics 1..M.
    scale : float
        Overall scale ``s``.
    n_boundary : int

    Returns
    -------
    boundary : ndarray, float64, shape (n_boundary, 2)
        Counter-clockwise vertices at angles ``2πj/n_boundary`` (a simple polygon when
        ``r > 0``, since every ray from the origin meets it once).
    """
    theta = 2.0 * np.pi * np.arange(n_boundary) / n_boundary
    m = np.arange(1, len(a) + 1)
    r = scale * (1.0 + np.cos(np.outer(theta, m)) @ a + np.sin(np.outer(theta, m)) @ b)
    return np.stack([r * np.cos(theta), r * np.sin(theta)], axis=1)


def sample_contour_factors(cfg: Synthetic2DConfig) -> dict[str, np.ndarray]:
    """Draw the Fourier coefficients and scales of all contours (deterministic from the seed).

    Returns
    -------
    dict with ``a``, ``b`` (N, M) float64 and ``scale`` (N,) float64.
    """
    rng = np.random.default_rng(cfg.seed)
    m = np.arange(1, cfg.n_harmonics + 1)
    theta = 2.0 * np.pi * np.arange(cfg.n_boundary) / cfg.n_boundary
    cos_t, sin_t = np.cos(np.outer(theta, m)), np.sin(np.outer(theta, m))
    a = np.empty((cfg.n_shapes, cfg.n_harmonics))
    b = np.empty_like(a)
    for i in range(cfg.n_shapes):
        while True:
            ai = rng.normal(0.0, cfg.sigma / m)
            bi = rng.normal(0.0, cfg.sigma / m)
            if (1.0 + cos_t @ ai + sin_t @ bi).min() >= cfg.min_radius:
                break
        a[i], b[i] = ai, bi
    scale = rng.uniform(*cfg.scale_range, cfg.n_shapes)
    return {"a": a, "b": b, "scale": scale}


def generate_synthetic2d(cfg: Synthetic2DConfig) -> dict:
    """Generate the 2D contours in memory.

    Returns
    -------
    dict with ``vertices`` (N, n_boundary, 2) float64, ``split`` (N,) str and ``factors``
    (``style_scale`` (N,), ``style_a_m`` / ``style_b_m`` (N,) for m = 1..M).
    """
    coef = sample_contour_factors(cfg)
    vertices = np.stack(
        [
            star_contour(coef["a"][i], coef["b"][i], coef["scale"][i], cfg.n_boundary)
            for i in range(cfg.n_shapes)
        ]
    )
    factors = {"style_scale": coef["scale"]}
    for m in range(cfg.n_harmonics):
        factors[f"style_a_{m + 1}"] = coef["a"][:, m]
        factors[f"style_b_{m + 1}"] = coef["b"][:, m]
    split = random_split(cfg.n_shapes, cfg.fractions, seed=cfg.seed)
    return {"vertices": vertices, "split": split, "factors": factors}


def polygon_area(boundary: np.ndarray) -> float:
    """Area of a simple polygon (n, 2) by the shoelace formula (either orientation)."""
    x, y = boundary[:, 0], boundary[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _planar_one(boundary: np.ndarray, k: int, order: int, target_triangles: int):
    """Neumann spectrum of one planar domain (module level so a process pool can run it)."""
    from spec2shape.spectral import planar_spectrum

    max_area = polygon_area(boundary) / target_triangles
    return planar_spectrum(boundary, k=k, order=order, max_area=max_area)


# 60 cubic planar eigenvalues per contour, 2 processes.
SYNTHETIC2D_OPTIONS = PrepOptions(K=60, workers=2)


def prepare_synthetic2d(
    path: str | Path,
    n_shapes: int = 2000,
    n_boundary: int = 128,
    n_harmonics: int = 6,
    target_triangles: int = 400,
    chunk_size: int = 64,
    options: PrepOptions = SYNTHETIC2D_OPTIONS,
) -> Path:
    """Generate the 2D synthetic dataset file and fill its planar-domain spectra (resumable).

    The file stores the boundary contours as ``vertices`` (N, n_boundary, 2) with an empty
    shared ``faces`` (0, 3) array (the interior triangulation is an implementation detail of
    the spectrum and differs per shape) and root attribute ``geometry = "planar_contour"``.
    ``evals`` holds the Neumann eigenvalues λ1..λK of the enclosed domain
    (:func:`spec2shape.spectral.planar_spectrum`, Lagrange order ``order``), filled chunk by
    chunk: a rerun with the same arguments computes only the rows not yet done.

    Parameters
    ----------
    path : path-like
    n_shapes, n_boundary, n_harmonics : int
        See :class:`Synthetic2DConfig`.
    target_triangles : int
        The spectrum's interior triangles have area at most ``polygon area /
        target_triangles`` (see :class:`Synthetic2DConfig`).
    chunk_size : int
        Rows written (and flagged done) together.
    options : PrepOptions
        K (eigenvalues per shape), FEM order, workers, seed, overwrite, spectra (False:
        contours only), progress; default K = 60 with 2 workers.

    Returns
    -------
    Path
    """
    import h5py
    from tqdm.auto import tqdm

    from spec2shape.data.pool import WorkerPool
    from spec2shape.data.store import spec2shape_version, write_dataset

    path = Path(path)
    K, order, seed = options.require_K("prepare_synthetic2d"), options.order, options.seed
    workers, progress = options.workers, options.progress
    cfg = Synthetic2DConfig(
        n_shapes=n_shapes,
        n_boundary=n_boundary,
        n_harmonics=n_harmonics,
        target_triangles=target_triangles,
        seed=seed,
    )
    params = {**asdict(cfg), "K": int(K), "order": int(order)}
    generator = "spec2shape.sources.synthetic.prepare_synthetic2d"
    if options.overwrite or not matches_existing(path, generator, params):
        data = generate_synthetic2d(cfg)
        write_dataset(
            path,
            vertices=data["vertices"],
            faces=np.zeros((0, 3), dtype=np.int64),
            K=K,
            split=data["split"],
            factors=data["factors"],
            attrs={
                "source": "synthetic star-shaped planar domains",
                "generator": generator,
                "length_unit": LENGTH_UNIT,
                "parameters": params,
                "seed": int(seed),
                "geometry": "planar_contour",
            },
            overwrite=True,
        )
    if not options.spectra:
        return path
    with h5py.File(path, "r") as f:
        todo = np.flatnonzero(~f["evals_done"][()])
        contours = f["vertices"][()].astype(np.float64)
    pool = None
    if workers > 1 and todo.size:
        pool = WorkerPool(workers)  # workers die with this process (spec2shape.data.pool)
    bar = tqdm(total=todo.size, desc=f"planar spectra {path.name}", disable=not progress)
    try:
        for start in range(0, todo.size, chunk_size):
            rows = todo[start : start + chunk_size]
            n = rows.size
            args = ([contours[i] for i in rows], [K] * n, [order] * n, [target_triangles] * n)
            values = np.stack(
                list(pool.map(_planar_one, *args) if pool else map(_planar_one, *args))
            )
            with h5py.File(path, "r+") as f:
                ds = f["evals"]
                ds[rows] = values
                ds.attrs.update(
                    {
                        "discretisation": "fem",
                        "order": int(order),
                        "boundary": "neumann",
                        "normalize": "none",
                        "domain": "planar interior (constrained Delaunay, triangle)",
                        "spec2shape_version": spec2shape_version(),
                    }
                )
                # Flags last: a row counts as done only once its values are on disk.
                f["evals_done"][rows] = True
            bar.update(n)
    finally:
        bar.close()
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    return path
