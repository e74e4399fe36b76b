"""SMAL animals (Zuffi et al., CVPR 2017): shapes from the articulated quadruped model.

The body model itself (reading the chumpy pickles, :class:`SMALModel`, :func:`lbs`) lives in
:mod:`spec2shape.geometry.smal`, shared with the SMAL latent; this module samples animals
from it and writes the dataset.

Generation (:func:`generate_smal`)
----------------------------------
``n_shapes`` animals (paper: 4,430) split equally over the families (886 each); per animal
``β ~ N(μ_f, Σ_f)`` of its family (test animals optionally from ``N(μ_f, s·Σ_f)``, a
higher-variance set for the matching test) and a random pose: the root rotation is zero
(spectra are rotation invariant), every other joint rotates about a uniformly random axis
by an angle uniform in ``[0, max_angle]`` (default 0.3 rad ≈ 17°, which keeps limbs, tail,
neck and ears clear of self-intersection). Posing is linear blend skinning
(:func:`lbs`: Rodrigues' formula and the kinematic chain, the torch implementation of
:mod:`spec2shape.geometry.skinning` evaluated in float64). The prepared file also stores the
model itself (``smal_model/``, :mod:`spec2shape.data.smal_model`) for the SMAL latent.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from spec2shape.errors import InputError
from spec2shape.geometry.sampling import vertex_subset
from spec2shape.geometry.smal import SMALModel, lbs, load_smal_families, load_smal_model
from spec2shape.sources.common import DEFAULT_OPTIONS, PrepOptions, build_or_resume, random_split

__all__ = [
    "SMAL_FAMILIES",
    "SMAL_N_SHAPES",
    "sample_betas",
    "sample_poses",
    "generate_smal",
    "prepare_smal",
]

log = logging.getLogger(__name__)

SMAL_FAMILIES = ("felidae", "canidae", "equidae", "bovidae", "hippopotamidae")
SMAL_N_SHAPES = 4430


# --------------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------------


def sample_betas(mean, cov, n: int, rng: np.random.Generator, scale: float = 1.0) -> np.ndarray:
    """``n`` draws of ``N(mean, scale · cov)`` (eigen-decomposition; tiny negative
    eigenvalues of a numerically indefinite covariance are clipped to 0).

    Returns
    -------
    ndarray, float64, shape (n, len(mean))
    """
    mean = np.asarray(mean, dtype=np.float64)
    cov = np.asarray(cov, dtype=np.float64)
    w, U = np.linalg.eigh(0.5 * (cov + cov.T))
    if w.min() < -1e-8 * max(w.max(), 1e-300):
        raise InputError(
            f"family covariance is not positive semi-definite (eigenvalue {w.min():.3g})"
        )
    root = U * np.sqrt(np.clip(w, 0.0, None) * scale)
    return mean + rng.standard_normal((n, mean.size)) @ root.T


def sample_poses(
    n_joints: int, n: int, rng: np.random.Generator, max_angle: float = 0.3
) -> np.ndarray:
    """Random poses: root fixed, other joints about a uniform random axis by an angle
    uniform in ``[0, max_angle]`` radians.

    Returns
    -------
    ndarray, float64, shape (n, n_joints, 3)
        Axis-angle vectors.
    """
    axis = rng.standard_normal((n, n_joints, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = rng.uniform(0.0, max_angle, (n, n_joints, 1))
    pose = axis * angle
    pose[:, 0] = 0.0
    return pose


def generate_smal(
    model: SMALModel,
    means: np.ndarray,
    covs: np.ndarray,
    *,
    n_shapes: int = SMAL_N_SHAPES,
    fractions: Sequence[float] = (0.8, 0.1, 0.1),
    test_cov_scale: float = 1.0,
    max_angle: float = 0.3,
    seed: int = 0,
    progress: bool = True,
) -> dict[str, np.ndarray]:
    """Sample SMAL animals (see the module docstring).

    Parameters
    ----------
    model : SMALModel
    means, covs : ndarray, shapes (F, b), (F, b, b)
        Family Gaussians (:func:`load_smal_families`), ``b <= model.n_betas``.
    n_shapes : int
        Total animals, split as equally as possible over the F families (the first
        ``n_shapes % F`` families get one more).
    fractions : (train, val, test)
        Split fractions, applied within each family.
    test_cov_scale : float
        Test animals' betas are drawn from ``N(μ_f, test_cov_scale · Σ_f)``.
    max_angle : float
        Pose bound, radians.
    seed : int
    progress : bool

    Returns
    -------
    dict
        ``vertices`` (N, n, 3) float32, ``betas`` (N, b), ``pose`` (N, J, 3), ``family``
        (N,) int64, ``split`` (N,) str.
    """
    F, b = means.shape
    if b > model.n_betas:
        raise InputError(
            f"family Gaussians have {b} betas, the model only {model.n_betas} shape directions"
        )
    ss_split, ss_beta, ss_pose = np.random.SeedSequence(seed).spawn(3)
    counts = np.full(F, n_shapes // F) + (np.arange(F) < n_shapes % F)
    family = np.repeat(np.arange(F), counts)
    split = np.empty(n_shapes, dtype=object)
    split_seeds = ss_split.generate_state(F)
    for f in range(F):
        rows = np.flatnonzero(family == f)
        split[rows] = random_split(rows.size, fractions, int(split_seeds[f]))
    rng_beta = np.random.default_rng(ss_beta)
    betas = np.empty((n_shapes, b))
    for f in range(F):
        for is_test in (False, True):
            rows = np.flatnonzero((family == f) & ((split == "test") == is_test))
            scale = test_cov_scale if is_test else 1.0
            betas[rows] = sample_betas(means[f], covs[f], rows.size, rng_beta, scale)
    pose = sample_poses(model.n_joints, n_shapes, np.random.default_rng(ss_pose), max_angle)
    vertices = np.empty((n_shapes, model.v_template.shape[0], 3), dtype=np.float32)
    for i in tqdm(range(n_shapes), desc="posing SMAL", disable=not progress):
        vertices[i] = lbs(model, betas[i], pose[i])
    return {
        "vertices": vertices,
        "betas": betas,
        "pose": pose,
        "family": family,
        "split": split.astype(str),
    }


def prepare_smal(
    model_path: str | Path,
    data_path: str | Path,
    out: str | Path,
    *,
    n_shapes: int = SMAL_N_SHAPES,
    fractions: Sequence[float] = (0.8, 0.1, 0.1),
    test_cov_scale: float = 1.0,
    max_angle: float = 0.3,
    point_fraction: float = 0.2,
    options: PrepOptions = DEFAULT_OPTIONS,
) -> Path:
    """Generate the SMAL dataset file with its ``smal_model/`` group, then its spectra.

    An existing ``out`` is resumed (its missing spectra computed); one without the
    ``smal_model/`` group (made before it was stored) gets it from ``model_path``.

    Parameters
    ----------
    model_path, data_path : path-like
        ``smal_CVPR2017.pkl`` and ``smal_CVPR2017_data.pkl``.
    out : path-like
    n_shapes, fractions, test_cov_scale, max_angle :
        See :func:`generate_smal` (its ``seed``: ``options.seed``).
    point_fraction : float
        Fraction of vertices in the fixed point-cloud subset (``points``, ``point_index``).
    options : PrepOptions
        K, FEM order, workers, seed, overwrite, spectra, progress
        (:class:`~spec2shape.sources.common.PrepOptions`).

    Returns
    -------
    Path
    """
    from spec2shape.data.smal_model import has_smal_model, write_smal_model
    from spec2shape.data.store import write_dataset

    out = Path(out)
    K, seed, progress = options.require_K("prepare_smal"), options.seed, options.progress

    def build() -> None:
        model = load_smal_model(model_path)
        means, covs = load_smal_families(data_path)
        if means.shape[0] != len(SMAL_FAMILIES):
            log.warning(
                "%s: %d families (SMAL has %d); naming them family<i>",
                data_path,
                means.shape[0],
                len(SMAL_FAMILIES),
            )
            names = [f"family{i}" for i in range(means.shape[0])]
        else:
            names = list(SMAL_FAMILIES)
        gen = generate_smal(
            model,
            means,
            covs,
            n_shapes=n_shapes,
            fractions=fractions,
            test_cov_scale=test_cov_scale,
            max_angle=max_angle,
            seed=seed,
            progress=progress,
        )
        point_index = vertex_subset(model.v_template.shape[0], point_fraction, seed)
        write_dataset(
            out,
            vertices=gen["vertices"],
            faces=model.faces,
            K=K,
            split=gen["split"],
            labels={"family": np.asarray(names)[gen["family"]]},
            factors={"betas": gen["betas"], "pose": gen["pose"]},
            points=gen["vertices"][:, point_index],
            point_index=point_index,
            attrs={
                "source": f"{Path(model_path).resolve()}; {Path(data_path).resolve()}",
                "generator": "spec2shape.sources.smal.prepare_smal",
                "length_unit": "m",  # the SMAL model is in metres
                "parameters": {
                    "n_shapes": n_shapes,
                    "fractions": list(fractions),
                    "test_cov_scale": test_cov_scale,
                    "max_angle": max_angle,
                    "point_fraction": point_fraction,
                    "families": names,
                },
                "seed": seed,
            },
            overwrite=options.overwrite,
        )
        write_smal_model(out, model, source=str(Path(model_path).resolve()))

    if out.exists() and not options.overwrite and not has_smal_model(out):
        # A file prepared before the model was stored: add it (checked against the shapes).
        log.info("%s: storing the SMAL model (%s) for the SMAL latent", out, model_path)
        write_smal_model(out, load_smal_model(model_path), str(Path(model_path).resolve()))
    return build_or_resume(out, build, options)
