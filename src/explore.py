"""Explore a trained run in the browser (``conf/explore.yaml``).

    python src/explore.py ckpt_path=<run>/checkpoints/<x>.ckpt

Serves a local web page (``explore.host``/``explore.port``, localhost by default) where band
and per-eigenvalue sliders edit a test shape's spectrum and every move decodes D(π(μ)).
See conf/explore.yaml and spec2shape.explorer.
"""

import os
from pathlib import Path

import hydra
from omegaconf import DictConfig

# Resolved by ${paths.root_dir} (conf/paths/default.yaml).
os.environ.setdefault("PROJECT_ROOT", str(Path(__file__).resolve().parents[1]))


@hydra.main(config_path="../conf", config_name="explore", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    from spec2shape.cli import user_errors

    with user_errors(
        "explore", output_dir=HydraConfig.get().runtime.output_dir, log_dir=cfg.paths.log_dir
    ):
        from spec2shape.explorer.run import serve

        serve(cfg)


if __name__ == "__main__":
    main()
