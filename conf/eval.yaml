# Evaluation entry point: python src/eval.py ckpt_path=<run>/checkpoints/<name>.ckpt [overrides]
# The model comes from the checkpoint; the data config from the training run's
# .hydra/config.yaml next to it, unless data=<name> is given here (data_from=config forces the
# config below, data_from=run forces the run's). data.<key>=... overrides apply either way.
# Outputs (evaluation/*.csv|md|png, meshes, TensorBoard) go to outputs/eval/runs/<time>/.
defaults:
  - data: synthetic
  - model: mesh_mlp
  - callbacks: evaluation
  - logger: tensorboard
  - trainer: default
  - paths: default
  - hydra: default
  - _self_

task_name: eval
seed: 42
ckpt_path: ???
data_from: auto   # auto | run | config

# As in train.yaml (used with data=<name>; a restored run's data keeps the run's values).
data:
  k: ${model.k}
  seed: ${seed}

hydra:
  job:
    name: eval   # the log file eval.log
