# The COMA-like ICT benchmark (data=ict_coma) over many unseen identities: leave-one-subject-out
# folds stored in one file (folds/split, folds/test_identity, folds/val_identity). Fold i tests
# on identity 12 − i and validates on the next fold subject (identity 11 − i; fold 5: 12); the
# other 11 identities train with all 168 frames. Fold 0 = data=ict_coma's split, same shapes.
#   python src/train.py experiment=ict_coma_mesh data=ict_coma_folds data.fold=3
defaults:
  - ict_coma
  - _self_

path: ${paths.data_dir}/ict_coma_folds.h5
fold: 0
prepare_hint: "prepare it with `python data_prep/ict_facekit.py --raw-dir <ICT-FaceKit>/FaceXModel --out ${.path} --protocol sequences --region full --template-vertices 2000 --K 60 --folds 6 --workers 1` (git clone https://github.com/USC-ICT/ICT-FaceKit first)"
