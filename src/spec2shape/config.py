"""Hydra plumbing shared by the drivers (training, evaluation, applications, explorer).

Objects are built from ``_target_`` configs with :func:`hydra.utils.instantiate`, as in the
lightning-hydra-template; this module holds what every driver needs around that, so no
driver imports another for it.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import hydra.utils

log = logging.getLogger(__name__)

__all__ = ["instantiate_collection"]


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
            raise ValueError(
                f"{what}.{name}: expected a config with a _target_, got {entry!r}; check "
                f"conf/{what}/."
            )
        log.info("Instantiating %s <%s>", what, entry["_target_"])
        objects.append(hydra.utils.instantiate(entry))
    return objects
