"""Base of the fixed (parametric) encoders and decoders: sizes, the ``fitted`` flag.

A parametric latent (``linear``, ``smal``) has no weights: its model arrays are buffers set
from the data when training starts (``fit_to_data``, called by ``SpectralAutoencoder.setup``)
and restored from checkpoints. :class:`FixedModel` validates the sizes every such module is
built with and refuses to run before its arrays are set.
"""

from __future__ import annotations

import torch
from torch import nn

from spec2shape.errors import InputError

__all__ = ["FixedModel"]


class FixedModel(nn.Module):
    """Sizes ``n_vertices``, ``dim``, ``latent_dim`` and a ``fitted`` buffer.

    Subclasses set ``unfitted`` to what is missing and where it comes from.
    """

    unfitted = "has no model yet: it is set from the data"

    def __init__(self, n_vertices: int, dim: int, latent_dim: int):
        super().__init__()
        for name, value in (("n_vertices", n_vertices), ("dim", dim), ("latent_dim", latent_dim)):
            if int(value) != value or value < 1:
                raise InputError(f"{name} must be a positive integer, got {value!r}.")
        self.n_vertices, self.dim, self.latent_dim = int(n_vertices), int(dim), int(latent_dim)
        self.register_buffer("fitted", torch.zeros((), dtype=torch.bool))

    def _check_fitted(self) -> None:
        if not bool(self.fitted):
            raise RuntimeError(
                f"{self._name()} {self.unfitted} when training starts "
                "(SpectralAutoencoder.setup) and restored from checkpoints; call "
                "fit_to_data(datamodule, offset, scale) to use it alone."
            )

    def _name(self) -> str:
        return type(self).__name__
