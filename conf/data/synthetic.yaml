# Procedural articulated tubes: the embedded default (no download). docs/datasets.md#synthetic
# The file is generated on first use (prepare_data calls `prepare`) and cached under
# paths.data_dir; same as `python data_prep/synthetic.py --out <path>`. Its cost is the 2,000
# cubic-FEM spectra (K=60): ~0.26 CPU-s per shape, so ~4-5 min with 2 workers on 2 idle
# cores, and proportionally longer on a shared machine (925 s seen on a loaded 2-core one;
# 2.8 s per shape at load 16). See docs/benchmarks.md "Synthetic default". An interrupted
# preparation is resumed by the next `python src/train.py`.
_target_: spec2shape.data.datamodules.SpectralDataModule
path: ${paths.data_dir}/synthetic.h5
mode: mesh            # mesh | points (points: the stored 20% vertex subset)
batch_size: 16
num_workers: 0
n_points: null
resample_points: false
boundary: neumann    # spectra of the file must match (evals attribute "boundary")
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
