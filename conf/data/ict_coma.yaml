# ICT-FaceKit faces in COMA's protocol (the ict_coma benchmark, docs/results/ict_coma/):
# 11 training identities + 1 validation + 1 unseen test identity, each performing the same 12
# expressions as 14-frame onset-to-extreme sequences (1,848 training shapes; val / test
# sub-sampled to 100 frames); the full face region on a 2,034-vertex template (COMA: 3,931);
# test shapes also re-meshed at 1000 / 500 / 200 vertices. docs/datasets.md#ict_face
_target_: spec2shape.data.datamodules.SpectralDataModule
path: ${paths.data_dir}/ict_coma.h5
mode: mesh            # mesh | points (points: the stored 20% vertex subset)
batch_size: 16
num_workers: 0
n_points: null
resample_points: false
prepare: null
fold: null           # leave-one-subject-out fold of a fold file (data=ict_coma_folds); null: the split field
prepare_hint: "prepare it with `python data_prep/ict_facekit.py --raw-dir <ICT-FaceKit>/FaceXModel --out ${.path} --protocol sequences --region full --template-vertices 2000 --K 60 --workers 1` (git clone https://github.com/USC-ICT/ICT-FaceKit first)"
