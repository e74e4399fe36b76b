"""Trained-run I/O: everything that serves a trained run to eval, apply, explore and report.

* :mod:`.checkpoints` — read a checkpoint (named errors for missing, truncated or foreign
  files) and restore the run beside it (``load_trained`` → ``TrainedRun``: the model, the
  training config, the run's data);
* :mod:`.inputs` — the one loader of user input files (meshes, point clouds, eigenvalue
  files, ``test:<i>`` references) into a shape and its spectrum, computed as the run's
  dataset computed its spectra;
* :mod:`.pretrained` — the small models shipped with the package (``load_pretrained(name)``
  → a ``TrainedRun`` whose data are its shipped example shapes), and ``export`` to write one.

It sits above the models and the evaluation code and below the drivers (``training``,
``evaluate``, ``apps``, ``explorer``); ``pyproject.toml``'s import-linter contract checks it.
"""
