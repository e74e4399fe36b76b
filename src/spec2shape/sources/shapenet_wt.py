"""ShapeNet watertight meshes (Huang, Su & Guibas 2018, "Robust watertight manifold surface
generation method for ShapeNet models"), for the PointNet shape-from-spectrum model.

Input layout: ``<root>/<synset>/<model>.obj`` (or ``<root>/<synset>/<model>/model.obj``; any
depth below the synset folder, ``.obj`` or ``.obj.gz``), one folder per ShapeNetCore class.

Every mesh goes through :func:`process_mesh`:

1. load (file vertex order), drop vertices referenced by no face (counted in the log);
2. **prune** (never patch) on an artifact: degenerate faces, more than one connected
   component, non-manifold edges/vertices, boundary edges (not watertight);
3. quadric decimation to at most ``max_vertices`` (10,000) vertices, then the checks of 2
   again (a decimation that breaks the surface prunes the mesh too);
4. ``n_points`` (500) area-uniform surface points, seeded per mesh.

Pruned meshes are logged one by one with their reason and listed in ``<out>.pruned.tsv``.
Shapes do not share connectivity, so the file uses ragged storage. Splits are drawn per class.
After the spectra, :func:`prune_spectral_outliers` moves training shapes with an anomalous
spectrum to the split ``"excluded"``; validation and test shapes are kept (as in the paper).
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
from collections.abc import Sequence
from pathlib import Path

import h5py
import numpy as np
from tqdm.auto import tqdm

from spec2shape.data.pool import WorkerPool
from spec2shape.errors import InputError, MissingFileError
from spec2shape.geometry.checks import check_manifold, connected_components, validate_mesh
from spec2shape.geometry.io import load_mesh
from spec2shape.geometry.remesh import decimate
from spec2shape.geometry.sampling import sample_surface
from spec2shape.sources.common import DEFAULT_OPTIONS, PrepOptions, build_or_resume, random_split

__all__ = [
    "SHAPENET_SYNSETS",
    "DEFAULT_CLASSES",
    "resolve_classes",
    "find_shapenet_meshes",
    "check_watertight",
    "process_mesh",
    "prepare_shapenet_wt",
    "prune_spectral_outliers",
]

log = logging.getLogger(__name__)

# The 13 ShapeNetCore classes of the common benchmarks (3D-R2N2 subset): name -> synset id.
SHAPENET_SYNSETS = {
    "airplane": "02691156",
    "bench": "02828884",
    "cabinet": "02933112",
    "car": "02958343",
    "chair": "03001627",
    "display": "03211117",
    "lamp": "03636649",
    "loudspeaker": "03691459",
    "rifle": "04090263",
    "sofa": "04256520",
    "table": "04379243",
    "telephone": "04401088",
    "watercraft": "04530566",
}
_ALIASES = {
    "plane": "airplane",
    "boat": "watercraft",
    "boats": "watercraft",
    "ship": "watercraft",
    "screen": "display",
    "screens": "display",
    "monitor": "display",
}
DEFAULT_CLASSES = ("airplane", "watercraft", "display", "chair")
SHAPENET_LAYOUT = (
    "<root>/<synset>/<model>.obj (or <root>/<synset>/<model>/model.obj, also .obj.gz): the "
    "watertight ShapeNetCore meshes of Huang et al. 2018 (run their ManifoldPlus/Manifold "
    "code on ShapeNetCore v1 from https://shapenet.org, registration required; synsets e.g. "
    "airplane 02691156, watercraft 04530566, display 03211117, chair 03001627)"
)
EXCLUDED = "excluded"
# 0.6745 = Φ⁻¹(3/4) makes the median absolute deviation a consistent estimate of σ, so the
# modified z-score (Iglewicz & Hoaglin 1993) is comparable to a standard score. Their
# single-value cut-off is 3.5; here the score is the maximum over k = 60 eigenvalues and a
# class may hold thousands of shapes, so the default is 6 (a Gaussian entry exceeds it with
# probability 2e-9): only shapes whose spectrum is far off their class are dropped.
_MAD_TO_SIGMA = 0.6745
DEFAULT_OUTLIER_THRESHOLD = 6.0


def resolve_classes(classes: Sequence[str] | None = None) -> list[tuple[str, str]]:
    """(name, synset) pairs for class names, aliases or synset ids.

    Raises
    ------
    ValueError
        An unknown name (the message lists the known ones; unknown 8-digit synset ids are
        accepted as they are).
    """
    by_synset = {s: n for n, s in SHAPENET_SYNSETS.items()}
    out = []
    for c in classes or DEFAULT_CLASSES:
        key = _ALIASES.get(c.lower(), c.lower())
        if key in SHAPENET_SYNSETS:
            out.append((key, SHAPENET_SYNSETS[key]))
        elif c in by_synset:
            out.append((by_synset[c], c))
        elif len(c) == 8 and c.isdigit():
            out.append((c, c))
        else:
            raise InputError(
                f"unknown ShapeNet class {c!r}; use a synset id or one of "
                f"{sorted(SHAPENET_SYNSETS)} (aliases {sorted(_ALIASES)})"
            )
    return out


def find_shapenet_meshes(
    root: str | Path, classes: Sequence[tuple[str, str]]
) -> list[tuple[str, str, Path]]:
    """All meshes of the given classes, as (class name, model id, path), sorted.

    The model id is the path below the synset folder without the extension (and without a
    trailing ``/model``).

    Raises
    ------
    FileNotFoundError
        ``root`` or a class folder missing, or a class folder without meshes.
    """
    root = Path(root)
    if not root.is_dir():
        raise MissingFileError(f"ShapeNet folder {root} does not exist; expected {SHAPENET_LAYOUT}")
    found = []
    for name, synset in classes:
        folder = root / synset
        if not folder.is_dir():
            raise MissingFileError(
                f"class folder {folder} ({name}) does not exist; expected {SHAPENET_LAYOUT}"
            )
        paths = sorted([*folder.rglob("*.obj"), *folder.rglob("*.obj.gz")])
        if not paths:
            raise MissingFileError(
                f"no .obj meshes under {folder} ({name}); expected {SHAPENET_LAYOUT}"
            )
        for p in paths:
            rel = p.relative_to(folder).as_posix().removesuffix(".gz").removesuffix(".obj")
            found.append((name, rel.removesuffix("/model"), p))
    return found


def check_watertight(vertices, faces, *, source: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """Return a valid, single-component, manifold, closed mesh or raise naming the defect.

    Unreferenced vertices are dropped first (logged); everything else is an error.

    Raises
    ------
    ValueError
        Degenerate faces, several components, non-manifold edges or vertices, or boundary
        edges.
    """
    f = np.asarray(faces, dtype=np.int64)
    v = np.asarray(vertices, dtype=np.float64)
    used = np.unique(f)
    if used.size < v.shape[0]:
        log.info("%s: dropped %d unreferenced vertices", source, v.shape[0] - used.size)
        remap = np.full(v.shape[0], -1, dtype=np.int64)
        remap[used] = np.arange(used.size)
        v, f = v[used], remap[f]
    v, f = validate_mesh(v, f, source=source, dim=(3,))
    n_comp, _ = connected_components(f, v.shape[0])
    if n_comp != 1:
        raise InputError(f"{source}: {n_comp} connected components (need exactly 1)")
    check_manifold(f, source=source)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if (counts == 1).any():
        raise InputError(
            f"{source}: {int((counts == 1).sum())} boundary edges, the surface is not watertight"
        )
    return v, f


def process_mesh(
    path: str | Path, *, max_vertices: int = 10000, n_points: int = 500, seed=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Load, check, decimate and sample one mesh (steps 1–4 of the module docstring).

    Returns
    -------
    vertices : ndarray, float64, shape (n, 3), n <= max_vertices
    faces : ndarray, int64, shape (m, 3)
    points : ndarray, float64, shape (n_points, 3)

    Raises
    ------
    ValueError
        The mesh is pruned; the message is the reason.
    """
    source = str(path)
    v, f = check_watertight(*load_mesh(path), source=source)
    if v.shape[0] > max_vertices:
        # decimate() accepts a 5% miss of its target; aim low enough to stay <= max_vertices.
        target = int(max_vertices / 1.05)
        v, f = decimate(v, f, target, source=source)
        if v.shape[0] > max_vertices:
            raise InputError(
                f"{source}: decimation stopped at {v.shape[0]} vertices, above {max_vertices}"
            )
        v, f = check_watertight(v, f, source=f"{source} (after decimation)")
    points, _ = sample_surface(v, f, n_points, seed=seed)
    return v, f, points


