"""COMA faces (Ranjan et al. 2018) from the raw registrations (PLY scans).

Raw data
--------
COMA holds 12 subjects × 12 expression sequences of FLAME-topology registrations (5,023
vertices, 9,976 faces) as ``<root>/<subject>/<expression>/<expression>.<frame>.ply``
(e.g. ``FaceTalk_170725_00137_TA/bareteeth/bareteeth.000001.ply``), 20,466 meshes in all.

The paper's protocol, implemented by :func:`prepare_coma`:

* **noeye**: the FLAME mesh consists of three connected components, the head and two
  eyeballs (546 vertices each). The eyeballs are not part of the face surface and their
  closed spheres would dominate the spectrum's first modes, so they are removed, with their
  faces, and the head is re-indexed (vertex order kept). They are detected as every
  component but the largest (or given by an explicit index file). On real FLAME data
  (5,023 vertices) the head must have **3,931** vertices — checked.
* **every 10th frame** of each training sequence (consecutive frames are near-duplicates).
* **one held-out subject** (default: the last subject in sorted order) forms the test split,
  with all of its frames by default.

The authors' preprocessed MATLAB release is imported by :mod:`.mat`.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from spec2shape.errors import InputError, MissingFileError
from spec2shape.geometry.checks import connected_components, largest_component, validate_mesh
from spec2shape.geometry.io import load_mesh
from spec2shape.geometry.remesh import decimate
from spec2shape.geometry.sampling import vertex_subset
from spec2shape.sources.common import DEFAULT_OPTIONS, PrepOptions, build_or_resume
from spec2shape.sources.mesh_folder import load_shared_connectivity

__all__ = [
    "FLAME_N_VERTICES",
    "FLAME_NOEYE_N_VERTICES",
    "ComaFrame",
    "scan_coma",
    "subsample_sequences",
    "load_index_file",
    "noeye_vertices",
    "restrict_faces",
    "coma_split",
    "prepare_coma",
]

log = logging.getLogger(__name__)

FLAME_N_VERTICES = 5023
# FLAME without its two 546-vertex eyeballs (the paper's "noeye" meshes).
FLAME_NOEYE_N_VERTICES = 3931

COMA_LAYOUT = (
    "<root>/<subject>/<expression>/<expression>.<frame>.ply, e.g. "
    "<root>/FaceTalk_170725_00137_TA/bareteeth/bareteeth.000001.ply (COMA, "
    "https://coma.is.tue.mpg.de, registration required)"
)

_FRAME_RE = re.compile(r"^(?P<expression>.+)\.(?P<frame>\d+)\.ply$")


@dataclass(frozen=True)
class ComaFrame:
    """One raw COMA registration file."""

    subject: str
    expression: str
    frame: int
    path: Path


def scan_coma(root: str | Path) -> list[ComaFrame]:
    """All registrations of a raw COMA folder, sorted by (subject, expression, frame).

    Raises
    ------
    FileNotFoundError
        ``root`` missing or holding no file of the expected layout (:data:`COMA_LAYOUT`).
    """
    root = Path(root)
    if not root.is_dir():
        raise MissingFileError(f"COMA folder {root} does not exist; expected {COMA_LAYOUT}.")
    frames = []
    for path in root.glob("*/*/*.ply"):
        subject, expression = path.parent.parent.name, path.parent.name
        match = _FRAME_RE.match(path.name)
        if match is None or match["expression"] != expression:
            log.warning(
                "%s: not named <expression>.<frame>.ply inside its expression folder; skipped", path
            )
            continue
        frames.append(ComaFrame(subject, expression, int(match["frame"]), path))
    if not frames:
        raise MissingFileError(f"no COMA registrations found under {root}; expected {COMA_LAYOUT}.")
    frames.sort(key=lambda fr: (fr.subject, fr.expression, fr.frame))
    return frames


def subsample_sequences(frames: Sequence[ComaFrame], every: int = 10) -> list[ComaFrame]:
    """Keep frames at positions 0, every, 2·every, ... of each (subject, expression) sequence."""
    if every < 1:
        raise InputError(f"every must be >= 1, got {every}")
    out, position, last = [], 0, None
    for fr in frames:
        key = (fr.subject, fr.expression)
        position = 0 if key != last else position + 1
        last = key
        if position % every == 0:
            out.append(fr)
    return out


def load_index_file(path: str | Path) -> np.ndarray:
    """0-based integer indices from ``.npy`` or text (whitespace/comma separated).

    Returns
    -------
    ndarray, int64, shape (k,)
    """
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"index file {path} does not exist")
    if path.suffix == ".npy":
        values = np.load(path, allow_pickle=False).ravel()
    else:
        values = np.asarray(re.split(r"[\s,]+", path.read_text().strip()), dtype=np.float64)
    if values.size == 0 or not np.all(np.equal(np.mod(values, 1), 0)):
        raise InputError(f"{path}: expected a non-empty list of integer vertex indices")
    return values.astype(np.int64)


def restrict_faces(faces: np.ndarray, keep: np.ndarray, n_vertices: int) -> np.ndarray:
    """Faces whose three corners are all in ``keep``, re-indexed into ``keep`` order.

    Parameters
    ----------
    faces : ndarray, int, shape (m, 3)
    keep : ndarray, int64, shape (n_kept,)
        Sorted vertex indices kept.
    n_vertices : int

    Returns
    -------
    ndarray, int64, shape (m_kept, 3)
    """
    new_index = np.full(n_vertices, -1, dtype=np.int64)
    new_index[keep] = np.arange(len(keep))
    mapped = new_index[np.asarray(faces, dtype=np.int64)]
    return mapped[(mapped >= 0).all(axis=1)]


def noeye_vertices(
    faces: np.ndarray, n_vertices: int, eyeball_index: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Remove the FLAME eyeballs: the head's vertex indices and re-indexed faces.

    Parameters
    ----------
    faces : ndarray, int, shape (m, 3)
    n_vertices : int
    eyeball_index : ndarray, int, optional
        0-based indices of the vertices to remove. Default: every vertex outside the largest
        connected component (FLAME: the two eyeballs).

    Returns
    -------
    keep : ndarray, int64, shape (n_kept,)
        Sorted indices of the kept vertices (3,931 for FLAME).
    faces : ndarray, int64, shape (m_kept, 3)
        Faces among them, indexing the kept vertices.

    Raises
    ------
    ValueError
        Index file out of range, or FLAME input (5,023 vertices) whose head is not 3,931
        vertices (then the input is not FLAME topology; pass an explicit index file).
    """
    faces = np.asarray(faces, dtype=np.int64)
    if eyeball_index is not None:
        eye = np.unique(np.asarray(eyeball_index, dtype=np.int64))
        if eye.size and (eye.min() < 0 or eye.max() >= n_vertices):
            raise InputError(
                f"eyeball index file: indices must lie in [0, {n_vertices}) (0-based), found "
                f"range [{eye.min()}, {eye.max()}]; subtract 1 from 1-based (MATLAB) indices"
            )
        keep = np.setdiff1d(np.arange(n_vertices), eye)
        out_faces = restrict_faces(faces, keep, n_vertices)
        how = f"{eye.size} vertices of the index file"
    else:
        n_comp, _ = connected_components(faces, n_vertices)
        _, out_faces, keep = largest_component(np.zeros((n_vertices, 3)), faces)
        how = f"{n_comp - 1} non-largest connected components"
    log.info("noeye: removed %s (%d -> %d vertices)", how, n_vertices, keep.size)
    if n_vertices == FLAME_N_VERTICES and keep.size != FLAME_NOEYE_N_VERTICES:
        raise InputError(
            f"noeye: FLAME meshes ({FLAME_N_VERTICES} vertices) keep {FLAME_NOEYE_N_VERTICES} "
            f"vertices without the eyeballs, but removing {how} kept {keep.size}; the input is "
            "not FLAME topology or the index file is wrong (pass --eyeball-index-file with the "
            "0-based eyeball vertex indices)"
        )
    return keep, out_faces


