"""Train a spectral autoencoder: ``python src/train.py [overrides]`` (see conf/train.yaml)."""

import os
from pathlib import Path

import hydra
from omegaconf import DictConfig

from spec2shape.config import register_resolvers

# Resolved by ${paths.root_dir} (conf/paths/default.yaml).
os.environ.setdefault("PROJECT_ROOT", str(Path(__file__).resolve().parents[1]))
register_resolvers()  # resume_dir: a resumed run continues in its own directory


@hydra.main(config_path="../conf", config_name="train", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    from hydra.core.hydra_config import HydraConfig

    from spec2shape.cli import user_errors

    with user_errors(
        "train", output_dir=HydraConfig.get().runtime.output_dir, log_dir=cfg.paths.log_dir
    ):
        from spec2shape.training import optimized_metric, train

        # The value a sweeper optimises (hparams_search=optuna), None otherwise.
        return optimized_metric(cfg, train(cfg))


if __name__ == "__main__":
    main()
