# Explorer: python src/explore.py [ckpt_path=<run>/checkpoints/<name>.ckpt] [explore.port=8080]
# The model comes from the checkpoint, the dataset from the training run's .hydra/config.yaml;
# data.<key>=... overrides it (e.g. data.path=<file>.h5). Saved shapes go to the run directory.
# Without ckpt_path: the shipped model `pretrained` (spec2shape.runs.pretrained: ict_face |
# synthetic; null = ict_face), with its example shapes; no dataset or training needed. Giving
# both ckpt_path and pretrained is refused (spec2shape.runs.run.open_run).
defaults:
  - paths: default
  - hydra: default
  - _self_

task_name: explore
ckpt_path: null
pretrained: null  # = ict_face (spec2shape.runs.pretrained.DEFAULT) without ckpt_path
# Overrides of the run's data config; null = the run's own value. data.path=<file>.h5 works
# as written; other keys need a leading + (+data.batch_size=4).
data:
  path: null

explore:
  host: 127.0.0.1          # this machine only; 0.0.0.0 serves the local network
  port: 8080               # viser moves to the next free port if taken (the log says which)
  split: test              # the selectable input shapes
  max_shapes: 100
  order: sort              # edits that break λ's ordering: sort | keep | error
  gain_range: [0.5, 1.5]   # every gain slider
  color_scale: null        # top of the colour map / input bbox diagonal; null: fitted to the
                           # first decoded shape of each input (its largest displacement)
  up: "+y"                 # the shapes' up axis: +y | +z
  environment_map: true    # image-based lighting; false is lighter for software WebGL
  out: ${paths.output_dir}/saved   # where the Save button writes (PLY + μ .npy)
  save_dir: null  # the old spelling of out: setting it is refused with the new one
  # Extra buttons in the page's Actions folder: name -> Hydra object of a callable
  # fn(session) (ExplorerSession: edit session.edit, add/select inputs with add_shape).
  # Style transfer (Eq. 8): pose = the current input, style = Interpolation's "to shape".
  # "make it exact" (mesh models): the current edit refined with the exact FEM spectrum in
  # the loop (ExplorerSession.make_exact -> apps.editing.refine_edit keywords).
  exact:                   # the app=editing refinement defaults (conf/app/editing.yaml)
    fem_order: 2           # Lagrange degree in the loop (the check uses the dataset's own)
    latent_steps: 20
    vertex_steps: 100
    vertex_lr: 0.01
    smoothness: 0.0
    diffusion: 10.0
    flip_barrier: 1.0
  actions:
    style transfer:
      _target_: spec2shape.explorer.actions.style_transfer
      _partial_: true
      w: 1.0
      steps: 300
      lr: 0.01

hydra:
  job:
    name: explore   # the log file explore.log
