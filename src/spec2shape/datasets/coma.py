"""Deprecated: use ``spec2shape.sources.coma``."""

from spec2shape.datasets import redirect

redirect(__name__)
