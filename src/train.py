"""Train a spectral autoencoder: ``python src/train.py [overrides]`` (see conf/train.yaml)."""

import os
from pathlib import Path

import hydra
from omegaconf import DictConfig

# Resolved by ${paths.root_dir} (conf/paths/default.yaml).
os.environ.setdefault("PROJECT_ROOT", str(Path(__file__).resolve().parents[1]))


@hydra.main(config_path="../conf", config_name="train", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    from spec2shape.training import optimized_metric, train

    # The value a sweeper optimises (hparams_search=optuna), None otherwise.
    return optimized_metric(cfg, train(cfg))


if __name__ == "__main__":
    main()
