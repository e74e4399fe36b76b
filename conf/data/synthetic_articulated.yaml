# Procedural articulated tubes: the embedded default until issue 34, kept for what needs pose
# (style transfer: apps/ground_truth.py reads factors/style_* and factors/pose_*). Every
# style in 5 poses, bent at two joints (near-isometric: the spectrum barely sees the pose,
# so shape from spectrum is ill-posed vertex-wise here: docs/datasets.md#synthetic).
# Same file as `python data_prep/synthetic.py --articulated --out <path>`. 2,000 shapes of
# 386 vertices, K = 60 cubic-FEM spectra: ~0.16-0.26 CPU-s per shape, ~3-5 min on 2 idle cores.
_target_: spec2shape.data.datamodules.SpectralDataModule
path: ${paths.data_dir}/synthetic_articulated.h5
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
  n_rings: 24
  n_around: 16
  variant: closed     # closed (watertight, capped) | open (two boundary loops)
  length_range: [3.5, 5.5]
  radius_range: [0.25, 0.4]
  ellipticity_range: [0.8, 1.25]
  profile_amplitude: 0.15
  bump_amplitude_range: [0.0, 0.0]   # no bump (centre and width fixed, unused)
  bump_position_range: [0.5, 0.5]
  bump_width_range: [0.1, 0.1]
  max_bend: 1.0471975511965976       # 60°
  options:            # what every prepare_* shares (spec2shape.sources.common.PrepOptions)
    _target_: spec2shape.sources.common.PrepOptions
    K: 60
    order: 3
    seed: 0
    workers: 2
    overwrite: false  # true: regenerate the file on every run
    spectra: true
    progress: true
prepare_path: ${paths.data_dir}/synthetic_articulated.h5
prepare_hint: "run `python data_prep/synthetic.py --articulated --out ${.path}`"
