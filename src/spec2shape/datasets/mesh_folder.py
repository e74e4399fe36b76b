"""Deprecated: use ``spec2shape.sources.mesh_folder``."""

from spec2shape.datasets import redirect

redirect(__name__)
