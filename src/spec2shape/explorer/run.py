"""``python src/explore.py [ckpt_path=…]``: load a trained run and serve its explorer page.

The run comes from :func:`spec2shape.runs.run.open_run` (errors name a missing or foreign
checkpoint); without ``ckpt_path`` it is the shipped model ``pretrained=<name>``
(:mod:`spec2shape.runs.pretrained`, the ICT-FaceKit face model by default), whose shapes come
with it. The dataset comes from the run's saved config (``data.<key>=…`` overrides,
e.g. ``data.path=<file>.h5`` when the file moved; a missing file fails with the command
that creates it). Extra page actions are Hydra objects under ``explore.actions``
(name → ``_target_`` of a callable ``fn(session)``, ``_partial_: true`` for functions with
options). Serves until interrupted (Ctrl-C or SIGTERM), then stops the server.
"""

from __future__ import annotations

import logging
import signal
import threading
from pathlib import Path

import hydra.utils
from omegaconf import DictConfig

from spec2shape.config import check_host, check_int, check_interval
from spec2shape.errors import ConfigError
from spec2shape.explorer.app import ExplorerApp
from spec2shape.explorer.session import ExplorerSession
from spec2shape.runs.pretrained import DEFAULT
from spec2shape.runs.run import RunOverrides, open_run

log = logging.getLogger(__name__)

__all__ = ["build_app", "serve"]


def build_app(cfg: DictConfig, overrides: list[str] | None = None) -> ExplorerApp:
    """The explorer of ``cfg`` (``conf/explore.yaml``), serving but not blocking.

    The run is opened by :func:`spec2shape.runs.run.open_run` with the command line's data /
    paths overrides (:class:`~spec2shape.runs.run.RunOverrides`; ``overrides``: the list
    ``cfg`` was composed with, default this Hydra job's), as apply and eval open it."""
    ex = cfg.explore
    # Checked before the (slow) checkpoint load and before any server starts.
    check_int(ex.port, "explore.port", minimum=1, maximum=65535, fix="e.g. explore.port=8080.")
    check_int(ex.max_shapes, "explore.max_shapes", fix="e.g. explore.max_shapes=100.")
    check_host(ex.host)
    gain_range = check_interval(ex.gain_range, "explore.gain_range", minimum=0)
    if ex.get("save_dir"):
        raise ConfigError(
            f"explore.save_dir is spelled explore.out now: pass explore.out={ex.save_dir}"
        )
    ckpt = str(cfg.get("ckpt_path") or "")
    # pretrained: null is the shipped ICT face model when no checkpoint is given; both given
    # is refused by open_run, naming them.
    pretrained = cfg.get("pretrained") or (None if ckpt else DEFAULT)
    run = open_run(ckpt or None, pretrained, overrides=RunOverrides.collect(cfg, overrides))
    session = ExplorerSession.from_run(
        run, split=ex.split, max_shapes=int(ex.max_shapes), order=ex.order
    )
    actions = {
        name: hydra.utils.instantiate(spec) for name, spec in (ex.get("actions") or {}).items()
    }
    return ExplorerApp(
        session,
        host=ex.host,
        port=int(ex.port),
        save_dir=Path(ex.out),
        gain_range=gain_range,
        color_scale=None if ex.get("color_scale") is None else float(ex.color_scale),
        up=ex.up,
        environment_map=bool(ex.environment_map),
        actions=actions,
        exact=dict(ex.get("exact") or {}),
    )


def serve(cfg: DictConfig) -> None:
    """Build the explorer, log its URL and serve until Ctrl-C or SIGTERM."""
    app = build_app(cfg)
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    log.info(
        "explorer of %s (%d %s shapes) at %s — Ctrl-C to stop",
        cfg.get("ckpt_path") or f"the shipped model {cfg.get('pretrained') or DEFAULT!r}",
        len(app.session.shapes),
        cfg.explore.split,
        app.url,
    )
    try:
        done.wait()
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()
        log.info("explorer stopped")
