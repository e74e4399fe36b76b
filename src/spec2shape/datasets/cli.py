"""Deprecated: use ``spec2shape.sources.cli``."""

from spec2shape.datasets import redirect

redirect(__name__)
