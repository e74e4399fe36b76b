"""Folders of meshes in vertex correspondence (FAUST/DFAUST registrations, users' own data).

Every file of the folder is one shape; all shapes must share one connectivity (same vertex
count, identical face list), which is what makes a mesh-mode autoencoder possible. Per-shape
labels (subject, pose, ...) are parsed from the file paths with regular expressions, e.g.
``subject='tr_reg_(\\d+)'`` on FAUST's ``tr_reg_000.ply`` ... ``tr_reg_099.ply`` (FAUST
numbers its registrations subject-major, 10 poses per subject, so a subject label is
``'tr_reg_(\\d)\\d'``).

The split is either random by ratio or by label value (``test_values`` of one label go to
test, e.g. unseen subjects).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from spec2shape.errors import InputError, MissingFileError
from spec2shape.geometry.io import load_mesh
from spec2shape.sources.common import DEFAULT_OPTIONS, PrepOptions, build_or_resume, random_split

__all__ = [
    "find_mesh_files",
    "parse_labels",
    "load_shared_connectivity",
    "split_by_label",
    "prepare_mesh_folder",
]

log = logging.getLogger(__name__)

MESH_FOLDER_LAYOUT = (
    "<root>/<pattern>: one mesh file per shape (.ply/.obj/.off/.stl, optionally .gz), all "
    "with the same vertex count and identical faces (e.g. FAUST registrations "
    "MPI-FAUST/training/registrations/tr_reg_*.ply)"
)


def find_mesh_files(root: str | Path, pattern: str = "*.ply") -> list[Path]:
    """Mesh files under ``root`` matching a glob ``pattern``, sorted by relative path.

    Parameters
    ----------
    root : path-like
        Folder holding the meshes.
    pattern : str
        Glob relative to ``root`` (``"**/*.obj"`` recurses).

    Returns
    -------
    list of Path

    Raises
    ------
    FileNotFoundError
        ``root`` is not a folder, or nothing matches (the message gives the expected layout).
    """
    root = Path(root)
    if not root.is_dir():
        raise MissingFileError(
            f"mesh folder {root} does not exist; expected layout: {MESH_FOLDER_LAYOUT}."
        )
    paths = sorted((p for p in root.glob(pattern) if p.is_file()), key=lambda p: p.as_posix())
    if not paths:
        raise MissingFileError(
            f"no files match {pattern!r} under {root}; expected layout: {MESH_FOLDER_LAYOUT}. "
            "Pass --pattern to match your file names."
        )
    return paths


def parse_labels(
    paths: Sequence[Path], root: str | Path, patterns: Mapping[str, str]
) -> dict[str, np.ndarray]:
    """Per-file labels from regular expressions searched in the path relative to ``root``.

    Parameters
    ----------
    paths : sequence of Path
    root : path-like
    patterns : mapping name -> regex
        The label is the first capture group if the regex has one, else the whole match.
        Matched against the POSIX relative path (``"50002/chicken_wings/00012.obj"``).

    Returns
    -------
    dict name -> ndarray of str, shape (N,)

    Raises
    ------
    ValueError
        Invalid regex, or a file the regex does not match (the file is named).
    """
    root = Path(root)
    out: dict[str, np.ndarray] = {}
    rel = [p.relative_to(root).as_posix() if p.is_relative_to(root) else p.name for p in paths]
    for name, pattern in patterns.items():
        try:
            regex = re.compile(pattern)
        except re.error as err:
            raise InputError(
                f"label {name!r}: invalid regular expression {pattern!r} ({err})"
            ) from err
        values = []
        for r in rel:
            match = regex.search(r)
            if match is None:
                raise InputError(
                    f"label {name!r}: regex {pattern!r} does not match file {r!r}; every file "
                    "needs a label value, fix the regex or the --pattern."
                )
            values.append(match.group(1) if regex.groups else match.group(0))
        out[name] = np.asarray(values, dtype=str)
    return out


def load_shared_connectivity(
    paths: Sequence[Path], *, keep_vertices: np.ndarray | None = None, progress: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Load meshes that share one connectivity.

    Parameters
    ----------
    paths : sequence of Path
        Mesh files; the first one defines the reference connectivity.
    keep_vertices : ndarray, int64, shape (n_kept,), optional
        Vertex subset kept from every file (e.g. COMA without eyeballs); the returned faces
        are then the caller's business (the file faces are still checked in full).
    progress : bool
        Show a progress bar.

    Returns
    -------
    vertices : ndarray, float32, shape (N, n, 3)
        ``n`` is the file vertex count, or ``len(keep_vertices)``.
    faces : ndarray, int64, shape (m, 3)
        Faces of the first file (all files have identical faces).

    Raises
    ------
    ValueError
        A file whose vertex count or faces differ from the first file's; the message names
        the first such file and the first differing face.
    """
    if not paths:
        raise InputError("load_shared_connectivity: no mesh files given.")
    v0, faces = load_mesh(paths[0])
    n = v0.shape[0]
    rows = n if keep_vertices is None else len(keep_vertices)
    out = np.empty((len(paths), rows, 3), dtype=np.float32)
    for i, path in enumerate(tqdm(paths, desc="loading meshes", disable=not progress)):
        v, f = (v0, faces) if i == 0 else load_mesh(path)
        if v.shape[0] != n:
            raise InputError(
                f"{path}: {v.shape[0]} vertices but {paths[0]} has {n}; all meshes of the "
                "folder must share one connectivity (registrations in correspondence)."
            )
        if f.shape != faces.shape or not np.array_equal(f, faces):
            if f.shape != faces.shape:
                detail = f"{f.shape[0]} faces instead of {faces.shape[0]}"
            else:
                j = int(np.flatnonzero((f != faces).any(axis=1))[0])
                detail = f"face {j} is {f[j].tolist()} instead of {faces[j].tolist()}"
            raise InputError(
                f"{path}: connectivity differs from {paths[0]} ({detail}); all meshes must "
                "have identical faces. Remove the file or re-export it with the reference "
                "topology."
            )
        out[i] = v if keep_vertices is None else v[keep_vertices]
    return out, faces


