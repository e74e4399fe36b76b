"""The analytic reference spectrum: the round sphere's Laplace–Beltrami eigenvalues."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np


def sphere_eigenvalues(k: int, radius: float | np.ndarray = 1.0) -> np.ndarray:
    """λ1..λk of the round sphere of radius r: l(l+1)/r², each with multiplicity 2l+1 (l ≥ 1).

    Parameters
    ----------
    k : int
    radius : float or ndarray, shape (N,)

    Returns
    -------
    ndarray, float64, shape (k,) for a scalar radius, (N, k) for an array of radii
        In 1/length² of the radius' unit (the constant mode λ0 = 0 excluded).
    """
    l = np.arange(1, int(np.sqrt(k)) + 2)
    unit = np.repeat(l * (l + 1.0), 2 * l + 1)[:k]
    r = np.asarray(radius, dtype=np.float64)
    return unit / r**2 if r.ndim == 0 else unit[None, :] / r[:, None] ** 2


def analytic_sphere_spectra(vertices, faces, k, order, normalize, boundary="neumann"):
    """A stand-in for the FEM spectrum of a sphere mesh (``compute_spectra``'s ``spectrum_fn``):
    the analytic λ1..λk of the round sphere whose radius is the mesh's mean vertex norm."""
    return sphere_eigenvalues(k, float(np.linalg.norm(vertices, axis=1).mean()))


def compute_spectra_cli():
    """``main`` of data_prep/compute_spectra.py, loaded from the script."""
    script = Path(__file__).resolve().parents[2] / "data_prep" / "compute_spectra.py"
    spec = importlib.util.spec_from_file_location("compute_spectra_cli", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main