def _process_task(args) -> tuple[int, object]:
    """Worker: (row, (vertices, faces, points)) or (row, reason)."""
    i, path, max_vertices, n_points, seed = args
    try:
        return i, process_mesh(path, max_vertices=max_vertices, n_points=n_points, seed=[seed, i])
    except (ValueError, OSError) as err:
        return i, str(err)


def prepare_shapenet_wt(
    root: str | Path,
    out: str | Path,
    *,
    classes: Sequence[str] | None = None,
    max_vertices: int = 10000,
    n_points: int = 500,
    max_per_class: int | None = None,
    fractions: Sequence[float] = (0.8, 0.1, 0.1),
    outlier_threshold: float | None = DEFAULT_OUTLIER_THRESHOLD,
    options: PrepOptions = DEFAULT_OPTIONS,
) -> Path:
    """Build the ShapeNet-watertight dataset file, its spectra and the training pruning.

    Mesh processing results are cached per mesh under ``<out>.parts/`` so an interrupted
    run resumes; the cache is removed once the file is written. An existing ``out`` (and
    not ``options.overwrite``) resumes its spectra.

    Parameters
    ----------
    root : path-like
        See :data:`SHAPENET_LAYOUT`.
    out : path-like
    classes : sequence of str, optional
        Names, aliases or synset ids; default :data:`DEFAULT_CLASSES`.
    max_vertices, n_points :
        See :func:`process_mesh`.
    max_per_class : int, optional
        Keep at most this many meshes per class (seeded random choice before processing).
    fractions : (train, val, test)
        Per-class split fractions.
    outlier_threshold : float or None
        Run :func:`prune_spectral_outliers` with this threshold after the spectra (None:
        skip).
    options : PrepOptions
        As for the other preparation functions
        (:class:`~spec2shape.sources.common.PrepOptions`); ``workers`` also parallelises
        the mesh processing.

    Returns
    -------
    Path
    """
    from spec2shape.data.store import write_dataset

    out = Path(out)
    K, seed = options.require_K("prepare_shapenet_wt"), options.seed
    workers, progress = options.workers, options.progress

    def build() -> None:
        pairs = resolve_classes(classes)
        found = find_shapenet_meshes(root, pairs)
        rng = np.random.default_rng(seed)
        if max_per_class is not None:
            keep = []
            for name, _ in pairs:
                rows = [i for i, entry in enumerate(found) if entry[0] == name]
                if len(rows) > max_per_class:
                    rows = sorted(rng.choice(rows, size=max_per_class, replace=False).tolist())
                keep.extend(rows)
            found = [found[i] for i in sorted(keep)]
        results = _process_all(found, out, max_vertices, n_points, seed, workers, progress)
        ok = [i for i, r in enumerate(results) if not isinstance(r, str)]
        pruned = [(found[i][2], results[i]) for i, r in enumerate(results) if isinstance(r, str)]
        for path, reason in pruned:
            log.warning("pruned %s: %s", path, reason)
        report = out.with_name(out.name + ".pruned.tsv")
        report.write_text("".join(f"{p}\t{r}\n" for p, r in pruned))
        log.info(
            "shapenet_wt: %d meshes kept, %d pruned (reasons in %s)", len(ok), len(pruned), report
        )
        if not ok:
            raise InputError(f"every mesh under {root} was pruned; see {report}")
        names = np.asarray([found[i][0] for i in ok], dtype=str)
        split = np.empty(len(ok), dtype=object)
        split_seeds = np.random.SeedSequence(seed).generate_state(len(pairs))
        for (name, _), s in zip(pairs, split_seeds, strict=True):
            rows = np.flatnonzero(names == name)
            split[rows] = random_split(rows.size, fractions, int(s))
        synset_of = dict(pairs)
        write_dataset(
            out,
            vertices=[results[i][0] for i in ok],
            faces=[results[i][1] for i in ok],
            K=K,
            split=split.astype(str),
            labels={
                "class": names,
                "synset": np.asarray([synset_of[n] for n in names], dtype=str),
                "model_id": np.asarray([found[i][1] for i in ok], dtype=str),
            },
            points=np.stack([results[i][2] for i in ok]),
            attrs={
                "source": str(Path(root).resolve()),
                "generator": "spec2shape.sources.shapenet_wt.prepare_shapenet_wt",
                "length_unit": "m",  # no physical unit: the normalised models are declared metres
                "parameters": {
                    "classes": [list(p) for p in pairs],
                    "max_vertices": max_vertices,
                    "n_points": n_points,
                    "max_per_class": max_per_class,
                    "fractions": list(fractions),
                    "n_pruned": len(pruned),
                },
                "seed": seed,
            },
            overwrite=options.overwrite,
        )
        shutil.rmtree(_cache_dir(out), ignore_errors=True)

    build_or_resume(out, build, options)
    if options.spectra and outlier_threshold is not None:
        prune_spectral_outliers(out, threshold=outlier_threshold)
    return out


