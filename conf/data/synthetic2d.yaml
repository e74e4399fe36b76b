# Star-shaped planar domains with smooth random boundaries (embedded, no download); vertices
# are the n_boundary contour points (d = 2, no faces); evals are the Neumann eigenvalues of
# the enclosed domain. docs/datasets.md#synthetic2d
_target_: spec2shape.data.datamodules.SpectralDataModule
path: ${paths.data_dir}/synthetic2d.h5
mode: mesh
batch_size: 16
num_workers: 0
n_points: null
resample_points: false
boundary: neumann    # spectra of the file must match (evals attribute "boundary")
prepare:
  _target_: spec2shape.sources.synthetic.prepare_synthetic2d
  _partial_: true
  n_shapes: 2000
  n_boundary: 128
  n_harmonics: 6
  options:            # what every prepare_* shares (spec2shape.sources.common.PrepOptions)
    _target_: spec2shape.sources.common.PrepOptions
    K: 60
    order: 3
    seed: 0
    workers: 2
    overwrite: false  # true: regenerate the file on every run
    spectra: true
    progress: true
# Generated automatically only at its own default path: a missing other data.path (a typo)
# is an error with the command below, not 2,000 new shapes there. To generate it elsewhere on
# purpose, name that path twice: data.path=<file> data.prepare_path=<file>.
prepare_path: ${paths.data_dir}/synthetic2d.h5
prepare_hint: "run `python data_prep/synthetic.py --dim 2 --out ${.path}`"