def split_by_label(
    values: np.ndarray,
    test_values: Sequence[str],
    *,
    val_values: Sequence[str] = (),
    val_fraction: float = 0.0,
    seed: int = 0,
    label: str = "label",
) -> np.ndarray:
    """Split by label value: ``test_values`` (and ``val_values``) form test (and val).

    Parameters
    ----------
    values : ndarray, str, shape (N,)
        Label value per shape.
    test_values, val_values : sequence of str
        Label values whose shapes go to test / val.
    val_fraction : float
        When ``val_values`` is empty: fraction of the remaining shapes drawn at random
        (seeded) for validation.
    seed : int
    label : str
        Label name, for error messages.

    Returns
    -------
    split : ndarray, str, shape (N,)
        ``"train"``, ``"val"`` or ``"test"`` per shape.
    """
    values = np.asarray(values).astype(str)
    known = set(values.tolist())
    for kind, chosen in (("test", test_values), ("val", val_values)):
        unknown = sorted(set(chosen) - known)
        if unknown:
            raise InputError(
                f"{kind} values {unknown} of label {label!r} occur in no file; known values: "
                f"{sorted(known)[:20]}"
            )
    overlap = sorted(set(test_values) & set(val_values))
    if overlap:
        raise InputError(f"label {label!r}: values {overlap} are both test and val values")
    split = np.full(values.shape, "train", dtype=object)
    split[np.isin(values, list(test_values))] = "test"
    if val_values:
        split[np.isin(values, list(val_values))] = "val"
    elif val_fraction > 0:
        rest = np.flatnonzero(split == "train")
        n_val = int(round(val_fraction * rest.size))
        chosen = np.random.default_rng(seed).choice(rest, size=n_val, replace=False)
        split[chosen] = "val"
    if not (split == "train").any():
        raise InputError(f"label {label!r}: the split leaves no training shapes")
    return split.astype(str)


