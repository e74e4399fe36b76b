# Shape exploration: bilinear grids of π(λ_i) (latent) and of λ_i (eigenvalues), a linear path.
# python src/apply.py app=exploration ckpt_path=... 'app.inputs=[a.obj,b.obj,c.obj,d.obj]'
name: exploration
inputs: [test:0, test:1, test:2, test:3]   # corners: top-left, top-right, bottom-left, bottom-right
decimate: null        # e.g. [300, 250, 200, 350]: different connectivity per corner
n: 5                  # grid points per side
spaces: [latent, spectrum]
path_steps: 7         # linear path between the first two inputs
