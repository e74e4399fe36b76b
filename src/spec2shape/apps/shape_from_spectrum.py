"""Shape from spectrum and super-resolution: ``X̂ = D(π(λ))``.

A spectrum λ1..λk — given, or computed with cubic FEM on a mesh of *any* resolution and
connectivity — is mapped by π to a latent code and decoded by D into the training set's
connectivity: a low-resolution or differently meshed input comes back as a full-resolution
shape in correspondence with the training set (the paper's super-resolution, Sec. 5).

How far the result honours its spectrum is measured twice: by the model itself,
``ρ(E(X̂))`` (cheap, learnt), and by recomputing the cubic-FEM spectrum of the decoded mesh
(exact, independent of the networks). Both are returned with the relative spectral error
``Σ_i |λ̂_i − λ_i| / λ_i`` of the paper's Fig. 11.
"""

from __future__ import annotations

import logging

import numpy as np
import torch

from spec2shape.errors import InputError
from spec2shape.spectral.settings import SpectrumSettings

log = logging.getLogger(__name__)

__all__ = [
    "check_spectrum",
    "decode_spectrum",
    "encode_shape",
    "recomputed_spectrum",
    "spectral_error",
    "super_resolve",
]


def check_spectrum(model, evals, name: str = "spectrum") -> np.ndarray:
    """Validate ``(k,)`` or ``(B, k)`` eigenvalues for ``model`` → float64 (B, k)."""
    k = int(model.hparams.k)
    lam = np.atleast_2d(np.asarray(evals, dtype=np.float64))
    if lam.ndim != 2 or lam.shape[1] != k:
        raise InputError(
            f"{name}: {lam.shape[-1]} eigenvalues given, the model maps k={k}; pass λ1..λ{k} "
            f"(compute them with src/spectrum.py --k {k})."
        )
    if not np.isfinite(lam).all():
        raise InputError(f"{name}: eigenvalues contain NaN/inf.")
    return lam


@torch.no_grad()
def decode_spectrum(model, evals) -> np.ndarray:
    """``D(π(λ))``: ``(k,)`` → ``(n, d)`` or ``(B, k)`` → ``(B, n, d)`` float64."""
    lam = check_spectrum(model, evals)
    out = model.shape_from_spectrum(torch.as_tensor(lam, dtype=torch.float32))
    out = out.double().numpy()
    return out[0] if np.ndim(evals) == 1 else out


@torch.no_grad()
def encode_shape(model, shapes) -> tuple[np.ndarray, np.ndarray | None]:
    """``E(X)`` and, when the model has ρ, ``ρ(E(X))`` for ``(n, d)`` or ``(B, n, d)`` shapes."""
    x = np.asarray(shapes, dtype=np.float32)
    single = x.ndim == 2
    z = model.encode(torch.as_tensor(x[None] if single else x))
    rho = model.latent_to_spectrum(z).double().numpy() if model.rho is not None else None
    z = z.double().numpy()
    if single:
        return z[0], (None if rho is None else rho[0])
    return z, rho


def recomputed_spectrum(vertices, faces, k: int, settings: SpectrumSettings | None = None):
    """FEM λ1..λk of a decoded mesh with the dataset's ``settings`` (default: the project's,
    cubic), or None when the mesh is degenerate (logged)."""
    settings = SpectrumSettings() if settings is None else settings
    try:
        return settings.spectrum(vertices, faces, k, component="largest", source="decoded mesh")
    except (ValueError, RuntimeError) as err:
        log.warning("spectrum of the decoded mesh failed: %s", err)
        return None


def spectral_error(estimate, reference) -> float:
    """``Σ_i |λ̂_i − λ_i| / λ_i`` (the paper's Fig. 11 total error)."""
    est, ref = np.asarray(estimate, dtype=np.float64), np.asarray(reference, dtype=np.float64)
    return float(np.sum(np.abs(est - ref) / ref))


def super_resolve(model, evals, faces, settings: SpectrumSettings | None = None) -> dict:
    """Decode a spectrum and check how well the result honours it.

    Parameters
    ----------
    model : SpectralAutoencoder (eval mode)
    evals : (k,) float
        The input spectrum.
    faces : (m, 3) int or None
        The training connectivity (the decoder's output order); None for point-cloud
        models (no FEM spectrum then).
    settings : SpectrumSettings, optional
        How the recomputed spectrum is computed (the training spectra's: ``Run.settings``).

    Returns
    -------
    dict with ``vertices`` (n, 3), ``rho`` (k,) = ρ(E(X̂)) or None, ``fem`` (k,) or None and
    ``error_rho`` / ``error_fem`` (relative spectral errors to the input, or None).
    """
    lam = check_spectrum(model, evals)[0]
    vertices = decode_spectrum(model, lam)
    _, rho = encode_shape(model, vertices) if model.rho is not None else (None, None)
    fem = None if faces is None else recomputed_spectrum(vertices, faces, lam.size, settings)
    return {
        "vertices": vertices,
        "rho": rho,
        "fem": fem,
        "error_rho": None if rho is None else spectral_error(rho, lam),
        "error_fem": None if fem is None else spectral_error(fem, lam),
    }
