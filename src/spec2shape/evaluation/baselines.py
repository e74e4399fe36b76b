"""Nearest-neighbour baselines of the paper.

* **NN in spectrum space** (Table 1 row "NN"): for a query spectrum λ, return the training
  shape whose first ``k`` eigenvalues are closest to λ in the Euclidean norm; its vertices are
  the baseline's shape-from-spectrum answer.
* **NN in latent space** (Fig. 11 "NN"): for a query shape, return the training shape whose
  latent code ``E(X)`` is closest; its (ground-truth) spectrum is the baseline's estimate.

Both are exact brute-force searches (``torch.cdist`` in float64, in query chunks so memory stays
``O(chunk · N)``); ties resolve to the lowest training index.
"""

from __future__ import annotations

import numpy as np
import torch

from spec2shape.errors import InputError

__all__ = ["nearest_neighbor_indices", "nearest_neighbor_spectrum", "nearest_neighbor_latent"]

# Query rows per cdist call: 4096 × N float64 distances, e.g. 4096 × 20k = 640 MB at worst.
_CHUNK = 4096


def _as_matrix(x, name: str) -> torch.Tensor:
    t = x if isinstance(x, torch.Tensor) else torch.as_tensor(np.asarray(x))
    if t.ndim != 2:
        raise InputError(
            f"{name}: expected a 2-D array (rows, features), got shape {tuple(t.shape)}."
        )
    t = t.detach().to(dtype=torch.float64)
    if not bool(torch.isfinite(t).all()):
        rows = torch.nonzero(~torch.isfinite(t).all(dim=1)).flatten()[:10].tolist()
        raise InputError(f"{name}: rows {rows} contain NaN/inf; fill or drop them first.")
    return t


def nearest_neighbor_indices(reference, query, *, what: str = "features") -> torch.Tensor:
    """Index of the nearest reference row (Euclidean) for every query row.

    Parameters
    ----------
    reference : array_like or Tensor, shape (N, D)
        Candidate rows (e.g. the training set).
    query : array_like or Tensor, shape (Q, D)
        Rows to look up.
    what : str
        Name of the feature used in error messages.

    Returns
    -------
    Tensor, int64, shape (Q,)
        ``argmin_j ‖query[q] − reference[j]‖₂``, on ``query``'s device (CPU for arrays).

    Raises
    ------
    ValueError
        Wrong dimensionality, empty reference, mismatched feature sizes, NaN/inf entries.
    """
    ref = _as_matrix(reference, f"nearest neighbour: reference {what}")
    qry = _as_matrix(query, f"nearest neighbour: query {what}")
    if ref.shape[0] == 0:
        raise InputError(f"nearest neighbour: the reference {what} set is empty.")
    if ref.shape[1] != qry.shape[1]:
        raise InputError(
            f"nearest neighbour: reference {what} have {ref.shape[1]} columns but queries have "
            f"{qry.shape[1]}; both must use the same k / latent size."
        )
    ref = ref.to(qry.device)
    out = torch.empty(qry.shape[0], dtype=torch.int64, device=qry.device)
    for start in range(0, qry.shape[0], _CHUNK):
        block = qry[start : start + _CHUNK]
        # The matrix-multiplication shortcut ‖a‖²+‖b‖²−2ab loses digits for nearby points;
        # the direct difference keeps the search exact.
        dist = torch.cdist(block, ref, compute_mode="donot_use_mm_for_euclid_dist")
        out[start : start + block.shape[0]] = dist.argmin(dim=1)
    return out


def nearest_neighbor_spectrum(train_evals, query_evals) -> torch.Tensor:
    """Training shape whose spectrum is closest to each query spectrum (Table 1 "NN").

    Parameters
    ----------
    train_evals : array_like or Tensor, float, shape (N, k)
        λ_1..λ_k of the training shapes.
    query_evals : array_like or Tensor, float, shape (Q, k)
        λ_1..λ_k of the queries (e.g. spectra of decimated test meshes).

    Returns
    -------
    Tensor, int64, shape (Q,)
        Row indices into ``train_evals``.
    """
    return nearest_neighbor_indices(train_evals, query_evals, what="spectra")


def nearest_neighbor_latent(train_latents, query_latents) -> torch.Tensor:
    """Training shape whose latent code is closest to each query code (Fig. 11 "NN").

    Parameters
    ----------
    train_latents : array_like or Tensor, float, shape (N, z)
        ``E(X)`` of the training shapes.
    query_latents : array_like or Tensor, float, shape (Q, z)
        ``E(X)`` of the queries.

    Returns
    -------
    Tensor, int64, shape (Q,)
        Row indices into ``train_latents``.
    """
    return nearest_neighbor_indices(train_latents, query_latents, what="latent codes")
