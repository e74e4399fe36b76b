"""Shape exploration: bilinear grids and linear paths, in latent or eigenvalue space.

Four input spectra λ^(00), λ^(01), λ^(10), λ^(11) (e.g. of low-resolution meshes of
different connectivity — only their spectra are used) span a grid: for ``s, t ∈ [0, 1]``

    latent space:      X(s, t) = D( B(π(λ^(00)), π(λ^(01)), π(λ^(10)), π(λ^(11)); s, t) )
    eigenvalue space:  X(s, t) = D(π( B(λ^(00), λ^(01), λ^(10), λ^(11); s, t) ))

with the bilinear blend ``B(c; s, t) = (1−s)(1−t) c00 + s(1−t) c01 + (1−s)t c10 + st c11``
(``s`` along a row, ``t`` down the columns). The corners are exactly ``D(π(λ^(ij)))`` in both
spaces; inside, the latent grid follows the decoder's manifold while the eigenvalue grid
interpolates intrinsic geometry (a blend of non-decreasing spectra is non-decreasing, so
every grid point is again a valid spectrum). A two-shape path is the grid's first row.
"""

from __future__ import annotations

import numpy as np
import torch

from spec2shape.apps.shape_from_spectrum import check_spectrum
from spec2shape.errors import InputError

__all__ = ["SPACES", "bilinear", "explore_grid", "explore_path"]

SPACES = ("latent", "spectrum")


def bilinear(corners, n: int) -> np.ndarray:
    """Bilinear blend of four corner vectors on an ``n × n`` grid.

    Parameters
    ----------
    corners : (4, D) float
        ``c00, c01, c10, c11`` (top-left, top-right, bottom-left, bottom-right).
    n : int, >= 2

    Returns
    -------
    (n, n, D) float64; ``[0, 0] = c00``, ``[0, -1] = c01``, ``[-1, 0] = c10``, ``[-1, -1] = c11``.
    """
    c = np.asarray(corners, dtype=np.float64)
    if c.ndim != 2 or c.shape[0] != 4:
        raise InputError(f"bilinear: corners must be (4, D), got {c.shape}.")
    if n < 2:
        raise InputError(f"bilinear: the grid needs n >= 2 points per side, got {n}.")
    s = np.linspace(0.0, 1.0, n)
    t = s[:, None, None]
    s = s[None, :, None]
    return (1 - s) * (1 - t) * c[0] + s * (1 - t) * c[1] + (1 - s) * t * c[2] + s * t * c[3]


@torch.no_grad()
def _decode_codes(model, codes: np.ndarray, space: str) -> np.ndarray:
    flat = torch.as_tensor(codes.reshape(-1, codes.shape[-1]), dtype=torch.float32)
    z = flat if space == "latent" else model.spectrum_to_latent(flat)
    return model.decode(z).double().numpy()


def _check_space(space: str) -> None:
    if space not in SPACES:
        raise InputError(f"space must be one of {SPACES}, got {space!r}.")


@torch.no_grad()
def explore_grid(model, evals, n: int = 5, space: str = "latent") -> np.ndarray:
    """Decoded ``n × n`` grid spanned by four spectra.

    Parameters
    ----------
    model : SpectralAutoencoder (eval mode)
    evals : (4, k) float, the corner spectra (order as :func:`bilinear`)
    n : int
    space : {"latent", "spectrum"}

    Returns
    -------
    (n, n, n_vertices, d) float64 shapes.
    """
    _check_space(space)
    lam = check_spectrum(model, evals, "corner spectra")
    if lam.shape[0] != 4:
        raise InputError(f"explore_grid needs 4 corner spectra, got {lam.shape[0]}.")
    if space == "latent":
        corners = model.spectrum_to_latent(torch.as_tensor(lam, dtype=torch.float32))
        corners = corners.double().numpy()
    else:
        corners = lam
    codes = bilinear(corners, n)
    shapes = _decode_codes(model, codes, space)
    return shapes.reshape(n, n, *shapes.shape[1:])


def explore_path(model, evals_a, evals_b, steps: int = 7, space: str = "latent") -> np.ndarray:
    """Decoded linear path from spectrum a to spectrum b: ``(steps, n_vertices, d)``."""
    _check_space(space)
    lam = check_spectrum(model, np.stack([evals_a, evals_b]), "path end spectra")
    if steps < 2:
        raise InputError(f"a path needs steps >= 2, got {steps}.")
    t = np.linspace(0.0, 1.0, steps)[:, None]
    if space == "latent":
        with torch.no_grad():
            ends = model.spectrum_to_latent(torch.as_tensor(lam, dtype=torch.float32))
        ends = ends.double().numpy()
    else:
        ends = lam
    return _decode_codes(model, (1 - t) * ends[0] + t * ends[1], space)
