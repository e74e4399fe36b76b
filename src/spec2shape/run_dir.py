"""The layout of a run directory: the one rule that maps a checkpoint or a results file to its run.

Every Hydra job (``src/train.py``, ``src/eval.py``, ``src/apply.py``, ``src/explore.py``)
writes into its own directory, and Hydra saves the job's config there::

    <run>/.hydra/config.yaml          the composed config (unresolved)
    <run>/.hydra/overrides.yaml       the command line's overrides
    <run>/checkpoints/<name>.ckpt     training only (Lightning's ModelCheckpoint)
    <run>/train.log, <run>/tensorboard/ ...

**The rule.** The run of a path is the nearest directory *at or above* it that holds
``.hydra/config.yaml`` (for a file, starting at its folder). So
``<run>/checkpoints/last.ckpt`` → ``<run>``, and a results CSV written anywhere below an
evaluation job's directory → that job. Training's resume (``resume_dir``, which continues a
run in its own directory), the restoring of a trained run's config (``runs.open_run``), the
export of a shipped model and ``report.py``'s reading of run configs all use
:meth:`RunDir.of`; none has a rule of its own.

Pure path logic: it reads no config and imports nothing of the project, so the lowest layers
(``config``'s resolver) can use it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

__all__ = ["RunDir"]


@dataclass(frozen=True)
class RunDir:
    """A Hydra job's directory (``root``) and the files it holds.

    Attributes
    ----------
    root : Path
        The directory (absolute).
    """

    root: Path

    HYDRA = ".hydra"
    CONFIG = "config.yaml"
    OVERRIDES = "overrides.yaml"
    CHECKPOINTS = "checkpoints"

    @classmethod
    def of(cls, path: str | os.PathLike) -> RunDir | None:
        """The run that ``path`` (a checkpoint, a results file, a run's sub-folder) belongs to.

        The nearest directory at or above ``path`` holding ``.hydra/config.yaml``; None when
        there is none (a checkpoint moved away from its run).
        """
        path = Path(path).expanduser().absolute()
        start = path if path.is_dir() else path.parent
        for d in (start, *start.parents):
            if (d / cls.HYDRA / cls.CONFIG).is_file():
                return cls(d)
        return None

    @property
    def config_path(self) -> Path:
        """``.hydra/config.yaml``: the job's composed config, unresolved."""
        return self.root / self.HYDRA / self.CONFIG

    @property
    def overrides_path(self) -> Path:
        """``.hydra/overrides.yaml``: the job's command-line overrides."""
        return self.root / self.HYDRA / self.OVERRIDES

    @property
    def checkpoints(self) -> Path:
        """``checkpoints/``: where training saves ``last.ckpt`` and the epoch checkpoints."""
        return self.root / self.CHECKPOINTS

    @property
    def last_checkpoint(self) -> Path:
        """``checkpoints/last.ckpt``: what a resume or an evaluation usually starts from."""
        return self.checkpoints / "last.ckpt"

    def holds_checkpoint(self, path: str | os.PathLike) -> bool:
        """Whether ``path`` lies in this run's ``checkpoints/`` folder (a training run's)."""
        path = Path(path).expanduser().absolute()
        return path.parent == self.checkpoints
