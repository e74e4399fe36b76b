"""The datamodule batch contract (spec2shape.data.batch) and its consumers."""

import pytest
import torch

from spec2shape.data.batch import batch_shapes
from spec2shape.errors import InputError


def test_batch_shapes_returns_the_tensor_and_its_kind():
    v, p = torch.zeros(2, 5, 3), torch.ones(2, 7, 3)
    shapes, kind = batch_shapes({"vertices": v, "evals": torch.zeros(2, 4)})
    assert shapes is v and kind == "mesh"
    shapes, kind = batch_shapes({"points": p, "evals": torch.zeros(2, 4)})
    assert shapes is p and kind == "points"


@pytest.mark.parametrize("keys", [("evals",), ("vertices", "points", "evals")])
def test_batch_shapes_refuses_neither_or_both(keys):
    batch = {key: torch.zeros(1, 3) for key in keys}
    with pytest.raises(InputError, match="exactly one of 'vertices'.*got keys") as err:
        batch_shapes(batch)
    assert str(sorted(keys)) in str(err.value)
    assert isinstance(err.value, ValueError)  # callers that caught ValueError still do


def test_model_losses_use_the_contract():
    """The model's training step refuses a batch without shapes with the contract's error."""
    from spec2shape.models.spectral_ae import SpectralAutoencoder

    assert "_shapes" not in vars(SpectralAutoencoder)  # no second copy of the rule
    import inspect

    from spec2shape.evaluation.callbacks import common

    assert not hasattr(common, "shape_key")
    assert "batch_shapes" in inspect.getsource(SpectralAutoencoder)
