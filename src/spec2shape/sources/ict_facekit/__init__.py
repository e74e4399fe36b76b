"""ICT-FaceKit (ICT Face Model Light) → a COMA-like dataset of synthetic faces.

Raw data: the ``FaceXModel/`` folder of https://github.com/USC-ICT/ICT-FaceKit (MIT
license): ``generic_neutral_mesh.obj``, 100 identity shapes ``identity000..099.obj`` and the
expression blendshapes (ARKit names, listed in ``vertex_indices.json``), all on one topology
of 26,719 vertices, as plain ``*.obj`` (a clone of the repository) or ``*.obj.gz``.

Model. With ``x̄`` the neutral mesh, identity modes ``I_k = identity_k − x̄`` and expression
modes ``E_j = expression_j − x̄`` (upstream's convention: the identity files are the PCA
modes at +1 standard deviation, so weights ``~ N(0, 1)`` sample the identity distribution),
every shape is

    x = x̄ + s_id Σ_k α_k I_k + Σ_j β_j E_j,     α_k ~ N(0, 1),  β_j ∈ [0, 1] sparse,

restricted to a face region (README "Face Area Details": narrow face vertices [0:6705] /
polygons [0:6559], or full face [0:9408] / [0:9229]). The region is the leading run of
triangles inside the vertex range (the region's polygons come first; a plain vertex-range cut
would keep one outside triangle of the full region, 21,063).

COMA-like protocol. ``n_identities`` random identities; a fixed set of ``n_expression_types``
expression prototypes (type 0 is neutral; the others activate 1..``max_active`` random
blendshapes with weights in [0.5, 1]); each identity shows ``expressions_per_identity``
distinct prototypes at a random intensity in [0.3, 1]. Identities are split 80/10/10, so
test identities are never seen in training ("unseen subject").

``protocol="sequences"``: COMA's own protocol (:func:`sample_sequence_factors`, ``ict_coma``).

Resolution. ``template_vertices`` decimates the neutral region once (quadric decimation);
every mode is carried over by the fixed barycentric coordinates of the decimated vertices
on the full-resolution neutral, so all shapes stay in correspondence (as COMA's 3,931-vertex
"noeye" faces). Test shapes additionally get independently decimated copies at
``resolutions`` vertices (``variants/res1000`` etc., own connectivity and spectrum) and
non-uniformly resampled surface points (``points_nonuniform``).

Out-of-distribution test sets (off by default). ``ood_identities`` extra identities drawn
with a larger spread, ``N(0, ood_identity_scale²)``, showing the training expression
prototypes (split ``ood_identity``); ``ood_expression_identities`` extra identities drawn as
in training showing ``ood_expression_types`` *new* expression prototypes, each a blendshape
combination that no training prototype uses (split ``ood_expression``). Separate random
streams keep the in-distribution rows the same with and without them.

Generative model. The file stores the model itself on the template (``linear_model/``:
neutral and the identity and expression modes, :mod:`spec2shape.data.linear_model`), whose
coefficients are ``factors/identity_weights`` and ``factors/expression_weights``, so the
model's coefficient space can serve as a latent space (``model=ict_basis``).
"""

from spec2shape.sources.ict_facekit.dataset import (
    PROTOCOLS,
    ICTFaceConfig,
    prepare_ict_face,
    sample_face_factors,
    sample_ood_factors,
    sample_sequence_factors,
)
from spec2shape.sources.ict_facekit.model import REGIONS, FaceModel, find_obj, load_face_model

__all__ = [
    "PROTOCOLS",
    "REGIONS",
    "FaceModel",
    "ICTFaceConfig",
    "find_obj",
    "load_face_model",
    "sample_face_factors",
    "sample_ood_factors",
    "sample_sequence_factors",
    "prepare_ict_face",
]
