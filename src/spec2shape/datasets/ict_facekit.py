"""Deprecated: use ``spec2shape.sources.ict_facekit``."""

from spec2shape.datasets import redirect

redirect(__name__)
