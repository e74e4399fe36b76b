defaults:
  - model_checkpoint
  - lr_monitor
  - mesh_logger
  - epoch_log
  - _self_
