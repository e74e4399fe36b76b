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

import os

import numpy as np
import torch

from spec2shape.apps.shape_from_spectrum import check_spectrum
from spec2shape.errors import ConfigError, InputError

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


def grid_bytes(n: int, n_vertices: int, dim: int, code_size: int) -> int:
    """Peak memory of :func:`explore_grid` for an ``n × n`` grid, estimated: the bilinear
    codes (float64, with their broadcast temporaries) and the decoded shapes (float32 from
    the decoder, then float64)."""
    return int(n) ** 2 * (int(n_vertices) * int(dim) * (4 + 8) + 4 * int(code_size) * 8)


def available_bytes() -> int | None:
    """Memory available to this process (Linux ``MemAvailable``), or None if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_grid_memory(n: int, n_vertices: int, dim: int, code_size: int, key: str = "app.n"):
    """Refuse an ``n × n`` grid whose estimated memory (:func:`grid_bytes`) exceeds the
    memory available (:func:`available_bytes`), before anything is allocated."""
    need = grid_bytes(n, n_vertices, dim, code_size)
    have = available_bytes()
    if have is not None and need > have:
        largest = max(2, int((have / grid_bytes(1, n_vertices, dim, code_size)) ** 0.5))
        raise ConfigError(
            f"{key}={n}: an {n} × {n} grid of {n_vertices}-vertex shapes needs about "
            f"{need / 2**30:,.1f} GiB, more than the {have / 2**30:,.1f} GiB of memory available; "
            f"lower {key} (at most about {largest} here; the default is 5)."
        )
    return need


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
