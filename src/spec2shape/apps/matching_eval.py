"""Evaluation of matching: the ICT-FaceKit matching test set and the geodesic-error curve.

Test set (as the paper's SMAL matching test, on faces). Identities are drawn from the ICT
Face Model with weights ``α ~ N(0, s²)``, ``s`` larger than in training (default 1.5 vs 1.0:
"sampled with a higher variance"), from a seed distinct from the dataset's, so they are
unseen; each face is carried to the training template (the dataset's decimated
connectivity, rebuilt exactly as the data preparation does, and checked against the file's
faces) and then **remeshed** — 4-1 midpoint subdivision followed by quadric decimation to a
different vertex count per shape, and a random vertex permutation — so that no pair shares
connectivity or vertex order.

Ground truth. A vertex of the remeshed A lies on the template shape S_A; its closest point
there has fixed barycentric coordinates in a template triangle; the same coordinates on S_B
give its true image, whose nearest vertex of the remeshed B is the ground-truth match.

Error (Kim et al. 2011). For a predicted match ``b`` of ``a`` with ground truth ``g(a)``, the
geodesic distance ``d_B(b, g(a)) / √area(B)``; geodesics by the heat method of
``potpourri3d`` (Crane et al. 2013, one prefactored solver per shape, one solve per distinct
ground-truth vertex). The curve is the fraction of matches with error ≤ ε for ε ∈ [0, 0.25].
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spec2shape.errors import InputError
from spec2shape.geometry.checks import largest_component
from spec2shape.geometry.io import clean_mesh
from spec2shape.geometry.remesh import (
    apply_barycentric,
    barycentric_coordinates,
    decimate,
)
from spec2shape.spectral.settings import SpectrumSettings

log = logging.getLogger(__name__)

__all__ = [
    "MatchingPair",
    "cumulative_curve",
    "dataset_matching_set",
    "evaluate_matching",
    "geodesic_errors",
    "ground_truth_map",
    "ict_matching_set",
    "remesh",
]

THRESHOLDS = np.linspace(0.0, 0.25, 51)


@dataclass
class MatchingPair:
    """Two remeshed shapes with their template-connectivity sources (for ground truth)."""

    vertices_a: np.ndarray
    faces_a: np.ndarray
    vertices_b: np.ndarray
    faces_b: np.ndarray
    template_a: np.ndarray
    template_b: np.ndarray
    identity_a: int
    identity_b: int


def remesh(vertices, faces, target_vertices: int, seed: int = 0):
    """New connectivity and vertex order at about ``target_vertices`` vertices.

    4-1 midpoint subdivision (trimesh) quadruples the triangles without moving the surface;
    quadric decimation back to ``target_vertices`` then places vertices where no template
    vertex was; degenerate slivers are dropped (``clean_mesh``, sheets left touching at a
    vertex split apart) and the largest connected piece kept; a seeded permutation shuffles
    the order.
    """
    import trimesh

    v, f = trimesh.remesh.subdivide(np.asarray(vertices, np.float64), np.asarray(faces))
    v, f = decimate(v, f, int(target_vertices), source="matching test shape")
    # Collapses can leave zero-area slivers, which the FEM spectrum refuses; dropping one can
    # leave sheets touching at a vertex (split apart) and a detached crumb (keep the largest).
    for _ in range(4):  # a dropped sliver can expose another; clean until nothing changes
        v, f, report = clean_mesh(
            v, f, source="remeshed matching test shape", split_nonmanifold=True
        )
        if not report.degenerate_faces:
            break
    v, f, _ = largest_component(v, f)
    perm = np.random.default_rng(seed).permutation(len(v))
    inverse = np.empty_like(perm)
    inverse[perm] = np.arange(len(v))
    return v[perm], inverse[f]


def ground_truth_map(template_faces, template_a, template_b, vertices_a, vertices_b) -> np.ndarray:
    """True matches (n_A,) into B of the remeshed A's vertices (module docstring)."""
    from scipy.spatial import cKDTree

    face_idx, bary = barycentric_coordinates(template_a, template_faces, vertices_a)
    image = apply_barycentric(template_b, template_faces, face_idx, bary)
    return cKDTree(vertices_b).query(image)[1]


