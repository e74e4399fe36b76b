"""``apply(cfg)``: run one application over a trained checkpoint and write its files.

Behind ``python src/apply.py app=<name> ckpt_path=… app.<option>=…`` (``conf/apply.yaml``,
one ``conf/app/<name>.yaml`` per application). Each driver (:mod:`.drivers`, one module per
application) reads its inputs (:mod:`spec2shape.runs.inputs`), calls the application's plain
function and writes, into the Hydra run directory: PLY meshes / point clouds, a PNG panel
(inputs, result and, where known, ground truth and the NN baseline, coloured by per-vertex
distance to the ground truth), the eigenvalue plot (input spectrum, ρ of the result, the
cubic-FEM spectrum recomputed on the decoded mesh) and a JSON of the numbers with the
dataset's ``length_unit`` and a ``units`` map (:mod:`spec2shape.apps.summary`). It returns the
written paths.

The integer options of every application (:data:`INT_OPTIONS`: ``steps``, ``n``,
``decimate``, …) are checked before the checkpoint is read, so ``app.decimate=0`` or
``app.steps=-1`` is refused with the key and the fix instead of being ignored or failing
late.
written paths. Applications that need no trained model (:data:`MODEL_FREE_APPS`:
``isospectralize``) run without ``ckpt_path``; their driver gets the app config and the
output writer only.
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from spec2shape.apps.drivers.common import Context
from spec2shape.apps.drivers.editing import run_editing
from spec2shape.apps.drivers.exploration import run_exploration
from spec2shape.apps.drivers.isospectralize import run_isospectralize
from spec2shape.apps.drivers.matching import run_matching
from spec2shape.apps.drivers.point_spectrum import run_point_spectrum
from spec2shape.apps.drivers.shape_from_spectrum import run_shape_from_spectrum
from spec2shape.apps.drivers.style_transfer import run_style_transfer
from spec2shape.apps.outputs import Outputs
from spec2shape.apps.summary import length_unit_of, with_units
from spec2shape.config import check_int
from spec2shape.errors import ConfigError
from spec2shape.runs.run import RunOverrides, open_run

log = logging.getLogger(__name__)

__all__ = ["APPS", "INT_OPTIONS", "MODEL_FREE_APPS", "apply", "check_app_options"]

# Integer options of the applications (conf/app/*.yaml) -> their minimum.
INT_OPTIONS = {
    "steps": 1,
    "n": 1,
    "path_steps": 2,
    "k0": 1,
    "k1": 1,
    "icp_iterations": 1,
    "n_pairs": 1,
    "evaluate_pairs": 0,
    "seed": 0,
}
MIN_DECIMATE = 4  # vertices of the smallest closed mesh


def check_app_options(app: DictConfig) -> None:
    """Refuse integer options out of range (:data:`INT_OPTIONS`, ``decimate``) before work."""
    from spec2shape.config import check_no_empty  # (local: merges with the serving refactor)

    check_no_empty(app, "app")
    for key, minimum in INT_OPTIONS.items():
        if app.get(key) is not None:
            check_int(app[key], f"app.{key}", minimum=minimum)
    decimate = app.get("decimate")
    if decimate is None:
        return
    fix = f"give a vertex count >= {MIN_DECIMATE}, or app.decimate=null (no decimation)."
    if OmegaConf.is_list(decimate):
        for i, value in enumerate(decimate):
            if value is not None:
                check_int(value, f"app.decimate[{i}]", minimum=MIN_DECIMATE, fix=fix)
    elif app.name == "exploration":
        raise ConfigError(
            f"app.decimate={decimate!r}: exploration takes one count per corner, e.g. "
            "app.decimate=[300,250,200,350]."
        )
    else:
        check_int(decimate, "app.decimate", minimum=MIN_DECIMATE, fix=fix)


APPS = {
    "shape_from_spectrum": run_shape_from_spectrum,
    "style_transfer": run_style_transfer,
    "exploration": run_exploration,
    "editing": run_editing,
    "point_spectrum": run_point_spectrum,
    "matching": run_matching,
}

# Applications over input files only: driver(app_cfg, outputs) -> numbers.
MODEL_FREE_APPS = {
    "isospectralize": run_isospectralize,
}


def apply(
    cfg: DictConfig, output_dir: str | Path, overrides: list[str] | None = None
) -> list[Path]:
    """Run ``cfg.app.name`` over ``cfg.ckpt_path`` (or the shipped ``cfg.pretrained``; an app
    of ``MODEL_FREE_APPS`` needs neither); returns the written files (JSON last).

    The run is opened by :func:`spec2shape.runs.run.open_run` with the command line's data /
    paths overrides (:class:`~spec2shape.runs.run.RunOverrides`; ``overrides`` is the list
    ``cfg`` was composed with, default this Hydra job's)."""
    name = cfg.app.name
    check_app_options(cfg.app)
    if name in MODEL_FREE_APPS:
        out = Outputs(output_dir)
        numbers = MODEL_FREE_APPS[name](cfg.app, out)
        config = OmegaConf.to_container(cfg.app, resolve=True)
        # Mesh files declare no length unit: lengths are in the input meshes' own units.
        out.json("numbers", with_units({"app": name, "config": config, **numbers}, None))
        return out.paths
    if name not in APPS:
        raise ConfigError(
            f"unknown app {name!r}; choose one of {sorted(APPS)} or, without a checkpoint, "
            f"{sorted(MODEL_FREE_APPS)}."
        )
    if cfg.get("data_path"):
        raise ConfigError(
            f"data_path={cfg.data_path} is spelled data.path= now (as in train.py and eval.py): "
            f"pass data.path={cfg.data_path}"
        )
    run = open_run(
        cfg.get("ckpt_path"), cfg.get("pretrained"), overrides=RunOverrides.collect(cfg, overrides)
    )
    data = run.data()
    ctx = Context(run, data, Outputs(output_dir))
    numbers = APPS[name](ctx, cfg.app)
    numbers = {
        "app": name,
        "ckpt_path": str(run.ckpt_path),
        "dataset": str(data.path),
        "config": OmegaConf.to_container(cfg.app, resolve=True),
        **numbers,
    }
    ctx.out.json("numbers", with_units(numbers, length_unit_of(data)))
    return ctx.out.paths
