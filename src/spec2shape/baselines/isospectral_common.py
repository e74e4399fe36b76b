"""Pieces shared by the isospectralization methods: result record, decay, failures, error.

:mod:`~spec2shape.baselines.isospectralization` (surfaces in R³) and
:mod:`~spec2shape.baselines.planar_isospectralization` (planar domains) both use them; the
surface method dispatches planar input to the planar one, so they live here, below both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse.linalg as sla

__all__ = ["EIGENSOLVE_ERRORS", "IsospectralizationResult", "cosine_decay", "mean_relative_error"]

# What the eigenvalue computation of an optimised shape raises when that shape is invalid for
# it (validate_mesh: a degenerate triangle; shift-invert: no convergence, a failed
# factorisation); the optimisers restart from the last valid shape on these only.
EIGENSOLVE_ERRORS = (ValueError, np.linalg.LinAlgError, sla.ArpackNoConvergence)


def mean_relative_error(evals, target) -> float:
    """Mean of ``|λ_i / μ_i − 1|`` over the common length of ``evals`` and ``target``.

    Parameters
    ----------
    evals, target : array_like, float, shape (k,) and (K,), K ≥ k
        Target values must be non-zero (Neumann spectra exclude the constant mode).
    """
    lam = np.asarray(evals, dtype=np.float64).ravel()
    mu = np.asarray(target, dtype=np.float64).ravel()[: lam.size]
    return float(np.mean(np.abs(lam / mu - 1.0)))


@dataclass
class IsospectralizationResult:
    """Output of :func:`isospectralize`.

    Attributes
    ----------
    vertices : ndarray, float64, shape (n, 3) or (n, 2)
        Optimised shape, in the input's length unit.
    history : list of dict
        One entry per step: ``stage`` (matched eigenvalues), ``step``, ``total`` and the
        terms of :data:`TERMS` (the signed ``−w_v d V`` as ``volume``), in metre units.
    seconds : float
        Wall time of the optimisation.
    restarts : int
        Jittered restarts after failed eigensolves or non-finite losses.
    config : dict
    evals : ndarray, float64, shape (k,), or None
        The result's eigenvalues as optimised (input units), when the method returns them.
    rel_error : float or None
        Mean relative error of ``evals`` to the target (:func:`mean_relative_error`).
    flipped : int or None
        Planar method: triangles whose orientation differs from the start's.
    """

    vertices: np.ndarray
    history: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    restarts: int = 0
    config: dict = field(default_factory=dict)
    evals: np.ndarray | None = None
    rel_error: float | None = None
    flipped: int | None = None


def cosine_decay(step: int, steps: int, target: float) -> float:
    """Weight factor ``d(t)`` at (1-based) ``step`` of a ``steps``-step stage."""
    half = steps / 2.0
    c = 0.5 * (1.0 + math.cos(math.pi * min(step, half) / half))
    return (1.0 - target) * c + target
