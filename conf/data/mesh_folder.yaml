# Any folder of meshes in vertex correspondence (FAUST/DFAUST registrations, your own data).
# One file per folder: python src/train.py data=mesh_folder data.path=<data_dir>/faust.h5
# docs/datasets.md#mesh_folder
_target_: spec2shape.data.datamodules.SpectralDataModule
path: ${paths.data_dir}/mesh_folder.h5
mode: mesh            # mesh | points (points drawn from the vertices: set n_points)
batch_size: 16
num_workers: 0
n_points: null
resample_points: false
boundary: neumann    # spectra of the file must match (evals attribute "boundary")
prepare: null
prepare_hint: "prepare it with `python data_prep/mesh_folder.py <folder> --pattern '*.ply' --out ${paths.data_dir}/mesh_folder.h5 [--label subject='REGEX'] --workers 2`"
