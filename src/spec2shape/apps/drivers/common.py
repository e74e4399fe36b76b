"""What every application driver shares: the :class:`Context` (run, data, output writer) and
the per-vertex error helpers used in panels and JSON numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from spec2shape.apps.outputs import Outputs
from spec2shape.apps.shape_from_spectrum import recomputed_spectrum
from spec2shape.errors import InputError
from spec2shape.evaluation.render import Panel
from spec2shape.geometry.remesh import decimate
from spec2shape.runs.inputs import COMPONENT_POLICY, RunData, Spectrum, load_spectrum
from spec2shape.runs.run import Run

# Datasets whose shapes have a known up direction (ICT-FaceKit faces are +y up).
UP = {"spec2shape.sources.ict_facekit.prepare_ict_face": (0.0, 1.0, 0.0)}


@dataclass
class Context:
    """What every driver needs: the run, its data, the output writer."""

    run: Run
    data: RunData
    out: Outputs

    @property
    def model(self):
        return self.run.model

    @property
    def k(self) -> int:
        return self.run.k

    @property
    def faces(self) -> np.ndarray | None:
        """Connectivity of the decoder's output (None for point-cloud models)."""
        return self.data.faces if self.run.mode == "mesh" else None

    @property
    def up(self) -> tuple[float, float, float] | None:
        """World up direction of the dataset's shapes for upright figures (None: unknown)."""
        return UP.get(str(self.data.attrs.get("generator", "")))

    def spectrum(self, spec, decimate_to: int | None = None, name: str = "input") -> Spectrum:
        """A spectrum input; with ``decimate_to`` the input mesh is decimated first."""
        s = load_spectrum(spec, self.k, self.data)
        if decimate_to is not None:
            if s.vertices is None:
                raise InputError(f"{name}={spec!r}: decimate needs a mesh input, not eigenvalues.")
            v, f = decimate(s.vertices, s.faces, int(decimate_to), source=str(spec))
            evals = self.data.settings.spectrum(
                v, f, self.k, component=COMPONENT_POLICY,
                source=f"{spec} decimated to {len(v)} vertices",
            )  # fmt: skip
            s = Spectrum(evals, f"{s.name} decimated to {len(v)} vertices", v, f, s.row)
        return s

    def fem(self, vertices) -> np.ndarray | None:
        if self.faces is None:
            return None
        return recomputed_spectrum(vertices, self.faces, self.k, self.data.settings)


def distance(pred, truth, mode: str) -> np.ndarray:
    """Per-vertex distance to the ground truth (meshes in correspondence) or to its points."""
    pred, truth = np.asarray(pred), np.asarray(truth)
    if mode == "mesh" and pred.shape == truth.shape:
        return np.linalg.norm(pred - truth, axis=1)
    return cKDTree(truth).query(pred)[0]


def mse(pred, truth, mode: str) -> float:
    return float(np.mean(distance(pred, truth, mode) ** 2))


def input_panel(title: str, s: Spectrum) -> Panel | None:
    return None if s.vertices is None else Panel(title, s.vertices, s.faces)


def set_if(d: dict, key: str, value) -> None:
    if value is not None:
        d[key] = value
