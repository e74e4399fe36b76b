# ShapeNet watertight (Huang et al. 2018): airplane, watercraft, display, chair; <= 10K
# vertices, own connectivity per shape (ragged), 500 surface points each; training spectral
# outliers in split "excluded". Points mode only. docs/datasets.md#shapenet_wt
# Needs the watertight meshes as <root>/<synset>/<model>.obj; prepared once with
# data_prep/shapenet_wt.py (command below).
_target_: spec2shape.data.datamodules.SpectralDataModule
path: ${paths.data_dir}/shapenet_wt.h5
mode: points          # ragged storage: mesh mode is not possible
batch_size: 16
num_workers: 0
n_points: null        # all 500 stored surface points
resample_points: false
boundary: neumann    # spectra of the file must match (evals attribute "boundary")
prepare: null
prepare_hint: "prepare it with `python data_prep/shapenet_wt.py <ShapeNet-watertight root> --out ${paths.data_dir}/shapenet_wt.h5 --workers 2` (layout <root>/<synset>/<model>.obj)"
