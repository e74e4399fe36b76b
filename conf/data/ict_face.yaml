# ICT-FaceKit faces (COMA stand-in; test identities unseen in training). docs/datasets.md#ict_face
# Needs the raw FaceXModel/ folder (https://github.com/USC-ICT/ICT-FaceKit, MIT license),
# prepared once with data_prep/ict_facekit.py (the command below).
_target_: spec2shape.data.datamodules.SpectralDataModule
path: ${paths.data_dir}/ict_face.h5
mode: mesh            # mesh | points (points: the stored 20% vertex subset)
batch_size: 16
num_workers: 0
n_points: null
resample_points: false
boundary: neumann    # spectra of the file must match (evals attribute "boundary")
prepare: null
prepare_hint: "prepare it with `python data_prep/ict_facekit.py --raw-dir <ICT-FaceKit>/FaceXModel --out ${paths.data_dir}/ict_face.h5 --workers 2` (git clone https://github.com/USC-ICT/ICT-FaceKit first)"
