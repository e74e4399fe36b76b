"""The datamodule batch contract (spec2shape.data.batch) and its consumers."""

import pytest
import torch

from helpers.models import scaled_family, tiny_model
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


def test_consumers_refuse_a_batch_without_shapes_with_the_contracts_error():
    """The model's training and validation steps read batches through batch_shapes."""

    model = tiny_model()
    good = scaled_family(n_shapes=4)
    assert torch.isfinite(model.training_step(good, 0))  # the contract's "vertices" batch
    bad = {"evals": good["evals"], "index": good["index"]}
    with pytest.raises(InputError, match="exactly one of 'vertices'"):
        model.training_step(bad, 0)
    both = {**good, "points": good["vertices"]}
    with pytest.raises(InputError, match="got keys \\['evals', 'index', 'points', 'vertices'\\]"):
        model.validation_step(both, 0)
