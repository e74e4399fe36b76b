"""Run an application over a trained checkpoint.

``python src/apply.py app=<name> ckpt_path=<run>/checkpoints/<x>.ckpt app.<option>=…`` with
``<name>`` one of shape_from_spectrum, style_transfer, exploration, editing, point_spectrum,
matching (conf/app/); ``python src/apply.py app=isospectralize app.source=<mesh>
app.target=<mesh or eigenvalue file>`` needs no checkpoint. Writes PLY / PNG / JSON files
to ``outputs/apply/runs/<time>/`` and prints the headline numbers with their units
(``numbers.json``) and the files' paths. See docs/applications.md.
"""

import os
from pathlib import Path

import hydra
from omegaconf import DictConfig

# Resolved by ${paths.root_dir} (conf/paths/default.yaml).
os.environ.setdefault("PROJECT_ROOT", str(Path(__file__).resolve().parents[1]))


@hydra.main(config_path="../conf", config_name="apply", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    from spec2shape.cli import user_errors

    output_dir = HydraConfig.get().runtime.output_dir
    with user_errors("apply", output_dir=output_dir, log_dir=cfg.paths.log_dir):
        import torch

        from spec2shape.apps.run import apply
        from spec2shape.apps.summary import apply_summary

        if cfg.get("num_threads"):
            torch.set_num_threads(int(cfg.num_threads))
        paths = apply(cfg, output_dir)
    print(apply_summary(cfg.app.name, paths))  # headline numbers with units, then the files


if __name__ == "__main__":
    main()
