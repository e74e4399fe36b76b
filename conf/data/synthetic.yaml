# Procedural straight tubes: the embedded default (no download). docs/datasets.md#synthetic
# Every factor is intrinsic (length, radius, elliptic section, radius profile, a bump), so the
# spectrum determines the shape; the family leaves out the isometric twins (section e vs 1/e,
# mirror image u -> L - u) that would make shape from spectrum ill-posed vertex-wise. Bent
# tubes (pose, for style transfer): data=synthetic_articulated.
# The file is generated on first use (prepare_data calls `prepare`) and cached under
# paths.data_dir; same as `python data_prep/synthetic.py --out <path>`. Its cost is the 1,500
# cubic-FEM spectra (K=30, 386 vertices): ~0.1 CPU-s per shape, 59 s with 2 workers on 2 idle
# cores (the whole main job 3 min 21 s), proportionally longer on a shared machine. See
# docs/benchmarks.md "Synthetic default". An interrupted preparation is resumed by the next `python src/train.py`.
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
  n_shapes: 1500
  poses_per_style: 1
  n_rings: 32
  n_around: 12
  variant: closed     # closed (watertight, capped) | open (two boundary loops)
  length_range: [2.5, 7.0]
  radius_range: [0.2, 0.45]
  ellipticity_range: [1.0, 1.6]       # >= 1: e and 1/e are the same tube turned by 90°
  profile_amplitude: 0.15             # p_m ~ U(-a/m, a/m), cos(m π u / L), m = 1..3
  bump_amplitude_range: [0.3, 0.9]    # relative radius; always a bulge ...
  bump_position_range: [0.15, 0.4]    # ... in the first half: orients the tube (u vs L - u)
  bump_width_range: [0.04, 0.1]       # fractions of L
  max_bend: 0.0                       # no pose
  options:            # what every prepare_* shares (spec2shape.sources.common.PrepOptions)
    _target_: spec2shape.sources.common.PrepOptions
    K: 30             # = model.k; a larger model.k needs a file with more: options.K=60
    order: 3
    seed: 0
    workers: 2
    overwrite: false  # true: regenerate the file on every run
    spectra: true
    progress: true
# Generated automatically only at its own default path: a missing other data.path (a typo)
# is an error with the command below, not 1,500 new shapes there. To generate it elsewhere on
# purpose, name that path twice: data.path=<file> data.prepare_path=<file>.
prepare_path: ${paths.data_dir}/synthetic.h5
prepare_hint: "run `python data_prep/synthetic.py --out ${.path}`"
