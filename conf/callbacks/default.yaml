defaults:
  - model_checkpoint
  - lr_monitor
  - mesh_logger
  - epoch_log
  - headline
  - _self_
