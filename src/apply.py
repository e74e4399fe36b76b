"""Run an application over a trained checkpoint.

``python src/apply.py app=<name> ckpt_path=<run>/checkpoints/<x>.ckpt app.<option>=…`` with
``<name>`` one of shape_from_spectrum, style_transfer, exploration, editing, point_spectrum,
matching (conf/app/); ``python src/apply.py app=isospectralize app.source=<mesh>
app.target=<mesh or eigenvalue file>`` needs no checkpoint. Writes PLY / PNG / JSON files
to ``outputs/apply/runs/<time>/`` and prints their paths. See docs/applications.md.
"""

import os
from pathlib import Path

import hydra
from omegaconf import DictConfig

# Resolved by ${paths.root_dir} (conf/paths/default.yaml).
os.environ.setdefault("PROJECT_ROOT", str(Path(__file__).resolve().parents[1]))


@hydra.main(config_path="../conf", config_name="apply", version_base="1.3")
def main(cfg: DictConfig) -> None:
    import torch
    from hydra.core.hydra_config import HydraConfig

    from spec2shape.apps.run import apply

    if cfg.get("num_threads"):
        torch.set_num_threads(int(cfg.num_threads))
    paths = apply(cfg, HydraConfig.get().runtime.output_dir)
    print(f"{cfg.app.name}: wrote {len(paths)} files")
    for path in paths:
        print(f"  {path}")


if __name__ == "__main__":
    main()
