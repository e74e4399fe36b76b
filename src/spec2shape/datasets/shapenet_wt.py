"""Deprecated: use ``spec2shape.sources.shapenet_wt``."""

from spec2shape.datasets import redirect

redirect(__name__)
