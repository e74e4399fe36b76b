"""The optional hooks of encoders and decoders, declared once.

:class:`~spec2shape.models.spectral_ae.SpectralAutoencoder` instantiates its encoder and
decoder from configs; most are plain networks, but the parametric latent spaces
(``components/linear.py``, ``components/smal.py``) need more from the model and from
training. What they may offer is declared here as ``runtime_checkable`` protocols, and the
code that looks a hook up tests ``isinstance(obj, Protocol)`` (``issubclass`` for the
class-level :class:`LatentSizedByData`) instead of an undeclared ``hasattr``:

* :class:`FittedToData` (decoder) — ``fit_to_data``, called by ``SpectralAutoencoder.setup``
  when training starts;
* :class:`LatentSizedByData` (decoder class) — ``latent_dim_from_data``, read by
  ``training.train`` for ``model.latent_dim=null``;
* :class:`DecoderAttached` (encoder) — ``attach_decoder``, called once the decoder exists;
* :class:`InverseOfLinear` (encoder) — ``set_inverse``, given the fitted linear decoder;
* :class:`StoredCodes` (encoder) — ``set_codes``, given the file's stored parameters;
* :class:`FittedToCodes` (π) — ``fit_to_codes``, given the training spectra and the fixed
  encoder's codes when training starts;
* :class:`BlendedResidual` (π) — ``set_blend``, the residual's weight chosen on validation.

A new encoder, decoder or π implements the methods of the protocols it needs; nothing else
has to change.
"""

from __future__ import annotations

import os
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "BlendedResidual",
    "DecoderAttached",
    "FittedToCodes",
    "FittedToData",
    "InverseOfLinear",
    "LatentSizedByData",
    "StoredCodes",
]


@runtime_checkable
class FittedToData(Protocol):
    """A fixed decoder fitted from the training data (no weights to learn)."""

    def fit_to_data(self, datamodule: Any, offset: Any, scale: Any, encoder: Any = None) -> None:
        """Fit from ``datamodule`` in the coordinates ``(x − offset) / scale``; tell
        ``encoder`` (an :class:`InverseOfLinear` or :class:`StoredCodes`) what it needs."""


@runtime_checkable
class LatentSizedByData(Protocol):
    """A decoder class whose latent size is given by the dataset file."""

    @staticmethod
    def latent_dim_from_data(path: str | os.PathLike) -> int:
        """The latent size of the model stored in the dataset file ``path``."""


@runtime_checkable
class DecoderAttached(Protocol):
    """An encoder that decodes with the model's decoder (to check or fit codes)."""

    def attach_decoder(self, decoder: Any) -> None:
        """Keep ``decoder`` for later use."""


@runtime_checkable
class InverseOfLinear(Protocol):
    """An encoder that is the least-squares inverse of a linear decoder."""

    def set_inverse(self, mean: np.ndarray, weight: np.ndarray) -> None:
        """Invert ``D(z) = mean + z weight``."""


@runtime_checkable
class StoredCodes(Protocol):
    """An encoder that returns stored codes for the file rows it knows."""

    def set_codes(self, codes: np.ndarray) -> None:
        """The stored codes of every file row, (N, latent_dim)."""


@runtime_checkable
class FittedToCodes(Protocol):
    """A π with a closed-form part fitted to the (fixed) encoder's training codes."""

    group_label: str | None
    remeshed_rows: bool

    def fit_to_codes(self, evals: Any, codes: Any, groups: Any = None) -> None:
        """Fit from training eigenvalues (N, k) in π's input unit and codes (N, latent_dim);
        ``groups`` (N,): the rows' values of the dataset label ``group_label``, or None.
        With ``remeshed_rows`` the rows include the re-meshed training shapes' spectra, each
        with its source shape's code and group."""


@runtime_checkable
class BlendedResidual(Protocol):
    """A π whose learnt residual enters evaluation with a weight chosen on validation."""

    has_residual: bool

    def set_blend(self, beta: float) -> None:
        """Weight of the residual in evaluation mode."""
