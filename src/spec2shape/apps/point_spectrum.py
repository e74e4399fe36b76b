"""Spectrum of a point cloud: the learnt ``ρ(E(X))`` beside the classical estimators.

A PointNet checkpoint's encoder reads an unordered point cloud of any size (max-pooled
per-point features), so ``ρ(E(X))`` estimates λ1..λk of the sampled surface in one forward
pass. The classical estimates from the points alone are those of
:func:`spec2shape.spectral.point_cloud_spectrum`: Belkin–Sun–Wang's heat-kernel Laplacian
and the local-triangulation FEM (``robust_laplacian``, Clarenz et al.'s idea). When a
reference spectrum is known (the test shape's cubic-FEM spectrum), each estimate's total
relative error ``Σ_i |λ̂_i − λ_i| / λ_i`` (Fig. 11) is returned too.
"""

from __future__ import annotations

import logging

import numpy as np

from spec2shape.apps.shape_from_spectrum import encode_shape, spectral_error
from spec2shape.errors import InputError
from spec2shape.spectral import point_cloud_spectrum

log = logging.getLogger(__name__)

__all__ = ["CLASSICAL", "estimate_point_spectrum"]

CLASSICAL = ("belkin", "local_triangulation")


def estimate_point_spectrum(
    model, points, methods=CLASSICAL, reference=None, normalize: str = "none"
) -> dict:
    """λ1..λk of a point cloud by ρ(E(X)) and by classical estimators.

    Parameters
    ----------
    model : SpectralAutoencoder (PointNet encoder, eval mode, with ρ)
    points : (p, 3) float
    methods : iterable of {"belkin", "local_triangulation"}
    reference : (k,) float, optional
        The true spectrum, for the errors.
    normalize : {"none", "area"}
        Normalisation of the classical estimates (the training spectra's).

    Returns
    -------
    dict with ``spectra`` (name -> (k,) array, "ours" first) and, with a reference,
    ``errors`` (name -> float).
    """
    if model.hparams.recon != "chamfer":
        raise InputError(
            "spectrum from a point cloud needs a point-cloud (PointNet) checkpoint; this one "
            "is a mesh model whose encoder reads the training connectivity. Train one with "
            "model=pointnet data.mode=points."
        )
    if model.rho is None:
        raise InputError(
            "this checkpoint has no ρ (model.use_rho=false): it cannot estimate spectra."
        )
    pts = np.asarray(points, dtype=np.float64)
    k = int(model.hparams.k)
    spectra = {"ours": encode_shape(model, pts)[1]}
    for method in methods:
        try:
            spectra[method] = point_cloud_spectrum(pts, k=k, method=method, normalize=normalize)
        except (ValueError, RuntimeError, ImportError) as err:
            log.warning("%s estimate failed: %s", method, err)
            spectra[method] = None
    out = {"spectra": spectra}
    if reference is not None:
        ref = np.asarray(reference, dtype=np.float64)[:k]
        out["errors"] = {
            name: (None if ev is None else spectral_error(ev, ref)) for name, ev in spectra.items()
        }
    return out
