"""Adam with Keras' ε placement (the authors' optimiser, ``model=*_authors``).

Keras' Adam (``tf.keras.optimizers.Adam``, default ε = 1e-7) adds its ε to √v, the *biased*
second-moment estimate ("epsilon hat" of Kingma & Ba, the formula before their Sec. 2.1):

    θ ← θ − lr · √(1 − β₂ᵗ) / (1 − β₁ᵗ) · m / (√v + ε̂)

torch's Adam adds ε to the bias-corrected √(v / (1 − β₂ᵗ)). The two are the same update with
torch's ε = ε̂ / √(1 − β₂ᵗ): 31.6 ε̂ at step 1, → ε̂ as t grows. :class:`KerasAdam` is
torch's Adam (any of its options, ``fused`` included) with that ε set before every step.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import torch

__all__ = ["KerasAdam"]


class KerasAdam(torch.optim.Adam):
    """torch Adam whose ε is Keras' ε̂ (module docstring).

    Parameters
    ----------
    params : iterable
        Parameters or parameter groups, as ``torch.optim.Adam``.
    lr : float
        Learning rate (Keras' default 1e-3; the authors' 1e-4).
    eps : float
        Keras' ε̂ (default 1e-7, Keras' default).
    **kwargs
        Any other ``torch.optim.Adam`` option (``betas``, ``fused``, ...); ``amsgrad`` is
        refused (Keras' AMSGrad is another formula).
    """

    def __init__(self, params: Iterable, lr: float = 1e-3, eps: float = 1e-7, **kwargs):
        if kwargs.get("amsgrad"):
            raise ValueError("KerasAdam does not implement amsgrad.")
        if not eps >= 0:
            raise ValueError(f"invalid eps: {eps}")
        super().__init__(params, lr=lr, eps=eps, **kwargs)
        for group in self.param_groups:
            group.setdefault("eps_hat", float(eps))
        self.defaults["eps_hat"] = float(eps)

    def _next_step(self, group: dict) -> int:
        for p in group["params"]:
            state = self.state.get(p)
            if state and "step" in state:
                return int(state["step"]) + 1
        return 1

    @torch.no_grad()
    def step(self, closure=None):
        for group in self.param_groups:
            t = self._next_step(group)
            beta2 = group["betas"][1]
            group["eps"] = group["eps_hat"] / math.sqrt(1.0 - beta2**t)
        return super().step(closure)
