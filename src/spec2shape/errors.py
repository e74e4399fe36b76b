"""The project's own exceptions: one base class, so every entry script can tell them apart.

An error raised for something the *user* can fix — a bad file, a bad field, a config value
out of range — is a :class:`Spec2ShapeError`; its message says which file and field, what
was found and the fix. Entry scripts print that message alone (no traceback) and exit
non-zero; anything else is a bug and keeps its traceback. The subclasses also derive from
the built-in exception a caller would have caught before (``ValueError``,
``FileNotFoundError``), so ``except ValueError`` keeps working.
"""

from __future__ import annotations

__all__ = ["Spec2ShapeError", "InputError", "ConfigError", "MissingFileError"]


class Spec2ShapeError(Exception):
    """Base of the errors whose message is the whole story for the user."""


class InputError(Spec2ShapeError, ValueError):
    """A bad input file or argument (mesh, eigenvalues, dataset file, checkpoint)."""


class ConfigError(Spec2ShapeError, ValueError):
    """A config value that cannot be honoured (range, type, an override a driver ignores)."""


class MissingFileError(Spec2ShapeError, FileNotFoundError):
    """A file or directory that is named but does not exist."""
