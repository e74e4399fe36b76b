"""COMA faces (Ranjan et al. 2018): :mod:`.raw` prepares the raw PLY registrations with the
paper's protocol (noeye, every 10th frame, a held-out subject); :mod:`.mat` imports the
authors' preprocessed MATLAB release with their row conventions. Both write the same
dataset format; their public names are re-exported here.
"""

from spec2shape.sources.coma.mat import (
    AUTHORS_PROTOCOL,
    authors_split,
    import_coma_mat,
    load_coma_fem_mat,
    load_point_index_mat,
    load_remeshed_mat,
    read_mat_names,
    read_mat_variables,
)
from spec2shape.sources.coma.raw import (
    FLAME_N_VERTICES,
    FLAME_NOEYE_N_VERTICES,
    ComaFrame,
    coma_split,
    load_index_file,
    noeye_vertices,
    prepare_coma,
    restrict_faces,
    scan_coma,
    subsample_sequences,
)

__all__ = [
    "FLAME_N_VERTICES",
    "FLAME_NOEYE_N_VERTICES",
    "AUTHORS_PROTOCOL",
    "ComaFrame",
    "scan_coma",
    "subsample_sequences",
    "load_index_file",
    "noeye_vertices",
    "restrict_faces",
    "coma_split",
    "read_mat_variables",
    "read_mat_names",
    "load_coma_fem_mat",
    "load_remeshed_mat",
    "load_point_index_mat",
    "authors_split",
    "prepare_coma",
    "import_coma_mat",
]
