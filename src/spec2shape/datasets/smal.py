"""Deprecated: use ``spec2shape.sources.smal``."""

from spec2shape.datasets import redirect

redirect(__name__)
