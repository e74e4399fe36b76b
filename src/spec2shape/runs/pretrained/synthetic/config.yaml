data:
  _target_: spec2shape.data.datamodules.SpectralDataModule
  path: /work/wt-synthetic-default/data/synthetic.h5
  mode: mesh
  batch_size: 16
  num_workers: 0
  n_points: null
  resample_points: false
  boundary: neumann
  prepare:
    _target_: spec2shape.sources.synthetic.prepare_synthetic
    _partial_: true
    n_shapes: 1500
    poses_per_style: 1
    n_rings: 32
    n_around: 12
    variant: closed
    length_range:
    - 2.5
    - 7.0
    radius_range:
    - 0.2
    - 0.45
    ellipticity_range:
    - 1.0
    - 1.6
    profile_amplitude: 0.15
    bump_amplitude_range:
    - 0.3
    - 0.9
    bump_position_range:
    - 0.15
    - 0.4
    bump_width_range:
    - 0.04
    - 0.1
    max_bend: 0.0
    options:
      _target_: spec2shape.sources.common.PrepOptions
      K: 30
      order: 3
      seed: 0
      workers: 2
      overwrite: false
      spectra: true
      progress: true
  prepare_path: /work/wt-synthetic-default/data/synthetic.h5
  prepare_hint: run `python data_prep/synthetic.py --out /work/wt-synthetic-default/data/synthetic.h5`
  k: 30
  seed: 42
model:
  encoder:
    _target_: spec2shape.models.components.MeshEncoder
    n_vertices: 386
    dim: 3
    latent_dim: 30
    hidden:
    - 300
    - 200
  decoder:
    _target_: spec2shape.models.components.MeshDecoder
    n_vertices: 386
    dim: 3
    latent_dim: 30
    hidden:
    - 200
  pi:
    _target_: spec2shape.models.components.SpectralMLP
    in_features: 30
    out_features: 30
    hidden:
    - 80
    - 160
    - 320
    - 640
    - 320
    - 160
    - 80
    input_norm: true
    bn_momentum: 0.1
    bn_eps: 1.0e-05
  rho:
    _target_: spec2shape.models.components.SpectralMLP
    in_features: 30
    out_features: 30
    hidden:
    - 80
    - 160
    - 320
    - 640
    - 320
    - 160
    - 80
    input_norm: true
    bn_momentum: 0.1
    bn_eps: 1.0e-05
  _target_: spec2shape.models.spectral_ae.SpectralAutoencoder
  _recursive_: false
  k: 30
  latent_dim: 30
  n_vertices: 386
  dim: 3
  alpha: 0.0001
  use_rho: true
  weight_l2: 0.0
  recon: mse
  loss_reduction: authors
  objective_unit: m
  chamfer_squared: false
  standardize_spectrum: true
  grad_norm_every: 50
  detach_latent: false
  shape_normalization: vertex
  optimizer:
    _target_: torch.optim.Adam
    _partial_: true
    lr: 0.0001
    fused: true
  scheduler: null
callbacks:
  model_checkpoint:
    _target_: pytorch_lightning.callbacks.ModelCheckpoint
    dirpath: /work/wt-synthetic-default/outputs/train/runs/2026-12-22_07-30-18-665469/checkpoints
    filename: epoch_{epoch:04d}
    monitor: val/sfs_error
    mode: min
    save_top_k: 1
    save_last: false
    auto_insert_metric_name: false
  last_checkpoint:
    _target_: pytorch_lightning.callbacks.ModelCheckpoint
    dirpath: /work/wt-synthetic-default/outputs/train/runs/2026-12-22_07-30-18-665469/checkpoints
    filename: last
    monitor: null
    save_top_k: 1
    every_n_epochs: 1
    enable_version_counter: false
  lr_monitor:
    _target_: pytorch_lightning.callbacks.LearningRateMonitor
    logging_interval: epoch
  mesh_logger:
    _target_: spec2shape.models.mesh_logger.MeshLogger
    every_n_epochs: 10
    n_shapes: 3
  epoch_log:
    _target_: spec2shape.evaluation.callbacks.EpochLog
    every_n_epochs: 1
logger:
  tensorboard:
    _target_: pytorch_lightning.loggers.TensorBoardLogger
    save_dir: /work/wt-synthetic-default/outputs/train/runs/2026-12-22_07-30-18-665469/tensorboard
    name: null
    version: ''
    log_graph: false
    default_hp_metric: false
trainer:
  _target_: pytorch_lightning.Trainer
  default_root_dir: /work/wt-synthetic-default/outputs/train/runs/2026-12-22_07-30-18-665469
  min_epochs: 1
  max_epochs: 100
  accelerator: cpu
  devices: 1
  check_val_every_n_epoch: 1
  log_every_n_steps: 10
  deterministic: false
  enable_progress_bar: true
  enable_model_summary: true
paths:
  root_dir: /work/wt-synthetic-default
  data_dir: /work/wt-synthetic-default/data
  log_dir: /work/wt-synthetic-default/outputs
  output_dir: /work/wt-synthetic-default/outputs/train/runs/2026-12-22_07-30-18-665469
task_name: train
seed: 42
train: true
test: true
test_ckpt: last
ckpt_path: null
num_threads: 1
optimized_metric: null
