# Shape from spectrum / super-resolution: D(π(λ)) in the training connectivity.
# python src/apply.py app=shape_from_spectrum ckpt_path=... app.input=low_res.obj
name: shape_from_spectrum
input: test:0      # mesh (any connectivity) | eigenvalues .npy/.txt | test:<i>
decimate: null     # decimate the input mesh to this many vertices first (super-resolution demo)
truth: null        # optional ground-truth mesh in the training connectivity (test:<i> has one)
