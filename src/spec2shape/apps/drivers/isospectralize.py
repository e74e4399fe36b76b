"""``app=isospectralize``: deform a source mesh until its spectrum matches a target's.

No trained model is involved: the driver reads a source mesh and a target (a mesh, whose
spectrum it computes, or an eigenvalue file), runs :func:`spec2shape.baselines.
isospectralize` (surfaces in R³) or :func:`~spec2shape.baselines.isospectralize_planar`
(planar meshes: ``z = 0`` everywhere, or 2D vertices) with a tqdm progress bar, and writes
the result mesh, the spectrum plot (target, start, result) and a JSON of errors and timings.
"""

from __future__ import annotations

import logging
import time
from dataclasses import fields
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm.auto import tqdm

from spec2shape.apps.outputs import Outputs
from spec2shape.baselines import (
    IsospectralizationConfig,
    PlanarIsospectralizationConfig,
    isospectralize,
)
from spec2shape.baselines.isospectral_common import mean_relative_error
from spec2shape.errors import ConfigError, InputError
from spec2shape.evaluation.render import plot_spectra
from spec2shape.geometry.io import load_mesh
from spec2shape.runs.inputs import EIGENVALUE_FORMATS, read_eigenvalues
from spec2shape.spectral.autograd import fem_eigenvalues

log = logging.getLogger(__name__)

__all__ = ["run_isospectralize"]


def _planar(vertices: np.ndarray) -> np.ndarray | None:
    """The (n, 2) coordinates of a planar mesh (2D, or 3D with z = 0), else None."""
    if vertices.shape[1] == 2:
        return vertices
    if np.all(vertices[:, 2] == 0):
        return vertices[:, :2]
    return None


def _has_boundary(faces: np.ndarray) -> bool:
    """Whether a triangle mesh has boundary edges (edges of one face)."""
    f = np.asarray(faces, dtype=np.int64)
    edges = np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool((counts == 1).any())


def _boundary(app: DictConfig, planar: bool, faces: np.ndarray) -> str:
    """``app.boundary``, or when it is null the condition that follows the mesh: Dirichlet
    (the clamped drum) for a planar mesh, Neumann for a surface (a closed surface has no
    boundary, and the surface method matches Neumann spectra)."""
    boundary = app.get("boundary")
    if boundary is not None:
        return str(boundary)
    return "dirichlet" if planar and _has_boundary(faces) else "neumann"


def _config(app: DictConfig, planar: bool, boundary: str | None = None):
    """The method's config from ``app.k`` / ``app.boundary`` / ``app.config`` overrides."""
    cls = PlanarIsospectralizationConfig if planar else IsospectralizationConfig
    boundary = str(app.boundary) if boundary is None else boundary
    config = app.get("config")
    # `config: {}` (the default) is an empty DictConfig: falsy, but not an error.
    overrides = OmegaConf.to_container(config, resolve=True) if config else {}
    allowed = {f.name for f in fields(cls)}
    unknown = sorted(set(overrides) - allowed)
    if unknown:
        raise ConfigError(
            f"app.config: {unknown} are not settings of {cls.__name__} (the "
            f"{'planar' if planar else 'surface'} method); allowed: {sorted(allowed)}."
        )
    if planar:
        overrides.setdefault("k", int(app.k))
        overrides.setdefault("boundary", boundary)
    else:
        if boundary != "neumann":
            raise ConfigError(
                f"app.boundary={boundary!r}: the surface method matches Neumann spectra "
                "(closed surfaces have no boundary); use app.boundary=neumann, or leave "
                "app.boundary=null (it follows the mesh)."
            )
        overrides.setdefault("evals", [int(app.k)])
        overrides["evals"] = tuple(overrides["evals"])
    try:
        return cls(**overrides)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"app.config: {err}") from err


def _target(spec: str, cfg, planar: bool, k: int) -> np.ndarray:
    """λ1..λk of the target: an eigenvalue file, or a mesh in the method's discretisation."""
    path = Path(spec)
    if path.suffix.lower().lstrip(".") in EIGENVALUE_FORMATS:
        return read_eigenvalues(path, k)
    v, f = load_mesh(path)
    if planar:
        v2 = _planar(v)
        if v2 is None:
            raise InputError(
                f"app.target={spec}: the source is planar but the target mesh is not (z ≠ 0); "
                "pass a planar target mesh or its eigenvalues."
            )
        lam = fem_eigenvalues(torch.tensor(v2), f, k, order=cfg.order, boundary=cfg.boundary)
    else:
        lam = fem_eigenvalues(torch.tensor(v), f, k, order=cfg.order, mass=cfg.mass)
    return lam.numpy()


def run_isospectralize(app: DictConfig, out: Outputs) -> dict:
    """Run the optimisation of ``app`` and write its files; returns the JSON numbers."""
    if not app.get("source") or not app.get("target"):
        raise ConfigError(
            "app.source and app.target are required: app.source=<mesh file> "
            "app.target=<mesh file or eigenvalue file (.npy/.txt)>."
        )
    v, f = load_mesh(app.source)
    v2 = _planar(v)
    planar = v2 is not None
    cfg = _config(app, planar, _boundary(app, planar, f))
    k = cfg.k if planar else max(cfg.evals)
    t0 = time.perf_counter()
    mu = _target(str(app.target), cfg, planar, k)
    t_target = time.perf_counter() - t0
    source = v2 if planar else v
    if planar:
        start_lam = fem_eigenvalues(
            torch.tensor(source), f, k, order=cfg.order, boundary=cfg.boundary
        ).numpy()
        total_steps = cfg.steps
    else:
        start_lam = fem_eigenvalues(torch.tensor(v), f, k, order=cfg.order, mass=cfg.mass).numpy()
        total_steps = cfg.steps * len(cfg.evals)
    with tqdm(total=total_steps, desc="isospectralize", unit="step") as bar:

        def progress(step: int, row: dict) -> None:
            bar.update()
            bar.set_postfix(
                {"rel_error" if planar else "spectral": row.get("rel_error", row["spectral"])},
                refresh=False,
            )

        result = isospectralize(source, f, mu, cfg, callback=progress)
    vertices = result.vertices
    if planar and v.shape[1] == 3:
        vertices = np.c_[vertices, np.zeros(len(vertices))]
    mesh_path = out.mesh("result", vertices, f)
    plot = plot_spectra(
        out.path("spectra.png"),
        {"target": mu, "start": start_lam, "result": result.evals},
        title=f"isospectralize: mean relative error {result.rel_error:.2e}",
    )
    return {
        "method": "planar" if planar else "surface",
        "source": str(app.source),
        "target": str(app.target),
        "settings": result.config,
        "start_rel_error": mean_relative_error(start_lam, mu),
        "rel_error": result.rel_error,
        "max_rel_error": float(np.max(np.abs(result.evals / mu[: result.evals.size] - 1))),
        "flipped": result.flipped,
        "steps_run": len(result.history),
        "restarts": result.restarts,
        "seconds_optimisation": result.seconds,
        "seconds_target_spectrum": t_target,
        "target_evals": mu,
        "result_evals": result.evals,
        "files": {"mesh": str(mesh_path), "spectra": str(plot)},
    }