def coma_split(
    subjects: np.ndarray,
    test_subjects: Sequence[str],
    on_stride: np.ndarray,
    *,
    excluded: np.ndarray | None = None,
    val_fraction: float = 0.05,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Train/val/test rows of a COMA-like collection.

    Parameters
    ----------
    subjects : ndarray, str, shape (N,)
    test_subjects : sequence of str
        Held-out subjects: all their rows are test.
    on_stride : ndarray, bool, shape (N,)
        Rows on the every-10th-frame stride; those of the other subjects are training.
    excluded : ndarray, bool, shape (N,), optional
        Rows kept out of every split (e.g. known outliers).
    val_fraction : float
        Validation size as a fraction of the training size, drawn (seeded) from the
        training subjects' frames *off* the stride, so the training set is exactly the
        paper's and validation shapes are new frames of seen subjects.
    seed : int

    Returns
    -------
    dict name -> ndarray int64
        ``"train"``, ``"val"``, ``"test"`` row indices; rows in none of them are unused.
    """
    subjects = np.asarray(subjects).astype(str)
    unknown = sorted(set(test_subjects) - set(subjects.tolist()))
    if unknown:
        raise InputError(
            f"test subjects {unknown} not found; available subjects: {sorted(set(subjects))}"
        )
    usable = np.ones(subjects.shape, bool) if excluded is None else ~np.asarray(excluded)
    is_test = np.isin(subjects, list(test_subjects)) & usable
    train = np.flatnonzero(~is_test & on_stride & usable)
    if train.size == 0:
        raise InputError("COMA split: no training shapes left (all subjects held out?)")
    pool = np.flatnonzero(~is_test & ~on_stride & usable)
    n_val = min(pool.size, int(round(val_fraction * train.size)))
    val = np.sort(np.random.default_rng(seed).choice(pool, size=n_val, replace=False))
    return {"train": train, "val": val, "test": np.flatnonzero(is_test)}


def _resolution_variants(
    vertices: np.ndarray,
    faces: np.ndarray,
    rows: np.ndarray,
    targets: Sequence[int],
    progress: bool,
) -> dict[str, dict]:
    """Each selected shape decimated independently to every target vertex count."""
    variants = {}
    for target in targets:
        vs, fs = [], []
        for r in tqdm(rows, desc=f"decimating to {target}", disable=not progress):
            v, f = decimate(vertices[r], faces, int(target), source=f"shape {r}")
            vs.append(v)
            fs.append(f)
        variants[f"res{int(target)}"] = {"vertices": vs, "faces": fs, "source_index": rows}
    return variants


def prepare_coma(
    root: str | Path,
    out: str | Path,
    *,
    every: int = 10,
    test_every: int = 1,
    test_subjects: Sequence[str] | None = None,
    noeye: bool = True,
    eyeball_index_file: str | Path | None = None,
    val_fraction: float = 0.05,
    variant_targets: Sequence[int] = (1000, 500, 200),
    n_variant_shapes: int = 100,
    point_fraction: float = 0.2,
    options: PrepOptions = DEFAULT_OPTIONS,
) -> Path:
    """Build the COMA dataset file from raw registrations, then its spectra.

    Parameters
    ----------
    root : path-like
        Raw COMA folder (:data:`COMA_LAYOUT`).
    out : path-like
        Output ``.h5``; if it exists (and not ``options.overwrite``) only missing spectra are
        computed.
    every : int
        Stride over each training sequence's frames (paper: 10).
    test_every : int
        Stride over the test subjects' frames (default 1 = all, as the authors).
    test_subjects : sequence of str, optional
        Held-out subjects; default the last subject in sorted order.
    noeye : bool
        Remove the eyeballs (:func:`noeye_vertices`).
    eyeball_index_file : path-like, optional
        0-based eyeball vertex indices (``.npy`` or text) instead of component detection.
    val_fraction : float
        See :func:`coma_split`.
    variant_targets, n_variant_shapes : sequence of int, int
        The first ``n_variant_shapes`` test shapes are decimated to each target vertex count
        (variants ``res1000``, ``res500``, ``res200``: the paper's Table 1 inputs).
    point_fraction : float
        Fraction of vertices in the fixed point-cloud subset (``points``, ``point_index``).
    options : PrepOptions
        K (stored eigenvalues), FEM order, spectrum processes, seed (of the validation draw
        and the point subset), overwrite, spectra, progress
        (:class:`~spec2shape.sources.common.PrepOptions`).

    Returns
    -------
    Path
    """
    from spec2shape.data.store import write_dataset

    out = Path(out)
    K, seed, progress = options.require_K("prepare_coma"), options.seed, options.progress

    def build() -> None:
        frames = scan_coma(root)
        subjects_all = sorted({fr.subject for fr in frames})
        held_out = list(test_subjects) if test_subjects else [subjects_all[-1]]
        # Strided positions per sequence: training sequences at `every`, test at `test_every`.
        strided_train = set(subsample_sequences(frames, every))
        strided_test = set(subsample_sequences(frames, test_every))
        keep_rows = [
            fr
            for fr in frames
            if (fr in strided_test if fr.subject in held_out else fr in strided_train)
            or (fr.subject not in held_out and val_fraction > 0)
        ]
        subjects = np.asarray([fr.subject for fr in keep_rows], dtype=str)
        on_stride = np.asarray([fr in strided_train for fr in keep_rows])
        split = coma_split(subjects, held_out, on_stride, val_fraction=val_fraction, seed=seed)
        rows = np.sort(np.concatenate(list(split.values())))
        selected = [keep_rows[i] for i in rows]
        remap = np.full(len(keep_rows), -1, dtype=np.int64)
        remap[rows] = np.arange(rows.size)
        split = {name: remap[idx] for name, idx in split.items()}

        v0, faces0 = load_mesh(selected[0].path)
        if noeye:
            eye = None if eyeball_index_file is None else load_index_file(eyeball_index_file)
            keep, faces = noeye_vertices(faces0, v0.shape[0], eye)
        else:
            keep, faces = np.arange(v0.shape[0]), faces0
        vertices, _ = load_shared_connectivity(
            [fr.path for fr in selected], keep_vertices=keep, progress=progress
        )
        validate_mesh(vertices[0], faces, source=str(selected[0].path))
        test_rows = split["test"][:n_variant_shapes]
        variants = _resolution_variants(vertices, faces, test_rows, variant_targets, progress)
        point_index = vertex_subset(vertices.shape[1], point_fraction, seed)
        write_dataset(
            out,
            vertices=vertices,
            faces=faces,
            K=K,
            split=split,
            labels={
                "subject": subjects[rows],
                "expression": np.asarray([fr.expression for fr in selected], dtype=str),
                "frame": np.asarray([fr.frame for fr in selected], dtype=np.int64),
            },
            points=vertices[:, point_index],
            point_index=point_index,
            variants=variants,
            attrs={
                "source": str(Path(root).resolve()),
                "generator": "spec2shape.sources.coma.prepare_coma",
                "length_unit": "m",  # COMA registrations are in metres
                "parameters": {
                    "every": every,
                    "test_every": test_every,
                    "test_subjects": held_out,
                    "noeye": noeye,
                    "eyeball_index_file": str(eyeball_index_file or ""),
                    "val_fraction": val_fraction,
                    "variant_targets": list(variant_targets),
                    "n_variant_shapes": n_variant_shapes,
                    "point_fraction": point_fraction,
                },
                "seed": seed,
            },
            overwrite=options.overwrite,
        )
        log.info(
            "coma: %d shapes (%s) of %d vertices -> %s",
            rows.size,
            {k: len(v) for k, v in split.items()},
            vertices.shape[1],
            out,
        )

    return build_or_resume(out, build, options)
