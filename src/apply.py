"""Run an application over a trained checkpoint.

``python src/apply.py app=<name> ckpt_path=<run>/checkpoints/<x>.ckpt app.<option>=…`` with
``<name>`` one of shape_from_spectrum, style_transfer, exploration, editing, point_spectrum,
matching (conf/app/); ``python src/apply.py app=isospectralize app.source=<mesh>
app.target=<mesh or eigenvalue file>`` needs no checkpoint. Writes PLY / PNG / JSON files
to ``outputs/apply/runs/<time>/`` and prints the headline numbers with their units
(``numbers.json``) and the files' paths. See docs/applications.md.
"""

from spec2shape.cli import hydra_task


def work(cfg) -> None:
    import torch

    from spec2shape.apps.run import apply
    from spec2shape.apps.summary import apply_summary

    if cfg.get("num_threads"):
        torch.set_num_threads(int(cfg.num_threads))
    paths = apply(cfg, cfg.paths.output_dir)
    print(apply_summary(cfg.app.name, paths))  # headline numbers with units, then the files


main = hydra_task(__file__, "apply", work)

if __name__ == "__main__":
    main()
