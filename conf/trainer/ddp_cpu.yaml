# Data parallel over CPU processes (gloo): python src/train.py trainer=ddp_cpu trainer.devices=2
# For tests and CPU-only nodes. SyncBatchNorm is GPU-only in torch, so batch-norm statistics
# stay per process here (each process normalises its own batch, as with one device).
defaults:
  - ddp
accelerator: cpu
devices: 2
sync_batchnorm: false
