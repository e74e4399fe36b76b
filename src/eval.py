"""Evaluate a trained run: ``python src/eval.py ckpt_path=<run>/checkpoints/<x>.ckpt [data=…]``.

Restores the model from the checkpoint and the data config from the training run's
``.hydra/config.yaml`` (unless ``data=…`` is given), runs ``trainer.test`` with the
evaluation callbacks (``conf/callbacks/evaluation.yaml``: Table 1, Fig. 11 curves) and writes
everything to a fresh ``outputs/eval/runs/<time>/`` directory. See conf/eval.yaml.
"""

import os
from pathlib import Path

import hydra
from omegaconf import DictConfig

# Resolved by ${paths.root_dir} (conf/paths/default.yaml).
os.environ.setdefault("PROJECT_ROOT", str(Path(__file__).resolve().parents[1]))


@hydra.main(config_path="../conf", config_name="eval", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    from spec2shape.cli import user_errors

    with user_errors(
        "eval", output_dir=HydraConfig.get().runtime.output_dir, log_dir=cfg.paths.log_dir
    ):
        from spec2shape.evaluate import evaluate

        evaluate(cfg)


if __name__ == "__main__":
    main()
