# Shape from spectrum / super-resolution: D(π(λ)) in the training connectivity.
# python src/apply.py app=shape_from_spectrum pretrained=ict_face app.input=examples/ict_face_test0.evals.txt
#   (or ckpt_path=<run>/checkpoints/last.ckpt app.input=<your mesh or eigenvalue file>)
name: shape_from_spectrum
input: test:0      # mesh (any connectivity) | eigenvalues .npy/.txt | test:<i>
decimate: null     # decimate the input mesh to this many vertices first (super-resolution demo)
truth: null        # optional ground-truth mesh in the training connectivity (test:<i> has one)
