"""Deprecated: use ``spec2shape.sources.synthetic``."""

from spec2shape.datasets import redirect

redirect(__name__)
