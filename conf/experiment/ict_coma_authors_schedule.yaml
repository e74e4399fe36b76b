# @package _global_
# The authors' schedule on the COMA-like ICT split, in the authors' parametrisation: 2,010
# epochs, evaluated with the weights of epoch 1999 (checkpoints/epoch_1999.ckpt; test it with
# python src/eval.py ckpt_path=<run>/checkpoints/epoch_1999.ckpt). last.ckpt is refreshed
# every epoch: resume an interrupted run with ckpt_path=<run>/checkpoints/last.ckpt.
# python src/train.py experiment=ict_coma_authors_schedule model.use_rho=true|false
defaults:
  - ict_coma_mesh
  - override /model: mesh_mlp_authors

task_name: ict_coma_authors_schedule

callbacks:
  epoch_1999:
    _target_: pytorch_lightning.callbacks.ModelCheckpoint
    dirpath: ${paths.output_dir}/checkpoints
    filename: "epoch_{epoch:04d}"
    monitor: null
    save_top_k: -1
    every_n_epochs: 2000   # saved after epoch index 1999 only (0-based), as the authors
    auto_insert_metric_name: false
    enable_version_counter: false

trainer:
  max_epochs: 2010
