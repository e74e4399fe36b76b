# SMAL animals: 4,430 shapes (5 families x 886), family-Gaussian betas, random poses, 3,889
# vertices, shared faces. docs/datasets.md#smal
# Needs smal_CVPR2017.pkl + smal_CVPR2017_data.pkl (https://smal.is.tue.mpg.de, registration
# required; chumpy not needed); prepared once with data_prep/smal.py (command below).
_target_: spec2shape.data.datamodules.SpectralDataModule
path: ${paths.data_dir}/smal.h5
mode: mesh            # mesh | points (points: the stored 20% vertex subset)
batch_size: 16
num_workers: 0
n_points: null
resample_points: false
boundary: neumann    # spectra of the file must match (evals attribute "boundary")
prepare: null
prepare_hint: "prepare it with `python data_prep/smal.py --model <SMAL>/smal_CVPR2017.pkl --data <SMAL>/smal_CVPR2017_data.pkl --out ${paths.data_dir}/smal.h5 --workers 2`"