def _cache_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


def _process_all(found, out, max_vertices, n_points, seed, workers, progress) -> list:
    """Per-mesh results (arrays or a prune reason), cached as ``<out>.parts/<row>.npz``.

    The cache key includes the processing parameters, so a changed setting starts afresh.
    """
    cache = _cache_dir(out)
    listing = hashlib.sha256("\n".join(str(entry[2]) for entry in found).encode()).hexdigest()
    key = json.dumps([listing, max_vertices, n_points, seed])
    if cache.is_dir() and (cache / "key.json").is_file():
        if (cache / "key.json").read_text() != key:
            shutil.rmtree(cache)
    cache.mkdir(parents=True, exist_ok=True)
    (cache / "key.json").write_text(key)
    results: list = [None] * len(found)
    todo = []
    for i in range(len(found)):
        part = cache / f"{i}.npz"
        if part.is_file():
            with np.load(part) as z:
                results[i] = str(z["reason"]) if "reason" in z else (z["v"], z["f"], z["p"])
        else:
            todo.append((i, str(found[i][2]), max_vertices, n_points, seed))
    bar = tqdm(total=len(todo), desc="processing meshes", disable=not progress)
    pool = None
    if workers > 1 and len(todo) > 1:
        pool = WorkerPool(workers)  # workers die with this process (spec2shape.data.pool)
    try:
        stream = pool.map(_process_task, todo, chunksize=4) if pool else map(_process_task, todo)
        for i, res in stream:
            if isinstance(res, str):
                np.savez(cache / f"{i}.npz", reason=res)
            else:
                np.savez(cache / f"{i}.npz", v=res[0], f=res[1], p=res[2])
            results[i] = res
            bar.update()
    finally:
        bar.close()
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    return results


