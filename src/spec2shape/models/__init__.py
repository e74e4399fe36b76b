"""Models: the spectral autoencoder and its building blocks."""

from spec2shape.models.spectral_ae import SpectralAutoencoder

__all__ = ["SpectralAutoencoder"]