def geodesic_errors(vertices_b, faces_b, predicted, truth) -> np.ndarray:
    """``d_B(predicted, truth) / √area(B)`` per match (heat-method geodesics, potpourri3d)."""
    import potpourri3d as pp3d

    vb = np.asarray(vertices_b, np.float64)
    fb = np.asarray(faces_b, np.int64)
    tri = vb[fb]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    solver = pp3d.MeshHeatMethodDistanceSolver(vb, fb)
    predicted, truth = np.asarray(predicted), np.asarray(truth)
    errors = np.empty(len(truth))
    for source in np.unique(truth):
        rows = np.flatnonzero(truth == source)
        dist = solver.compute_distance(int(source))
        errors[rows] = dist[predicted[rows]]
    errors[predicted == truth] = 0.0  # the heat method is only approximately 0 at its source
    return np.clip(errors, 0.0, None) / np.sqrt(area.sum())


def cumulative_curve(errors, thresholds=THRESHOLDS) -> np.ndarray:
    """Fraction of errors ≤ ε for each threshold ε."""
    e = np.sort(np.asarray(errors).ravel())
    return np.searchsorted(e, np.asarray(thresholds), side="right") / max(e.size, 1)


def _remeshed_pair(template_a, template_b, faces, ids, rng, resolution_range, seed):
    meshes = []
    for j, shape in zip(ids, (template_a, template_b), strict=True):
        target = int(len(shape) * rng.uniform(*resolution_range))
        meshes.append(remesh(shape, faces, target, seed=seed + int(j)))
    (va, fa), (vb, fb) = meshes
    return MatchingPair(va, fa, vb, fb, template_a, template_b, int(ids[0]), int(ids[1]))


def dataset_matching_set(
    data,
    n_pairs: int = 10,
    seed: int = 2020,
    split: str = "test",
    resolution_range: tuple[float, float] = (0.8, 1.0),
) -> list[MatchingPair]:
    """Pairs of distinct ``split`` shapes of the run's own dataset, remeshed as above.

    The shapes come from the dataset's distribution (no larger spread); use it where no
    generator is available (e.g. the synthetic tubes), :func:`ict_matching_set` for faces.
    """
    rows = data.rows(split)
    rng = np.random.default_rng(seed)
    pairs = []
    for _ in range(n_pairs):
        a, b = rng.choice(rows, size=2, replace=False)
        pairs.append(
            _remeshed_pair(
                data.vertices[a], data.vertices[b], data.faces, (a, b), rng, resolution_range, seed
            )
        )
    return pairs


def ict_matching_set(
    raw_dir,
    data,
    n_pairs: int = 20,
    identity_scale: float = 1.5,
    seed: int = 2020,
    resolution_range: tuple[float, float] = (0.8, 1.0),
) -> list[MatchingPair]:
    """Pairs of distinct unseen ICT identities, remeshed (module docstring).

    Parameters
    ----------
    raw_dir : path-like
        ICT-FaceKit ``FaceXModel/`` folder.
    data : RunData
        The ICT dataset the model was trained on (its template and parameters are reused).
    n_pairs : int
    identity_scale : float
        Standard deviation of the identity weights (training: the file's ``identity_scale``).
    seed : int
    resolution_range : (float, float)
        Remeshed vertex counts as fractions of the template's, drawn per shape.
    """
    from spec2shape.sources.ict_facekit import load_face_model

    params = data.attrs.get("parameters", {})
    if "template_vertices" not in params:
        raise InputError(f"{data.path}: not an ICT-FaceKit dataset (no template_vertices).")
    model = load_face_model(
        Path(raw_dir),
        region=params.get("region", "narrow"),
        n_identity_modes=int(params.get("n_identity_modes", 100)),
        expressions=[],
    )
    if params.get("template_vertices"):
        model = model.to_template(int(params["template_vertices"]))
    if model.faces.shape != data.faces.shape or not np.array_equal(model.faces, data.faces):
        raise InputError(
            f"{data.path}: the rebuilt ICT template differs from the file's connectivity; the "
            "file was prepared with other parameters or library versions."
        )
    rng = np.random.default_rng(seed)
    n_modes = len(model.identity_modes)
    weights = rng.normal(0.0, identity_scale, (2 * n_pairs, n_modes))
    shapes = model.shapes(weights, np.zeros((2 * n_pairs, len(model.expression_modes))))
    n = model.n_vertices
    pairs = []
    for i in range(n_pairs):
        ia, ib = 2 * i, 2 * i + 1
        meshes = []
        for j in (ia, ib):
            target = int(n * rng.uniform(*resolution_range))
            meshes.append(remesh(shapes[j], model.faces, target, seed=seed + j))
        pairs.append(
            MatchingPair(
                meshes[0][0],
                meshes[0][1],
                meshes[1][0],
                meshes[1][1],
                shapes[ia],
                shapes[ib],
                ia,
                ib,
            )
        )
    return pairs


