"""ICT-FaceKit's raw face model: reading ``FaceXModel/`` into a :class:`FaceModel`
(neutral, identity and expression modes on one topology, restricted to a face region) and
carrying it onto a decimated template. The dataset built from it is
:mod:`spec2shape.sources.ict_facekit.dataset`; the maths is in the package docstring.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spec2shape.data.pool import WorkerPool
from spec2shape.errors import InputError, MissingFileError

__all__ = ["REGIONS", "FaceModel", "find_obj", "layout_help", "load_face_model"]

log = logging.getLogger(__name__)

# Region name -> (number of vertices, number of polygons) from the upstream README.
REGIONS = {"narrow": (6706, 6560), "full": (9409, 9230)}
NEUTRAL = "generic_neutral_mesh"
N_IDENTITY_FILES = 100
# Expression modes whose largest vertex displacement inside the region is below this (in the
# model's length unit, cm) move nothing there (e.g. eyeball rotations) and are dropped.
_ZERO_MODE_TOL = 1e-6
UPSTREAM = "https://github.com/USC-ICT/ICT-FaceKit"
# The ICT Face Model's OBJ coordinates are in centimetres (a face is ~20 units wide).
LENGTH_UNIT = "cm"


def layout_help(raw_dir) -> str:
    """Human-readable description of the expected raw layout (used in errors and --help)."""
    return (
        f"expected an ICT-FaceKit 'FaceXModel' folder at {raw_dir} containing "
        f"{NEUTRAL}.obj, identity000.obj .. identity099.obj, the expression blendshapes "
        "(e.g. jawOpen.obj) and vertex_indices.json; each .obj may also be gzipped "
        f"(name.obj.gz). Get it from {UPSTREAM} (MIT license): clone the repository and pass "
        "its FaceXModel/ folder."
    )


def find_obj(raw_dir, name: str) -> Path:
    """Path of ``<raw_dir>/<name>.obj`` or, failing that, ``<name>.obj.gz``.

    Raises
    ------
    FileNotFoundError
        Neither exists; the message names the folder, the file and the expected layout.
    """
    raw_dir = Path(raw_dir)
    for candidate in (raw_dir / f"{name}.obj", raw_dir / f"{name}.obj.gz"):
        if candidate.is_file():
            return candidate
    raise MissingFileError(
        f"ICT-FaceKit file {name}.obj (or {name}.obj.gz) not found in {raw_dir}; "
        + layout_help(raw_dir)
    )


def _expression_names(raw_dir: Path) -> list[str]:
    """Expression blendshape names: from ``vertex_indices.json`` or, without it, the folder."""
    index = raw_dir / "vertex_indices.json"
    if index.is_file():
        names = json.loads(index.read_text()).get("expressions")
        if not isinstance(names, list) or not names:
            raise InputError(
                f"{index}: field 'expressions' must be a non-empty list of blendshape names; "
                "restore the upstream file."
            )
        return [str(n) for n in names]
    stems = sorted({p.name.split(".obj")[0] for p in raw_dir.glob("*.obj*") if ".obj" in p.name})
    return [s for s in stems if s != NEUTRAL and not s.startswith("identity")]


def _load_vertices(path: Path) -> np.ndarray:
    """File-order vertices of one OBJ (module level for the process pool)."""
    from spec2shape.geometry.io import load_obj_raw

    return load_obj_raw(path)[0]


@dataclass
class FaceModel:
    """Linear face model restricted to a region.

    Attributes
    ----------
    neutral : ndarray, float64, shape (n, 3)
        Neutral face (cm).
    faces : ndarray, int64, shape (m, 3)
        Triangles shared by every shape.
    identity_modes : ndarray, float64, shape (n_id, n, 3)
    expression_modes : ndarray, float64, shape (n_ex, n, 3)
    expression_names : list of str, length n_ex
    region : str
    """

    neutral: np.ndarray
    faces: np.ndarray
    identity_modes: np.ndarray
    expression_modes: np.ndarray
    expression_names: list[str]
    region: str

    @property
    def n_vertices(self) -> int:
        return int(self.neutral.shape[0])

    def shapes(self, identity_weights, expression_weights) -> np.ndarray:
        """``x̄ + Σ α_k I_k + Σ β_j E_j`` for a batch of weights.

        Parameters
        ----------
        identity_weights : array_like, float, shape (N, n_id)
        expression_weights : array_like, float, shape (N, n_ex)

        Returns
        -------
        ndarray, float64, shape (N, n, 3)
        """
        a = np.atleast_2d(np.asarray(identity_weights, dtype=np.float64))
        b = np.atleast_2d(np.asarray(expression_weights, dtype=np.float64))
        if a.shape[1] != len(self.identity_modes) or b.shape[1] != len(self.expression_modes):
            raise InputError(
                f"weights must have shapes (N, {len(self.identity_modes)}) and "
                f"(N, {len(self.expression_modes)}), got {a.shape} and {b.shape}."
            )
        return (
            self.neutral
            + np.einsum("bk,knd->bnd", a, self.identity_modes)
            + np.einsum("bj,jnd->bnd", b, self.expression_modes)
        )

    def to_template(self, template_vertices: int) -> FaceModel:
        """The same model on a decimated template, carried by barycentric coordinates.

        The neutral face is decimated once to about ``template_vertices`` vertices; each
        decimated vertex is expressed by barycentric coordinates of its closest point on the
        full-resolution neutral, and since shapes are linear in the modes, applying the same
        coordinates to the neutral and to every mode carries every shape over exactly.
        """
        from spec2shape.geometry.checks import check_manifold, connected_components
        from spec2shape.geometry.remesh import apply_barycentric, barycentric_coordinates, decimate

        src = f"ICT-FaceKit {self.region} region decimated to {template_vertices} vertices"
        v_lo, f_lo = decimate(self.neutral, self.faces, int(template_vertices), source=src)
        face_idx, bary = barycentric_coordinates(self.neutral, self.faces, v_lo)
        n_comp, _ = connected_components(f_lo, len(v_lo))
        if n_comp != 1:
            raise InputError(
                f"{src}: the decimated template has {n_comp} connected components; choose a "
                "larger template_vertices."
            )
        check_manifold(f_lo, source=src)

        def carry(x):
            return apply_barycentric(x, self.faces, face_idx, bary)

        return FaceModel(
            neutral=carry(self.neutral),
            faces=np.asarray(f_lo, dtype=np.int64),
            identity_modes=carry(self.identity_modes),
            expression_modes=carry(self.expression_modes),
            expression_names=list(self.expression_names),
            region=self.region,
        )


def load_face_model(
    raw_dir,
    region: str = "narrow",
    n_identity_modes: int = N_IDENTITY_FILES,
    expressions: list[str] | None = None,
    workers: int = 1,
    progress: bool = False,
) -> FaceModel:
    """Read the neutral, identity and expression OBJs and build the region's linear model.

    Parameters
    ----------
    raw_dir : path-like
        The ``FaceXModel/`` folder.
    region : {"narrow", "full"}
    n_identity_modes : int
        Use ``identity000 .. identity{n-1}`` (1..100).
    expressions : list of str, optional
        Blendshape names (default: all listed in ``vertex_indices.json``). Modes that do not
        move any region vertex are dropped with a log message.
    workers : int
        Processes used to parse the OBJ files.
    progress : bool

    Returns
    -------
    FaceModel

    Raises
    ------
    FileNotFoundError
        Missing folder or file (message gives the expected layout and where to get it).
    ValueError
        Unknown region, a file with another vertex count than the neutral mesh, or a region
        mesh that is not one manifold component.
    """
    from tqdm.auto import tqdm

    from spec2shape.geometry.checks import check_manifold, connected_components, validate_mesh
    from spec2shape.geometry.io import load_obj_raw

    raw_dir = Path(raw_dir)
    if region not in REGIONS:
        raise InputError(f"ICT-FaceKit: region must be one of {sorted(REGIONS)}, got {region!r}.")
    if not raw_dir.is_dir():
        raise MissingFileError(
            f"ICT-FaceKit folder {raw_dir} does not exist; {layout_help(raw_dir)}"
        )
    if not 1 <= int(n_identity_modes) <= N_IDENTITY_FILES:
        raise InputError(
            f"ICT-FaceKit: n_identity_modes must be in [1, {N_IDENTITY_FILES}], got "
            f"{n_identity_modes}."
        )
    n_region, n_polygons = REGIONS[region]
    neutral_path = find_obj(raw_dir, NEUTRAL)
    neutral_all, faces_all = load_obj_raw(neutral_path)
    if neutral_all.shape[0] < n_region:
        raise InputError(
            f"{neutral_path}: {neutral_all.shape[0]} vertices, fewer than the {n_region} of the "
            f"{region} face region; this is not the ICT Face Model topology. "
            + layout_help(raw_dir)
        )
    # The region's polygons are the file's first ones: its triangles are the leading run of
    # triangles inside the vertex range. (A plain vertex-range cut is not enough for the full
    # region: one triangle of an outside polygon, 21,063 of the upstream file, uses only
    # full-region vertices.)
    inside = (faces_all < n_region).all(axis=1)
    lead = int(np.argmin(inside)) if not inside.all() else inside.size
    faces = faces_all[:lead]
    src = f"{neutral_path} ({region} face region)"
    if not n_polygons <= faces.shape[0] <= 2 * n_polygons:
        raise InputError(
            f"{src}: {faces.shape[0]} leading triangles inside the vertex range, expected the "
            f"triangulation of {n_polygons} polygons; the file's topology differs from ICT-FaceKit."
        )
    neutral, faces = validate_mesh(neutral_all[:n_region], faces, source=src, dim=(3,))
    if np.unique(faces).size != n_region:
        raise InputError(f"{src}: some region vertices are referenced by no triangle.")
    check_manifold(faces, source=src)
    n_comp, _ = connected_components(faces, n_region)
    if n_comp != 1:
        raise InputError(f"{src}: the region has {n_comp} connected components, expected 1.")

    names = [f"identity{k:03d}" for k in range(int(n_identity_modes))]
    all_expressions = _expression_names(raw_dir)
    chosen = list(all_expressions if expressions is None else expressions)
    unknown = sorted(set(chosen) - set(all_expressions))
    if unknown:
        raise InputError(
            f"ICT-FaceKit: unknown expressions {unknown}; {raw_dir} provides {all_expressions}."
        )
    paths = [find_obj(raw_dir, n) for n in names + chosen]
    if workers > 1:
        with WorkerPool(workers) as pool:
            loaded = list(
                tqdm(
                    pool.map(_load_vertices, paths),
                    total=len(paths),
                    disable=not progress,
                    desc="ICT-FaceKit OBJ files",
                )
            )
    else:
        loaded = [
            _load_vertices(p)
            for p in tqdm(paths, disable=not progress, desc="ICT-FaceKit OBJ files")
        ]
    modes = []
    for path, verts in zip(paths, loaded, strict=True):
        if verts.shape != neutral_all.shape:
            raise InputError(
                f"{path}: {verts.shape[0]} vertices, expected {neutral_all.shape[0]} as in "
                f"{neutral_path}; all ICT-FaceKit shapes must share the neutral topology."
            )
        modes.append(verts[:n_region] - neutral)
    modes = np.stack(modes) if modes else np.zeros((0, n_region, 3))
    identity_modes, expression_modes = modes[: len(names)], modes[len(names) :]
    moving = np.abs(expression_modes).max(axis=(1, 2)) > _ZERO_MODE_TOL
    if not moving.all():
        log.info(
            "ICT-FaceKit: expressions %s move no %s-region vertex; dropped",
            [n for n, m in zip(chosen, moving, strict=True) if not m],
            region,
        )
    return FaceModel(
        neutral=neutral,
        faces=faces,
        identity_modes=identity_modes,
        expression_modes=expression_modes[moving],
        expression_names=[n for n, m in zip(chosen, moving, strict=True) if m],
        region=region,
    )
