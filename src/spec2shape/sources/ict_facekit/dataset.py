"""The COMA-like ICT-FaceKit dataset: sampling identities and expressions (in and out of
distribution), the resolution variants and :func:`prepare_ict_face`; the maths and the
protocol are in the package docstring.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from spec2shape.data.pool import WorkerPool
from spec2shape.errors import InputError
from spec2shape.sources.common import PrepOptions, build_or_resume
from spec2shape.sources.ict_facekit.model import (
    LENGTH_UNIT,
    N_IDENTITY_FILES,
    REGIONS,
    UPSTREAM,
    load_face_model,
)

__all__ = [
    "ICTFaceConfig",
    "PROTOCOLS",
    "sample_face_factors",
    "sample_sequence_factors",
    "sample_ood_factors",
    "prepare_ict_face",
    "ICT_OPTIONS",
]

log = logging.getLogger(__name__)
# 60 cubic eigenvalues per face, 2 processes (parsing, decimation and spectra).
ICT_OPTIONS = PrepOptions(K=60, workers=2)


@dataclass
class ICTFaceConfig:
    """Sizes and sampling parameters of the ICT face dataset (stored as provenance).

    Attributes
    ----------
    region : {"narrow", "full"}
    template_vertices : int or None
        Decimated template size (None keeps the full-resolution region: 6,706 / 9,409).
    n_identity_modes : int
        Identity files used (1..100).
    expressions : list of str or None
        Blendshapes used (None: all in ``vertex_indices.json``).
    n_identities : int
        Synthetic identities (subjects).
    n_expression_types : int
        Expression prototypes shared by all identities (type 0 is neutral).
    expressions_per_identity : int
        Distinct prototypes per identity (≤ n_expression_types).
    max_active : int
        A prototype activates 1..max_active blendshapes.
    identity_scale : float
        ``s_id``: identity weights are ``N(0, s_id²)``.
    intensity_range : (float, float)
        Per-shape expression intensity multiplying the prototype weights.
    resolutions : list of int
        Vertex counts of the test-shape resolution variants.
    point_fraction : float
        Fraction of template vertices in the fixed ``point_index`` subset.
    nonuniform_strength : float
        Log max/min density ratio of the non-uniform test point clouds.
    fractions : (float, float, float)
        Identity split fractions (train, val, test).
    ood_identities : int
        Identities of the ``ood_identity`` split (0: none), drawn ``N(0, ood_identity_scale²)``.
    ood_identity_scale : float
    ood_expression_identities : int
        Identities of the ``ood_expression`` split (0: none), drawn as in training.
    ood_expression_types : int
        New expression prototypes of that split (combinations unused in training).
    ood_max_active : int or None
        A new prototype activates 1..ood_max_active blendshapes (None: ``max_active``).
    protocol : {"random", "sequences"}
        ``"random"``: ``n_identities`` identities split by ``fractions``, each showing
        ``expressions_per_identity`` random prototypes at one random intensity.
        ``"sequences"`` (COMA's protocol, :func:`sample_sequence_factors`): every identity
        performs all ``n_expression_types`` expressive prototypes (no neutral type) as a
        sequence of ``frames_per_sequence`` frames from onset to the extreme expression;
        identities are split by count (``identities_per_split``), and the validation and
        test identities are sub-sampled to ``eval_shapes`` frames each.
    frames_per_sequence : int
        ``"sequences"``: frames per expression sequence (intensity j / F, j = 1..F).
    identities_per_split : (int, int, int)
        ``"sequences"``: identities in train, val, test (COMA: 11 train, 1 test subject).
    eval_shapes : int
        ``"sequences"``: shapes kept per validation / test identity, evenly spaced over its
        frames (COMA's test set: 100 shapes).
    subject_variation : float
        ``"sequences"``: each identity performs prototype ``t`` with the active blendshape
        weights multiplied by its own ``U(1 − subject_variation, 1)`` factors.
    folds : int
        ``"sequences"``: leave-one-subject-out folds stored in the file (0: none, the plain
        split). With F ≥ 2 folds (needs ``identities_per_split = (n − 2, 1, 1)``) the fold
        subjects are the last F identities, ``S = (n − 1, n − 2, …, n − F)``; fold i tests
        on ``S[i]`` and validates on ``S[(i + 1) mod F]``, the other n − 2 identities train.
        Every fold subject keeps all its frames (they train in the other folds) and the
        ``eval_shapes`` sub-sample is marked for when it is validated or tested; the
        resolution variants and non-uniform clouds cover every fold subject's sub-sample.
        Fold 0 (test n − 1, val n − 2) is the plain file's split, with the same shapes.
    """

    region: str = "narrow"
    template_vertices: int | None = 2000
    n_identity_modes: int = N_IDENTITY_FILES
    expressions: list[str] | None = None
    n_identities: int = 100
    n_expression_types: int = 12
    expressions_per_identity: int = 5
    max_active: int = 3
    identity_scale: float = 1.0
    intensity_range: tuple[float, float] = (0.3, 1.0)
    resolutions: list[int] = field(default_factory=lambda: [1000, 500, 200])
    point_fraction: float = 0.2
    nonuniform_strength: float = 3.0
    fractions: tuple[float, float, float] = (0.8, 0.1, 0.1)
    seed: int = 0
    ood_identities: int = 0
    ood_identity_scale: float = 2.0
    ood_expression_identities: int = 0
    ood_expression_types: int = 12
    ood_max_active: int | None = None
    protocol: str = "random"
    frames_per_sequence: int = 14
    identities_per_split: tuple[int, int, int] = (11, 1, 1)
    eval_shapes: int = 100
    subject_variation: float = 0.3
    folds: int = 0

    def __post_init__(self):
        if self.protocol not in PROTOCOLS:
            raise InputError(
                f"ict_face: protocol must be one of {PROTOCOLS}, got {self.protocol!r}."
            )
        if self.protocol == "sequences":
            counts = tuple(int(c) for c in self.identities_per_split)
            if len(counts) != 3 or min(counts) < 0 or counts[0] < 1:
                raise InputError(
                    f"ict_face: identities_per_split must be three counts (train >= 1, val, "
                    f"test >= 0), got {self.identities_per_split!r}."
                )
            if self.frames_per_sequence < 1 or self.eval_shapes < 1:
                raise InputError(
                    f"ict_face: frames_per_sequence={self.frames_per_sequence} and eval_shapes="
                    f"{self.eval_shapes} must be >= 1."
                )
            if not 0 <= self.subject_variation < 1:
                raise InputError(
                    f"ict_face: subject_variation must lie in [0, 1), got {self.subject_variation}."
                )
            if self.has_ood:
                raise InputError(
                    "ict_face: the out-of-distribution splits (ood_*) are not defined for "
                    "protocol='sequences'."
                )
            self.identities_per_split = counts
            self.n_identities = sum(counts)
            if self.folds != 0 and (
                self.folds < 2 or counts[1:] != (1, 1) or self.folds > self.n_identities
            ):
                raise InputError(
                    f"ict_face: folds={self.folds}: leave-one-subject-out folds need folds >= 2 "
                    f"(or 0: none), at most n_identities={self.n_identities}, and "
                    f"identities_per_split=(n - 2, 1, 1) (got {counts})."
                )
        elif self.folds:
            raise InputError("ict_face: folds are defined for protocol='sequences' only.")
        if self.region not in REGIONS:
            raise InputError(
                f"ict_face: region must be one of {sorted(REGIONS)}, got {self.region!r}."
            )
        if not 1 <= self.expressions_per_identity <= self.n_expression_types:
            raise InputError(
                f"ict_face: expressions_per_identity={self.expressions_per_identity} must lie in "
                f"[1, n_expression_types={self.n_expression_types}]."
            )
        if self.n_identities < 1 or self.max_active < 1:
            raise InputError(
                f"ict_face: n_identities={self.n_identities} and max_active={self.max_active} "
                "must be >= 1."
            )
        if min(self.ood_identities, self.ood_expression_identities) < 0 or (
            self.ood_expression_identities and self.ood_expression_types < 1
        ):
            raise InputError(
                f"ict_face: ood_identities={self.ood_identities} and ood_expression_identities="
                f"{self.ood_expression_identities} must be >= 0, and ood_expression_types="
                f"{self.ood_expression_types} >= 1 when the latter is used."
            )

    @property
    def has_ood(self) -> bool:
        return self.ood_identities > 0 or self.ood_expression_identities > 0

    def parameters(self, K: int) -> dict:
        """Provenance parameters; the out-of-distribution options only when used, so files
        made before they existed keep matching their parameters."""
        params = {**asdict(self), "K": int(K)}
        if not self.has_ood:
            for key in [k for k in params if k.startswith("ood_")]:
                del params[key]
        if self.protocol == "random":
            for key in _SEQUENCE_KEYS:
                del params[key]
        else:
            params["identities_per_split"] = list(self.identities_per_split)
            for key in _RANDOM_ONLY_KEYS:
                del params[key]
        if not self.folds:  # files made before folds existed keep matching
            params.pop("folds", None)
        return params

    def fold_subjects(self) -> list[int]:
        """The fold subjects ``S`` (``folds``; empty without folds): fold i tests ``S[i]``."""
        return [self.n_identities - 1 - i for i in range(self.folds)]


PROTOCOLS = ("random", "sequences")
# Options of one protocol only: left out of the other's provenance (older files keep matching).
_SEQUENCE_KEYS = (
    "folds",
    "protocol",
    "frames_per_sequence",
    "identities_per_split",
    "eval_shapes",
    "subject_variation",
)
_RANDOM_ONLY_KEYS = ("expressions_per_identity", "intensity_range", "fractions")


def _draw_prototypes(rng, n_types: int, n_ex: int, max_active: int, names, exclude=()):
    """Expression prototypes: each activates 1..max_active distinct blendshapes with weights
    in [0.5, 1]. Returns (n_types, n_ex) weights and their names; active sets in ``exclude``
    (frozensets of blendshape indices) are redrawn."""
    weights = np.zeros((n_types, n_ex))
    labels = []
    exclude = set(exclude)
    for t in range(n_types):
        for _ in range(1000):
            n_active = int(rng.integers(1, min(max_active, n_ex) + 1))
            active = np.sort(rng.choice(n_ex, size=n_active, replace=False))
            if frozenset(active.tolist()) not in exclude:
                break
        else:
            raise InputError(
                f"ict_face: could not draw an expression combination outside {len(exclude)} "
                f"used ones from {n_ex} blendshapes with max_active={max_active}; raise "
                "ood_max_active or use more expressions."
            )
        exclude.add(frozenset(active.tolist()))
        weights[t, active] = rng.uniform(0.5, 1.0, n_active)
        labels.append("+".join(names[j] for j in active))
    return weights, labels


def _assign(rng, n_identities: int, per: int, n_types: int, intensity_range):
    """Per identity ``per`` distinct prototype ids and per-shape intensities."""
    types = np.stack(
        [rng.choice(n_types, size=per, replace=False) for _ in range(n_identities)]
    ).ravel()
    return types, rng.uniform(*intensity_range, types.size)


def sample_face_factors(cfg: ICTFaceConfig, n_id_modes: int, expression_names: list[str]):
    """Draw identities, expression prototypes and the per-shape assignment (deterministic).

    Returns
    -------
    dict with
        ``identity_weights`` (N, n_id_modes) float64, ``expression_weights`` (N, n_ex)
        float64, ``intensity`` (N,) float64, ``identity`` (N,) int64, ``expression`` (N,)
        int64 prototype id, ``expression_name`` (N,) str (``"neutral"`` or active blendshapes
        joined by ``+``), with N = n_identities * expressions_per_identity, identity-major.
    """
    n_ex = len(expression_names)
    id_rng, proto_rng, shape_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(cfg.seed).spawn(3)
    )
    ids = id_rng.normal(0.0, cfg.identity_scale, (cfg.n_identities, n_id_modes))
    expressive, names = _draw_prototypes(
        proto_rng, cfg.n_expression_types - 1, n_ex, cfg.max_active, expression_names
    )
    prototypes = np.concatenate([np.zeros((1, n_ex)), expressive])
    proto_names = ["neutral", *names]
    per = cfg.expressions_per_identity
    types, intensity = _assign(
        shape_rng, cfg.n_identities, per, cfg.n_expression_types, cfg.intensity_range
    )
    intensity[types == 0] = 0.0
    identity = np.repeat(np.arange(cfg.n_identities), per)
    return {
        "identity_weights": ids[identity],
        "expression_weights": prototypes[types] * intensity[:, None],
        "intensity": intensity,
        "identity": identity.astype(np.int64),
        "expression": types.astype(np.int64),
        "expression_name": np.asarray([proto_names[t] for t in types]),
        "prototypes": prototypes,
    }


def sample_sequence_factors(cfg: ICTFaceConfig, n_id_modes: int, expression_names: list[str]):
    """COMA-like expression sequences (``cfg.protocol == "sequences"``; deterministic).

    ``cfg.n_expression_types`` prototypes ("extreme expressions", each 1..``max_active``
    blendshapes with weights in [0.5, 1]) are shared by all identities, as COMA's 12
    expressions are performed by every subject. Identity ``s`` performs prototype ``t`` with
    its own weights ``w_t ⊙ u_{s,t}``, ``u ~ U(1 − subject_variation, 1)`` per blendshape,
    as a sequence of ``F = frames_per_sequence`` frames at intensities ``j / F``,
    ``j = 1..F`` (onset → extreme). Identities ``0 .. n_train − 1`` are training, then
    ``n_val`` validation and ``n_test`` test identities (unseen in training); each
    validation / test identity keeps ``eval_shapes`` of its frames, evenly spaced in
    sequence order.

    With ``cfg.folds`` (leave-one-subject-out, :class:`ICTFaceConfig`) every fold subject
    keeps all its frames; ``split`` is fold 0's, with ``"unused"`` for the fold subjects'
    frames outside the sub-sample in that fold.

    Returns
    -------
    dict
        The fields of :func:`sample_face_factors` (``expression`` = prototype id 0..T−1,
        ``intensity`` = j / F) plus ``split`` (N,) str; identity-major, then sequence, then
        frame. With folds also ``fold_split`` (folds, N) str (fold i's assignment: train,
        val, test or unused), ``fold_test``, ``fold_val`` (folds,) int64 identities and
        ``eval_rows`` (rows of every fold subject's sub-sample, ascending).
    """
    n_ex = len(expression_names)
    n_train, n_val, n_test = cfg.identities_per_split
    id_rng, proto_rng, shape_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(cfg.seed).spawn(3)
    )
    ids = id_rng.normal(0.0, cfg.identity_scale, (cfg.n_identities, n_id_modes))
    prototypes, names = _draw_prototypes(
        proto_rng, cfg.n_expression_types, n_ex, cfg.max_active, expression_names
    )
    n_types, n_frames = cfg.n_expression_types, cfg.frames_per_sequence
    jitter = shape_rng.uniform(1.0 - cfg.subject_variation, 1.0, (cfg.n_identities, n_types, n_ex))
    t = np.arange(1, n_frames + 1) / n_frames
    split_of = np.repeat(["train", "val", "test"], [n_train, n_val, n_test])
    fold_subjects = cfg.fold_subjects()
    out = {k: [] for k in ("identity", "expression", "intensity", "split", "subsample")}
    for s in range(cfg.n_identities):
        types = np.repeat(np.arange(n_types), n_frames)
        frames = np.tile(t, n_types)
        sub = np.ones(types.size, dtype=bool)
        if cfg.eval_shapes < types.size:
            keep = np.round(np.linspace(0, types.size - 1, cfg.eval_shapes)).astype(np.int64)
            sub = np.zeros(types.size, dtype=bool)
            sub[keep] = True
        if split_of[s] != "train" and s not in fold_subjects:
            types, frames, sub = types[sub], frames[sub], sub[sub]
        split = np.full(types.size, split_of[s], dtype=object)
        if split_of[s] != "train":
            split[~sub] = "unused"  # a fold subject's frames outside the sub-sample
        out["identity"].append(np.full(types.size, s, dtype=np.int64))
        out["expression"].append(types.astype(np.int64))
        out["intensity"].append(frames)
        out["split"].append(split.astype(str))
        out["subsample"].append(sub)
    fac = {k: np.concatenate(v) for k, v in out.items()}
    subsample = fac.pop("subsample")
    if fold_subjects:
        ident = fac["identity"]
        fold_split = np.full((len(fold_subjects), ident.size), "train", dtype=object)
        fold_test = np.asarray(fold_subjects, dtype=np.int64)
        fold_val = np.roll(fold_test, -1)  # S[(i + 1) mod F]
        for i, (test, val) in enumerate(zip(fold_test, fold_val, strict=True)):
            for subject, name in ((test, "test"), (val, "val")):
                mine = ident == subject
                fold_split[i, mine & subsample] = name
                fold_split[i, mine & ~subsample] = "unused"
        fac["fold_split"] = fold_split.astype(str)
        fac["fold_test"], fac["fold_val"] = fold_test, fold_val
        fac["eval_rows"] = np.flatnonzero(np.isin(ident, fold_test) & subsample)
    identity, types = fac["identity"], fac["expression"]
    fac["identity_weights"] = ids[identity]
    fac["expression_weights"] = (
        prototypes[types] * jitter[identity, types] * fac["intensity"][:, None]
    )
    fac["expression_name"] = np.asarray([names[i] for i in types])
    fac["prototypes"] = prototypes
    return fac


def sample_ood_factors(cfg: ICTFaceConfig, n_id_modes: int, expression_names, prototypes):
    """Draw the out-of-distribution sets (deterministic, independent of the training draws).

    Parameters
    ----------
    cfg : ICTFaceConfig
    n_id_modes : int
    expression_names : list of str
    prototypes : ndarray, shape (n_expression_types, n_ex)
        The training prototypes (``sample_face_factors(...)["prototypes"]``).

    Returns
    -------
    dict
        The fields of :func:`sample_face_factors` for the ``ood_identity`` rows followed by
        the ``ood_expression`` rows, plus ``split`` (N_ood,) str. Identity ids continue after
        ``n_identities``, new prototype ids after ``n_expression_types``.
    """
    n_ex = len(expression_names)
    # Children 3.. of the seed's SeedSequence: sample_face_factors uses children 0..2.
    id_rng, ex_id_rng, proto_rng, shape_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(cfg.seed).spawn(7)[3:]
    )
    per = cfg.expressions_per_identity
    names = ["neutral"] + [
        "+".join(expression_names[j] for j in np.flatnonzero(p)) for p in prototypes[1:]
    ]
    parts = []
    if cfg.ood_identities:
        ids = id_rng.normal(0.0, cfg.ood_identity_scale, (cfg.ood_identities, n_id_modes))
        types, intensity = _assign(
            shape_rng, cfg.ood_identities, per, len(prototypes), cfg.intensity_range
        )
        intensity[types == 0] = 0.0
        parts.append((ids, prototypes, types, intensity, names, "ood_identity", 0))
    if cfg.ood_expression_identities:
        ids = ex_id_rng.normal(0.0, cfg.identity_scale, (cfg.ood_expression_identities, n_id_modes))
        used = [frozenset(np.flatnonzero(p).tolist()) for p in prototypes[1:]]
        new, new_names = _draw_prototypes(
            proto_rng,
            cfg.ood_expression_types,
            n_ex,
            cfg.ood_max_active or cfg.max_active,
            expression_names,
            exclude=used,
        )
        types, intensity = _assign(
            shape_rng,
            cfg.ood_expression_identities,
            min(per, cfg.ood_expression_types),
            cfg.ood_expression_types,
            cfg.intensity_range,
        )
        parts.append((ids, new, types, intensity, new_names, "ood_expression", len(prototypes)))
    out = {k: [] for k in ("identity_weights", "expression_weights", "intensity")}
    out.update(identity=[], expression=[], expression_name=[], split=[])
    next_id = cfg.n_identities
    for ids, protos, types, intensity, labels, split, type_offset in parts:
        n_per = types.size // len(ids)
        identity = np.repeat(np.arange(len(ids)), n_per)
        out["identity_weights"].append(ids[identity])
        out["expression_weights"].append(protos[types] * intensity[:, None])
        out["intensity"].append(intensity)
        out["identity"].append(next_id + identity)
        out["expression"].append(type_offset + types)
        out["expression_name"].append(np.asarray([labels[t] for t in types]))
        out["split"].append(np.full(types.size, split))
        next_id += len(ids)
    widths = {"identity_weights": n_id_modes, "expression_weights": n_ex}
    return {
        key: np.concatenate(v)
        if v
        else np.zeros((0, widths[key]) if key in widths else 0, dtype=np.float64)
        for key, v in out.items()
    }


def _decimate_one(args):
    """Decimate one test shape (module level for the process pool)."""
    from spec2shape.geometry.remesh import decimate

    vertices, faces, target, source = args
    return decimate(vertices, faces, target, source=source)


def prepare_ict_face(
    raw_dir,
    path,
    region: str = "narrow",
    template_vertices: int | None = 2000,
    n_identities: int = 100,
    expressions_per_identity: int = 5,
    n_expression_types: int = 12,
    max_active: int = 3,
    identity_scale: float = 1.0,
    n_identity_modes: int = N_IDENTITY_FILES,
    expressions: list[str] | None = None,
    resolutions=(1000, 500, 200),
    point_fraction: float = 0.2,
    nonuniform_strength: float = 3.0,
    fractions=(0.8, 0.1, 0.1),
    ood_identities: int = 0,
    ood_identity_scale: float = 2.0,
    ood_expression_identities: int = 0,
    ood_expression_types: int = 12,
    ood_max_active: int | None = None,
    protocol: str = "random",
    frames_per_sequence: int = 14,
    identities_per_split=(11, 1, 1),
    eval_shapes: int = 100,
    subject_variation: float = 0.3,
    folds: int = 0,
    options: PrepOptions = ICT_OPTIONS,
) -> Path:
    """Build the ICT face dataset file and compute all spectra (resumable).

    Parameters
    ----------
    raw_dir : path-like
        ICT-FaceKit ``FaceXModel/`` folder (``*.obj`` or ``*.obj.gz``).
    path : path-like
        Output ``.h5`` file.
    region, template_vertices, n_identities, expressions_per_identity, n_expression_types,
    max_active, identity_scale, n_identity_modes, expressions, resolutions, point_fraction,
    nonuniform_strength, fractions, ood_identities, ood_identity_scale,
    ood_expression_identities,
    ood_expression_types, ood_max_active, protocol, frames_per_sequence,
    identities_per_split, eval_shapes, subject_variation, folds
        See :class:`ICTFaceConfig` (the ``ood_*`` options add the out-of-distribution splits
        ``ood_identity`` and ``ood_expression`` after the in-distribution rows;
        ``protocol="sequences"`` is COMA's protocol, :func:`sample_sequence_factors`).
    options : PrepOptions
        K (eigenvalues per shape), FEM order (3 = cubic), workers (processes for OBJ
        parsing, decimation and spectra), seed (:class:`ICTFaceConfig`'s), overwrite,
        spectra, progress; default :data:`ICT_OPTIONS` (K = 60, 2 workers).

    Returns
    -------
    Path

    Notes
    -----
    The file holds ``vertices`` (N, n, 3) float32 in cm with shared ``faces``; ``split`` by
    identity; ``labels/identity``, ``labels/expression`` (prototype id) and
    ``labels/expression_name``; ``factors/identity_weights`` (N, n_id),
    ``factors/expression_weights`` (N, n_ex), ``factors/intensity``; ``points`` =
    ``vertices[:, point_index]`` with the fixed ``point_index``; ``variants/res<R>`` for each
    resolution (test shapes, independently decimated, ``source_index`` = their rows); and
    ``points_nonuniform`` (Nt, p, 3) float32 with ``points_nonuniform_source_index`` (Nt,)
    int64: test shapes resampled with a smoothly varying density (seed ``seed + row``);
    ``linear_model/`` (neutral, identity modes then expression modes on the template; the
    coefficients are ``factors/identity_weights`` then ``factors/expression_weights``).
    A rerun with the same arguments only computes missing spectra.
    """
    from spec2shape.data.linear_model import write_linear_model
    from spec2shape.data.store import write_dataset
    from spec2shape.geometry.sampling import sample_surface_nonuniform, vertex_subset
    from spec2shape.sources.common import matches_existing, random_split

    path = Path(path)
    K, seed = options.require_K("prepare_ict_face"), options.seed
    workers, progress = options.workers, options.progress
    cfg = ICTFaceConfig(
        region=region,
        template_vertices=template_vertices,
        n_identity_modes=n_identity_modes,
        expressions=None if expressions is None else list(expressions),
        n_identities=n_identities,
        n_expression_types=n_expression_types,
        expressions_per_identity=expressions_per_identity,
        max_active=max_active,
        identity_scale=identity_scale,
        resolutions=[int(r) for r in resolutions],
        point_fraction=point_fraction,
        nonuniform_strength=nonuniform_strength,
        fractions=tuple(float(f) for f in fractions),
        seed=seed,
        ood_identities=int(ood_identities),
        ood_identity_scale=float(ood_identity_scale),
        ood_expression_identities=int(ood_expression_identities),
        ood_expression_types=int(ood_expression_types),
        ood_max_active=None if ood_max_active is None else int(ood_max_active),
        protocol=protocol,
        frames_per_sequence=int(frames_per_sequence),
        identities_per_split=tuple(int(c) for c in identities_per_split),
        eval_shapes=int(eval_shapes),
        subject_variation=float(subject_variation),
        folds=int(folds),
    )
    params = cfg.parameters(K)
    generator = "spec2shape.sources.ict_facekit.prepare_ict_face"

    def build() -> None:
        model = load_face_model(
            raw_dir, region, n_identity_modes, cfg.expressions, workers=workers, progress=progress
        )
        if template_vertices is not None:
            model = model.to_template(int(template_vertices))
        if cfg.protocol == "sequences":
            fac = sample_sequence_factors(cfg, n_identity_modes, model.expression_names)
            split = fac["split"]
        else:
            fac = sample_face_factors(cfg, n_identity_modes, model.expression_names)
            split = random_split(
                len(fac["identity"]), cfg.fractions, seed=seed, groups=fac["identity"]
            )
        if cfg.has_ood:
            ood = sample_ood_factors(
                cfg, n_identity_modes, model.expression_names, fac["prototypes"]
            )
            fac = {key: np.concatenate([fac[key], ood[key]]) for key in ood if key != "split"}
            split = np.concatenate([split, ood["split"]])
        vertices = model.shapes(fac["identity_weights"], fac["expression_weights"])
        # Rows that are ever tested: the test split, or every fold subject's sub-sample.
        test_rows = fac["eval_rows"] if cfg.folds else np.flatnonzero(split == "test")
        point_index = vertex_subset(model.n_vertices, fraction=point_fraction, seed=seed)
        variants = {}
        for res in cfg.resolutions:
            jobs = [(vertices[i], model.faces, res, f"ict_face shape {i}") for i in test_rows]
            if workers > 1:
                with WorkerPool(workers) as pool:
                    meshes = list(pool.map(_decimate_one, jobs, chunksize=8))
            else:
                meshes = [_decimate_one(j) for j in jobs]
            variants[f"res{res}"] = {
                "vertices": [m[0] for m in meshes],
                "faces": [m[1] for m in meshes],
                "source_index": test_rows,
            }
        nonuniform = np.stack(
            [
                sample_surface_nonuniform(
                    vertices[i],
                    model.faces,
                    point_index.size,
                    seed=seed + int(i),
                    strength=nonuniform_strength,
                )[0]
                for i in test_rows
            ]
        )
        write_dataset(
            path,
            vertices=vertices,
            faces=model.faces,
            K=K,
            split=split,
            labels={
                "identity": fac["identity"],
                "expression": fac["expression"],
                "expression_name": fac["expression_name"],
            },
            factors={
                "identity_weights": fac["identity_weights"],
                "expression_weights": fac["expression_weights"],
                "intensity": fac["intensity"],
            },
            points=vertices[:, point_index],
            point_index=point_index,
            variants=variants,
            attrs={
                "source": f"ICT-FaceKit FaceXModel ({UPSTREAM}, MIT license), {region} face",
                "generator": generator,
                "parameters": params,
                "seed": int(seed),
                "length_unit": LENGTH_UNIT,
                "expression_modes": json.dumps(model.expression_names),
            },
            overwrite=True,
        )
        write_linear_model(
            path,
            model.neutral,
            np.concatenate([model.identity_modes, model.expression_modes]),
            ["identity_weights", "expression_weights"],
        )
        if cfg.folds:
            _write_folds(path, fac["fold_split"], fac["fold_test"], fac["fold_val"])
        _write_nonuniform(path, nonuniform, test_rows, nonuniform_strength)

    def complete(p: Path) -> bool:
        return matches_existing(p, generator, params) and _has_nonuniform(p)

    return build_or_resume(path, build, options, reuse=complete)


def _has_nonuniform(path: Path) -> bool:
    """True if the last step of the file's construction (``points_nonuniform``) completed."""
    import h5py

    with h5py.File(path, "r") as f:
        return "points_nonuniform_source_index" in f


FOLD_SPLIT_NAMES = ("train", "val", "test", "unused")


def _write_folds(path: Path, fold_split, fold_test, fold_val) -> None:
    """Store the leave-one-subject-out folds (``folds/split`` (F, N) uint8 codes of
    ``FOLD_SPLIT_NAMES``, ``folds/test_identity`` and ``folds/val_identity`` (F,) int64):
    the fold definition is part of the file, read by ``SpectralDataModule(fold=i)``."""
    import h5py

    codes = np.vectorize(FOLD_SPLIT_NAMES.index, otypes=[np.uint8])(np.asarray(fold_split))
    with h5py.File(path, "r+") as f:
        g = f.create_group("folds")
        ds = g.create_dataset("split", data=codes)
        ds.attrs["names"] = json.dumps(list(FOLD_SPLIT_NAMES))
        g.create_dataset("test_identity", data=np.asarray(fold_test, np.int64))
        g.create_dataset("val_identity", data=np.asarray(fold_val, np.int64))
        g.attrs["rule"] = (
            "leave one subject out: fold i tests on identity test_identity[i] and validates on "
            "val_identity[i] (the eval_shapes sub-sample of their frames; their other frames "
            "unused), every other identity trains with all its frames"
        )
        g.attrs["identity_label"] = "labels/identity"


def _write_nonuniform(path: Path, points: np.ndarray, rows: np.ndarray, strength: float) -> None:
    """Add ``points_nonuniform`` (Nt, p, 3) and its source rows to a written dataset file."""
    import h5py

    with h5py.File(path, "r+") as f:
        ds = f.create_dataset("points_nonuniform", data=points.astype(np.float32))
        ds.attrs["sampler"] = "spec2shape.geometry.sampling.sample_surface_nonuniform"
        ds.attrs["strength"] = float(strength)
        f.create_dataset("points_nonuniform_source_index", data=np.asarray(rows, np.int64))
