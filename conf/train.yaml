# Training entry point: python src/train.py [group=option ...] [key=value ...]
# Groups: data, model, callbacks, logger, trainer, paths, hydra, experiment, debug.
# Multirun (each job in its own directory under outputs/<task_name>/multiruns/<time>/<n>):
#   python src/train.py -m model.k=15,30,60
#   python src/train.py -m model.use_rho=true,false
# Local parallel jobs: add hydra/launcher=joblib (pip install hydra-joblib-launcher);
# SLURM: hydra/launcher=slurm (conf/hydra/launcher/slurm.yaml, hydra-submitit-launcher).
defaults:
  - data: synthetic
  - model: mesh_mlp
  - callbacks: default
  - logger: tensorboard
  - trainer: default
  - paths: default
  - hydra: default
  # This file's own keys override the groups above; experiment/debug configs override it.
  - _self_
  - experiment: null
  - hparams_search: null
  - debug: null

task_name: train
seed: 42          # null = no seeding
train: true
test: true        # test after training
test_ckpt: last   # last = the weights after the final epoch (fixed-epoch protocol); best = best val
ckpt_path: null   # resume: path to a Lightning checkpoint (e.g. .../checkpoints/last.ckpt)
# torch intra-op CPU threads. 1 is the fastest for these small MLPs on 2 cores and immune to
# oversubscription (several threads busy-waiting on a shared machine slowed steps ~10x
# here); null = torch's default (all cores), worth it for large meshes on an idle machine.
num_threads: 1
# hparams_search=optuna: the metric train.py returns to the sweeper (null: none).
optimized_metric: null

# A resumed run (ckpt_path=<run>/checkpoints/last.ckpt) continues in its own directory: the
# same checkpoints/, train.log and TensorBoard run (spec2shape.config.resume_dir). Otherwise
# the default of conf/hydra/default.yaml.
hydra:
  job:
    name: train   # the log file train.log (spec2shape.cli.hydra_task runs every entry script)
  run:
    dir: ${resume_dir:${ckpt_path},${paths.log_dir}/${task_name}/runs/${now:%Y-%m-%d}_${now:%H-%M-%S-%f}}

# One source of truth per key (docs/architecture.md, "Configs"): the number of eigenvalues is
# model.k (the model's latent_dim follows it unless set), the data module reads the same k;
# the data's seed (point subsets, epoch sampling) is the run's seed unless data.seed is set.
data:
  k: ${model.k}
  seed: ${seed}
