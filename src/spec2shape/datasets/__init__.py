"""Deprecated alias of :mod:`spec2shape.sources` (renamed in 0.2; removed in 0.3).

The raw-source builders moved to ``spec2shape.sources`` so that they are not confused with
the torch datasets in :mod:`spec2shape.data.datasets`. ``import spec2shape.datasets.coma``
(and every other submodule) still works for one release: it returns the very module object
of ``spec2shape.sources.coma`` and emits a :class:`DeprecationWarning` naming the new path.
"""

from __future__ import annotations

import importlib
import sys
import warnings

OLD, NEW = "spec2shape.datasets", "spec2shape.sources"


def redirect(old_name: str) -> None:
    """Make ``sys.modules[old_name]`` the module it was renamed to, with a warning.

    Called by each stub submodule of this package; importing a module that replaces its own
    ``sys.modules`` entry is the documented way to alias a module (the import statement
    returns whatever ``sys.modules`` holds once the module body has run).
    """
    new_name = NEW + old_name[len(OLD) :]
    warnings.warn(
        f"{old_name} is deprecated and will be removed in spec2shape 0.3; import {new_name}",
        DeprecationWarning,
        stacklevel=3,
    )
    sys.modules[old_name] = importlib.import_module(new_name)


def __getattr__(name: str):
    # ``from spec2shape import datasets; datasets.coma`` without importing the submodule.
    if name.startswith("_"):
        raise AttributeError(name)
    try:
        return importlib.import_module(f"{OLD}.{name}")
    except ModuleNotFoundError as err:
        raise AttributeError(f"module {OLD!r} has no attribute {name!r}") from err