def prepare_mesh_folder(
    root: str | Path,
    out: str | Path,
    *,
    pattern: str = "*.ply",
    labels: Mapping[str, str] | None = None,
    fractions: Sequence[float] = (0.8, 0.1, 0.1),
    split_label: str | None = None,
    test_values: Sequence[str] = (),
    val_values: Sequence[str] = (),
    length_unit: str = "m",
    options: PrepOptions = DEFAULT_OPTIONS,
) -> Path:
    """Build a dataset file from a folder of meshes in correspondence, then its spectra.

    Parameters
    ----------
    root : path-like
        Folder of meshes (see :data:`MESH_FOLDER_LAYOUT`).
    out : path-like
        Output ``.h5`` file. If it exists (and not ``options.overwrite``) only the missing spectra
        are computed, so an interrupted run resumes.
    pattern : str
        Glob relative to ``root``.
    labels : mapping name -> regex, optional
        See :func:`parse_labels`.
    fractions : (train, val, test)
        Random split fractions (used unless ``split_label`` is given).
    split_label : str, optional
        Split by this label: ``test_values``/``val_values`` list its values for test/val;
        without ``val_values``, ``fractions[1]`` of the rest is validation.
    length_unit : str
        Unit of the meshes' coordinates (``"m"``, ``"cm"``, ``"mm"``, ``"dm"``), recorded in
        the file; the training objective converts it to metres.
    options : PrepOptions
        K (eigenvalues stored), FEM order, spectrum workers, seed (of the random split),
        overwrite (rebuild the file from the meshes), spectra, progress
        (:class:`~spec2shape.sources.common.PrepOptions`).

    Returns
    -------
    Path
        The dataset file.
    """
    from spec2shape.data.schema import length_unit_metres
    from spec2shape.data.store import write_dataset

    out = Path(out)
    length_unit_metres(length_unit, "prepare_mesh_folder(length_unit=...)")
    K, seed, progress = options.require_K("prepare_mesh_folder"), options.seed, options.progress

    def build() -> None:
        paths = find_mesh_files(root, pattern)
        label_values = parse_labels(paths, root, labels or {})
        vertices, faces = load_shared_connectivity(paths, progress=progress)
        if split_label is not None:
            if split_label not in label_values:
                raise InputError(
                    f"split label {split_label!r} is not among the parsed labels "
                    f"{sorted(label_values)}; add it with --label {split_label}=REGEX"
                )
            frac = np.asarray(fractions, dtype=float)
            split = split_by_label(
                label_values[split_label],
                test_values,
                val_values=val_values,
                val_fraction=float(frac[1] / frac[:2].sum()),
                seed=seed,
                label=split_label,
            )
        else:
            split = random_split(len(paths), fractions, seed)
        rel = [p.relative_to(root).as_posix() for p in paths]
        write_dataset(
            out,
            vertices=vertices,
            faces=faces,
            K=K,
            split=split,
            labels={**label_values, "file": np.asarray(rel, dtype=str)},
            attrs={
                "source": str(Path(root).resolve()),
                "generator": "spec2shape.sources.mesh_folder",
                "length_unit": length_unit,  # declared by the caller
                "parameters": {
                    "pattern": pattern,
                    "labels": dict(labels or {}),
                    "fractions": list(fractions),
                    "split_label": split_label,
                    "test_values": list(test_values),
                    "val_values": list(val_values),
                },
                "seed": seed,
            },
            overwrite=options.overwrite,
        )
        log.info("mesh_folder: %d shapes of %d vertices -> %s", len(paths), vertices.shape[1], out)

    return build_or_resume(out, build, options)
