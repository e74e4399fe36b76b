"""Trained-run I/O: everything that serves a trained run to eval, apply, explore and report.

* :mod:`.run` — ``open_run(ckpt_path=… | pretrained=…)`` → :class:`~.run.Run`, the trained run
  as one object: the model, its run directory and config, k, the data (config, datamodule and
  arrays from one place), the spectrum settings and ``run.spectrum(vertices, faces)``; and
  :class:`~.run.RunOverrides`, the one collector of a command line's data / paths overrides;
* :mod:`.checkpoints` — read a checkpoint (named errors for missing, truncated or foreign
  files) and build its model;
* :mod:`.inputs` — the one loader of user input files (meshes, point clouds, eigenvalue
  files, ``test:<i>`` references) into a shape and its spectrum, computed with the run's
  dataset settings; :class:`~.inputs.RunData`, the run's dataset in memory;
* :mod:`.pretrained` — the small models shipped with the package (``read_pretrained``);
  :mod:`.export` writes one from a training run.

It sits above the models and the evaluation code and below the drivers (``training``,
``evaluate``, ``apps``, ``explorer``); ``pyproject.toml``'s import-linter contract checks it.
"""

from spec2shape.runs.run import Run, RunOverrides, open_run

__all__ = ["Run", "RunOverrides", "open_run"]
