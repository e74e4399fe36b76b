"""Hydra plumbing shared by the drivers (training, evaluation, applications, explorer).

Objects are built from ``_target_`` configs with :func:`hydra.utils.instantiate`, as in the
lightning-hydra-template; this module holds what every driver needs around that, so no
driver imports another for it: :func:`instantiate_collection`, and the one home of the
checks of config values (:func:`check_int`: integers in a range, refused before any work
starts with the key, the value found and the fix).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import hydra.utils

from spec2shape.errors import ConfigError
from spec2shape.run_dir import RunDir

log = logging.getLogger(__name__)

__all__ = ["check_int", "instantiate_collection", "register_resolvers", "resume_dir"]


def resume_dir(ckpt_path: str | None, default: str) -> str:
    """The run directory of a resumed training run, else ``default``.

    ``ckpt_path=<run>/checkpoints/<x>.ckpt`` of a run written by ``src/train.py`` gives
    ``<run>`` (:meth:`spec2shape.run_dir.RunDir.of`, the one rule), so resuming continues its
    checkpoints, log and TensorBoard run; any other checkpoint (moved, foreign, not in a
    run's ``checkpoints/``) starts a fresh directory. Registered as the ``resume_dir``
    resolver (``conf/train.yaml``, ``hydra.run.dir``).
    """
    if ckpt_path:
        run = RunDir.of(str(ckpt_path))
        if run is not None and run.holds_checkpoint(str(ckpt_path)):
            return str(run.root)
    return default


def register_resolvers() -> None:
    """Register the project's OmegaConf resolvers (before Hydra composes a config)."""
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver("resume_dir"):
        OmegaConf.register_new_resolver("resume_dir", resume_dir)


def check_int(
    value: Any,
    key: str,
    *,
    minimum: int | None = 1,
    maximum: int | None = None,
    fix: str = "",
) -> int:
    """``value`` as an int in ``[minimum, maximum]``, else a :class:`ConfigError` naming ``key``.

    Accepts ints and integral strings/floats (``"30"``, ``30.0``: command-line values);
    refuses booleans, fractions and text (``"abc"``).

    Parameters
    ----------
    value : object
        The config value.
    key : str
        Its dotted config key (``trainer.max_epochs``), or CLI flag (``--k``).
    minimum, maximum : int or None
        Inclusive bounds (None: unbounded).
    fix : str
        Appended to the message (what to pass instead).
    """
    fix = fix[:1].upper() + fix[1:]
    number = None
    if not isinstance(value, bool):
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = None
    if number is None or not number.is_integer():
        raise ConfigError(
            f"{key}={value!r}: expected an integer{_range(minimum, maximum)}. {fix}".rstrip()
        )
    number = int(number)
    if (minimum is not None and number < minimum) or (maximum is not None and number > maximum):
        raise ConfigError(
            f"{key}={value!r} is out of range: expected an integer{_range(minimum, maximum)}. "
            f"{fix}".rstrip()
        )
    return number


def _range(minimum: int | None, maximum: int | None) -> str:
    if minimum is not None and maximum is not None:
        return f" in {minimum}..{maximum}"
    if minimum is not None:
        return f" >= {minimum}"
    return f" <= {maximum}" if maximum is not None else ""


def instantiate_collection(cfg: Mapping | None, what: str) -> list[Any]:
    """Instantiate every entry with a ``_target_`` of a config mapping (callbacks, loggers).

    ``None`` or an empty mapping gives ``[]``; an entry without ``_target_`` is an error
    naming it.
    """
    if not cfg:
        return []
    objects = []
    for name, entry in cfg.items():
        if not isinstance(entry, Mapping) or "_target_" not in entry:
            raise ConfigError(
                f"{what}.{name}: expected a config with a _target_, got {entry!r}; check "
                f"conf/{what}/."
            )
        log.info("Instantiating %s <%s>", what, entry["_target_"])
        objects.append(hydra.utils.instantiate(entry))
    return objects


register_resolvers()  # so that every composition of conf/train.yaml resolves (tests included)
