data:
  _target_: spec2shape.data.datamodules.SpectralDataModule
  path: /work/data/ict_face_1k.h5
  k: 30
  mode: mesh
  batch_size: 16
  num_workers: 0
  n_points: null
  resample_points: false
  seed: 0
  prepare: null
  prepare_hint: prepare it with `python data_prep/ict_facekit.py --raw-dir <ICT-FaceKit>/FaceXModel
    --out /work/data/ict_face.h5 --workers 2` (git clone https://github.com/USC-ICT/ICT-FaceKit
    first)
model:
  encoder:
    _target_: spec2shape.models.components.MeshEncoder
    n_vertices: 1022
    dim: 3
    latent_dim: 30
    hidden:
    - 300
    - 200
  decoder:
    _target_: spec2shape.models.components.MeshDecoder
    n_vertices: 1022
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
  _target_: spec2shape.models.spectral_ae.SpectralAutoencoder
  _recursive_: false
  k: 30
  latent_dim: 30
  n_vertices: 1022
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
    dirpath: /work/wt-23b/outputs/pretrained/ict_face/checkpoints
    filename: epoch_{epoch:04d}
    monitor: val/sfs_error
    mode: min
    save_top_k: 1
    save_last: false
    auto_insert_metric_name: false
  last_checkpoint:
    _target_: pytorch_lightning.callbacks.ModelCheckpoint
    dirpath: /work/wt-23b/outputs/pretrained/ict_face/checkpoints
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
    save_dir: /work/wt-23b/outputs/pretrained/ict_face/tensorboard
    name: null
    version: ''
    log_graph: false
    default_hp_metric: false
trainer:
  _target_: pytorch_lightning.Trainer
  default_root_dir: /work/wt-23b/outputs/pretrained/ict_face
  min_epochs: 1
  max_epochs: 100
  accelerator: cpu
  devices: 1
  check_val_every_n_epoch: 1
  log_every_n_steps: 10
  deterministic: false
  enable_progress_bar: false
  enable_model_summary: true
paths:
  root_dir: /work/wt-23b
  data_dir: /work/data
  log_dir: /work/wt-23b/outputs
  output_dir: /work/wt-23b/outputs/pretrained/ict_face
task_name: ict_mesh
seed: 1234
train: true
test: true
test_ckpt: last
ckpt_path: null
num_threads: 1
