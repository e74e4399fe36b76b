# Procedural articulated tubes: the embedded default (no download). docs/datasets.md#synthetic
# The file is generated on first use (prepare_data calls `prepare`, ~3 min on 2 cores) and
# cached under paths.data_dir; same as `python data_prep/synthetic.py --out <path>`.
_target_: spec2shape.data.datamodules.SpectralDataModule
path: ${paths.data_dir}/synthetic.h5
k: 30                 # first k of the stored K=60; train.yaml sets data.k: ${model.k}
mode: mesh            # mesh | points (points: the stored 20% vertex subset)
batch_size: 16
num_workers: 0
n_points: null
resample_points: false
seed: 0
prepare:
  _target_: spec2shape.sources.synthetic.prepare_synthetic
  _partial_: true
  n_shapes: 2000
  poses_per_style: 5
  variant: closed     # closed (watertight, capped) | open (two boundary loops)
  K: 60
  order: 3
  seed: 0
  workers: 2
prepare_hint: "run `python data_prep/synthetic.py --out ${paths.data_dir}/synthetic.h5`"