def evaluate_matching(
    model,
    pairs: list[MatchingPair],
    template_faces,
    settings: SpectrumSettings | None = None,
    icp_iterations: int = 100,
    **options,
) -> dict:
    """Geodesic errors of matching from spectrum and of the ICP baseline over ``pairs``.

    Returns a dict with per-method concatenated errors (``errors``), the cumulative curves
    on :data:`THRESHOLDS` (``curves``) and per-method percentages of matches under 0.05,
    0.1 and 0.25 (``percent_under``). The pairs' spectra are computed with ``settings`` (the
    dataset's, ``Run.settings``; default the project's).
    """
    from spec2shape.apps.matching import icp_match, match_from_spectrum

    settings = SpectrumSettings() if settings is None else settings

    k = int(model.hparams.k)
    errors = {"ours": [], "ours_template_nn": [], "icp": []}
    skipped = []
    for i, pair in enumerate(pairs):
        try:
            lam_a = settings.spectrum(pair.vertices_a, pair.faces_a, k, source=f"pair {i} a")
            lam_b = settings.spectrum(pair.vertices_b, pair.faces_b, k, source=f"pair {i} b")
        except ValueError as err:  # a remeshed input the FEM refuses (e.g. a sliver left)
            log.warning("pair %d skipped: %s", i, err)
            skipped.append(i)
            continue
        truth = ground_truth_map(
            template_faces, pair.template_a, pair.template_b, pair.vertices_a, pair.vertices_b
        )
        ours = match_from_spectrum(
            model,
            pair.vertices_a,
            lam_a,
            pair.vertices_b,
            lam_b,
            pair.faces_a,
            pair.faces_b,
            **options,
        )
        icp, _ = icp_match(pair.vertices_a, pair.vertices_b, icp_iterations)
        for name, p2p in (
            ("ours", ours["p2p"]),
            ("ours_template_nn", ours["template_p2p"]),
            ("icp", icp),
        ):
            errors[name].append(geodesic_errors(pair.vertices_b, pair.faces_b, p2p, truth))
        log.info(
            "pair %d/%d: mean geodesic error ours %.4f, ICP %.4f",
            i + 1,
            len(pairs),
            errors["ours"][-1].mean(),
            errors["icp"][-1].mean(),
        )
    if not errors["ours"]:
        raise InputError(
            f"matching evaluation: all {len(pairs)} pairs were skipped (the warnings above name "
            "each input's defect); no geodesic errors to report."
        )
    errors = {name: np.concatenate(v) for name, v in errors.items()}
    return {
        "errors": errors,
        "thresholds": THRESHOLDS,
        "curves": {name: cumulative_curve(e) for name, e in errors.items()},
        "percent_under": {
            name: {f"{t:g}": float(100 * np.mean(e <= t)) for t in (0.05, 0.1, 0.25)}
            for name, e in errors.items()
        },
        "mean_error": {name: float(e.mean()) for name, e in errors.items()},
        "skipped_pairs": skipped,
    }
