# COMA faces (noeye, 3,931 vertices; every 10th frame; one unseen test subject; variants
# res1000/res500/res200 of the first 100 test shapes). docs/datasets.md#coma
# Needs the raw registrations (https://coma.is.tue.mpg.de, registration required) or the
# authors' coma_FEM.mat release; prepared once with data_prep/coma.py (commands below).
_target_: spec2shape.data.datamodules.SpectralDataModule
path: ${paths.data_dir}/coma.h5
mode: mesh            # mesh | points (points: the stored 20% vertex subset / PI_coma.mat)
batch_size: 16
num_workers: 0
n_points: null
resample_points: false
boundary: neumann    # spectra of the file must match (evals attribute "boundary")
prepare: null
prepare_hint: "prepare it with `python data_prep/coma.py raw <COMA>/ --out ${paths.data_dir}/coma.h5 --workers 2` (raw layout <COMA>/<subject>/<expression>/<expression>.<frame>.ply) or `python data_prep/coma.py mat <data_dir_with_coma_FEM.mat> --faces-from <any COMA .ply> --out ${paths.data_dir}/coma.h5`"
