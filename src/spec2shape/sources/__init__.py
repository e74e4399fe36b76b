"""Raw data sources → spec2shape dataset files, one module per source.

``synthetic`` (procedural tubes and planar domains, the embedded default), ``ict_facekit``
(ICT Face Model Light), ``coma``, ``smal``, ``shapenet_wt`` and ``mesh_folder``. Each module
turns its raw data into arrays for :func:`spec2shape.data.store.write_dataset` and fills the
spectra with :func:`spec2shape.data.spectra.compute_spectra`; the command-line front ends
live in ``data_prep/``. ``common`` holds the build-or-resume step the modules share and
``cli`` the options and error handling the front ends share. Import the module you need (e.g.
``from spec2shape.sources.synthetic import prepare_synthetic``); nothing is imported here so
that loading one source never pulls in another's dependencies.
"""
