"""Deprecated: use ``spec2shape.sources.common``."""

from spec2shape.datasets import redirect

redirect(__name__)
