"""Linear blend skinning of SMPL-layout models (SMAL), in torch: differentiable and batched.

The one implementation of the skinning maths: the numpy ``spec2shape.geometry.smal.lbs``
(dataset generation) and the SMAL latent decoder (``models.components.smal``) both call
:func:`blend_skinning`. For shape coefficients β (b,) and joint rotations r (J, 3):

1. shape: ``v_s = v_template + shapedirs[..., :b] · β``;
2. joints: ``J = J_regressor · v_s``;
3. pose correctives: ``v_p = v_s + posedirs · vec(R_j − I, j ≥ 1)`` (if the model has them);
4. chain: ``G_root = [R_root | J_root]``, ``G_j = G_parent · [R_j | J_j − J_parent]``;
5. skinning: ``v = Σ_j w_j G_j [I | −J_j] [v_p; 1]`` (each joint moves the rest-pose
   vertices relative to its rest position).

``R_j`` is Rodrigues' formula of the axis-angle vector ``r_j`` (:func:`rodrigues`). The 4×4
transforms are kept as rotation ``G_R`` and translation ``G_t`` parts and the chain is built
without in-place writes, so the function works under autograd and ``torch.func`` transforms
(``jacfwd`` in the fitting encoder). Rodrigues' coefficients are evaluated from θ² (not θ),
with their Taylor series below a small angle: finite values *and* gradients at r = 0.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from spec2shape.errors import InputError

__all__ = ["rodrigues", "blend_skinning", "topological_order"]

# Below this rotation angle (radians) Rodrigues' coefficients use their Taylor series.
SMALL_ANGLE = 1e-6


def rodrigues(rotvec: torch.Tensor) -> torch.Tensor:
    """Rotation matrices of axis-angle vectors.

    ``R = I + (sin θ / θ) [r]× + ((1 − cos θ) / θ²) [r]×²`` with ``θ = |r|`` and ``[r]×`` the
    cross-product matrix; near θ = 0 the coefficients are ``1 − θ²/6`` and ``1/2 − θ²/24``.

    Parameters
    ----------
    rotvec : Tensor, shape (..., 3)
        Axis × angle (radians).

    Returns
    -------
    Tensor, shape (..., 3, 3), the dtype of ``rotvec``
    """
    theta2 = (rotvec * rotvec).sum(-1)[..., None, None]
    small = theta2 < SMALL_ANGLE**2
    # The masked θ² keeps sqrt, sin/θ and their gradients finite on the Taylor branch.
    t2 = torch.where(small, torch.ones_like(theta2), theta2)
    t = t2.sqrt()
    a = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(t) / t)
    b = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(t)) / t2)
    x, y, z = rotvec.unbind(-1)
    zero = torch.zeros_like(x)
    K = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1)
    K = K.reshape(rotvec.shape[:-1] + (3, 3))
    eye = torch.eye(3, dtype=rotvec.dtype, device=rotvec.device)
    return eye + a * K + b * (K @ K)


def topological_order(parents: Sequence[int]) -> list[int]:
    """Joints ordered so that every parent precedes its children (root: parent −1)."""
    children: dict[int, list[int]] = {}
    for j, p in enumerate(parents):
        children.setdefault(int(p), []).append(j)
    order, stack = [], list(children.get(-1, []))
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(children.get(j, []))
    return order


def blend_skinning(
    v_template: torch.Tensor,
    shapedirs: torch.Tensor,
    posedirs: torch.Tensor | None,
    J_regressor: torch.Tensor,
    weights: torch.Tensor,
    parents: Sequence[int],
    betas: torch.Tensor,
    pose: torch.Tensor,
) -> torch.Tensor:
    """Posed vertices of a batch of shape and pose parameters (module docstring).

    Parameters
    ----------
    v_template : Tensor, shape (n, 3)
    shapedirs : Tensor, shape (n, 3, n_betas)
    posedirs : Tensor, shape (n, 3, 9 (J − 1)), or None (no pose correctives)
    J_regressor : Tensor, shape (J, n)
    weights : Tensor, shape (n, J)
        Skinning weights (rows sum to 1 for a rigid-motion-preserving model).
    parents : sequence of int, length J
        Parent of every joint, −1 for the root.
    betas : Tensor, shape (B, b), b <= n_betas
    pose : Tensor, shape (B, J, 3)
        Axis-angle rotation of every joint relative to its parent (radians).

    Returns
    -------
    Tensor, shape (B, n, 3)
        In the model's length unit (SMAL: metres).
    """
    n_joints = len(parents)
    B, b = betas.shape
    if b > shapedirs.shape[2]:
        raise InputError(f"lbs: {b} betas for a model with {shapedirs.shape[2]} shape directions")
    if pose.shape != (B, n_joints, 3):
        raise InputError(
            f"lbs: pose must have shape ({B}, {n_joints}, 3), found {tuple(pose.shape)}"
        )
    v_shaped = v_template + torch.einsum("ncb,kb->knc", shapedirs[:, :, :b], betas)
    joints = torch.einsum("jn,knc->kjc", J_regressor, v_shaped)
    R = rodrigues(pose)
    v_posed = v_shaped
    if posedirs is not None:
        eye = torch.eye(3, dtype=R.dtype, device=R.device)
        feature = (R[:, 1:] - eye).reshape(B, -1)
        v_posed = v_shaped + torch.einsum("ncp,kp->knc", posedirs, feature)
    # Global transforms along the chain: G_R[j] = G_R[p] R_j, G_t[j] = G_R[p] (J_j − J_p) + G_t[p].
    G_R: list[torch.Tensor | None] = [None] * n_joints
    G_t: list[torch.Tensor | None] = [None] * n_joints
    for j in topological_order(parents):
        p = int(parents[j])
        if p < 0:
            G_R[j], G_t[j] = R[:, j], joints[:, j]
        else:
            offset = (joints[:, j] - joints[:, p])[..., None]
            G_R[j] = G_R[p] @ R[:, j]
            G_t[j] = (G_R[p] @ offset)[..., 0] + G_t[p]
    rot = torch.stack(G_R, dim=1)  # (B, J, 3, 3)
    # Remove the rest pose: A_j = G_j [I | −J_j], translation G_t[j] − G_R[j] J_j.
    trans = torch.stack(G_t, dim=1) - (rot @ joints[..., None])[..., 0]
    T_rot = torch.einsum("nj,kjab->knab", weights, rot)
    T_trans = torch.einsum("nj,kja->kna", weights, trans)
    return (T_rot @ v_posed[..., None])[..., 0] + T_trans