def prune_spectral_outliers(
    path: str | Path,
    *,
    threshold: float = DEFAULT_OUTLIER_THRESHOLD,
    k: int | None = None,
    group_by: str | None = "class",
    dry_run: bool = False,
) -> np.ndarray:
    """Move training shapes with an outlying spectrum to the split ``"excluded"``.

    For every training shape and eigenvalue index ``i`` the modified z-score of
    ``log λ_i`` is ``z_i = 0.6745 (log λ_i − median) / MAD`` over the training shapes of
    its group (class); the shape is an outlier when ``max_i |z_i| > threshold``. Log
    eigenvalues make a uniform rescaling of a shape a uniform shift, and medians keep the
    statistics from being dragged by the outliers themselves. Validation and test shapes
    are never touched. Idempotent: shapes already ``"excluded"`` are pooled back with the
    training shapes before the statistics are computed.

    Parameters
    ----------
    path : path-like
        Dataset file with computed spectra.
    threshold : float
        Cut-off on the largest |z| (default 6).
    k : int, optional
        Use λ1..λk (default all stored).
    group_by : str or None
        Label whose values define the groups; None pools all training shapes.
    dry_run : bool
        Only report, do not write.

    Returns
    -------
    ndarray, int64
        Rows marked as excluded.
    """
    from spec2shape.data.store import open_dataset
    from spec2shape.data.writer import _split_codes

    path = Path(path)
    with open_dataset(path) as ds:
        evals = ds.evals_for(k or ds.K)
        names = np.full(ds.n_shapes, "", dtype=object)
        for name in ds.split_names:
            names[ds.split_indices(name)] = name
        labels = ds.labels
    if group_by is not None and group_by not in labels:
        raise InputError(f"{path}: no label {group_by!r} to group by (labels: {sorted(labels)})")
    groups = labels[group_by].astype(str) if group_by else np.zeros(len(names), dtype=str)
    pool = np.isin(names, ["train", EXCLUDED])
    if (evals[pool] <= 0).any():
        raise InputError(
            f"{path}: non-positive eigenvalues in the training set; the spectra "
            "must be λ1..λk of connected shapes"
        )
    log_ev = np.log(np.where(evals > 0, evals, 1.0))
    outlier = np.zeros(len(names), dtype=bool)
    score = np.zeros(len(names))
    for g in np.unique(groups[pool]):
        rows = np.flatnonzero(pool & (groups == g))
        med = np.median(log_ev[rows], axis=0)
        mad = np.median(np.abs(log_ev[rows] - med), axis=0)
        z = _MAD_TO_SIGMA * np.abs(log_ev[rows] - med) / np.where(mad > 0, mad, np.inf)
        score[rows] = z.max(axis=1)
        outlier[rows] = score[rows] > threshold
    new = names.copy()
    new[pool] = "train"
    new[outlier] = EXCLUDED
    marked = np.flatnonzero(outlier)
    for r in marked:
        log.info(
            "%s: training shape %d (%s) excluded, max |z| = %.1f", path, r, groups[r], score[r]
        )
    log.info(
        "%s: %d of %d training shapes excluded as spectral outliers (threshold %.1f)",
        path,
        marked.size,
        int(pool.sum()),
        threshold,
    )
    if not dry_run:
        codes, split_names = _split_codes(new.astype(str), len(new))
        with h5py.File(path, "r+") as f:
            f["split"][...] = codes
            f["split"].attrs["names"] = json.dumps(split_names)
            f["split"].attrs["outlier_threshold"] = threshold
    return marked
