"""Files the applications write: PLY meshes / point clouds, PNG figures, a JSON of numbers.

:class:`Outputs` writes into one directory (the Hydra run directory of ``src/apply.py``) and
remembers every path, so the entry point can print them. Arrays in the JSON become lists;
NaN becomes ``null`` (strict JSON).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import trimesh

from spec2shape.geometry.io import save_mesh

log = logging.getLogger(__name__)

__all__ = ["Outputs", "jsonable"]


def jsonable(value):
    """Nested dicts / lists / arrays / numpy scalars → JSON-serialisable Python values."""
    if isinstance(value, dict):
        return {str(key): jsonable(v) for key, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


class Outputs:
    """Writer of one application run's files into ``root``."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.paths: list[Path] = []

    def path(self, name: str) -> Path:
        """``root/name`` (sub-directories created), recorded as written."""
        path = self.root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        self.paths.append(path)
        return path

    def mesh(self, name: str, vertices, faces=None) -> Path:
        """A mesh (faces given) or a point cloud (``faces=None``) as ``name.ply``."""
        path = self.path(f"{name}.ply")
        if faces is None:
            trimesh.PointCloud(np.asarray(vertices, dtype=np.float64)).export(path)
        else:
            save_mesh(path, vertices, faces)
        return path

    def array(self, name: str, values) -> Path:
        path = self.path(f"{name}.npy")
        np.save(path, np.asarray(values))
        return path

    def json(self, name: str, numbers: dict) -> Path:
        path = self.path(f"{name}.json")
        path.write_text(json.dumps(jsonable(numbers), indent=2) + "\n")
        return path
