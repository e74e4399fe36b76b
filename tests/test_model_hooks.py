"""The optional encoder/decoder hooks are declared protocols (spec2shape.models.hooks)."""

import torch

from helpers.models import tiny_model
from spec2shape.models.components import LinearDecoder, LinearEncoder, MeshDecoder, MeshEncoder
from spec2shape.models.components.smal import SMALDecoder, SMALEncoder
from spec2shape.models.hooks import (
    DecoderAttached,
    FittedToData,
    InverseOfLinear,
    LatentSizedByData,
    StoredCodes,
)


def test_parametric_parts_implement_their_hooks_and_networks_none():
    sizes = {"n_vertices": 5, "dim": 3, "latent_dim": 2}
    linear_dec, linear_enc = LinearDecoder(**sizes), LinearEncoder(**sizes)
    smal_dec, smal_enc = SMALDecoder(**sizes), SMALEncoder(**sizes)
    mlp_dec, mlp_enc = MeshDecoder(**sizes), MeshEncoder(**sizes)
    assert isinstance(linear_dec, FittedToData) and isinstance(smal_dec, FittedToData)
    assert issubclass(LinearDecoder, LatentSizedByData) and issubclass(
        SMALDecoder, LatentSizedByData
    )
    assert isinstance(linear_enc, InverseOfLinear) and not isinstance(linear_enc, StoredCodes)
    assert isinstance(smal_enc, StoredCodes) and isinstance(smal_enc, DecoderAttached)
    for plain in (mlp_dec, mlp_enc):
        assert not any(
            isinstance(plain, p)
            for p in (FittedToData, DecoderAttached, InverseOfLinear, StoredCodes)
        )
    assert not issubclass(MeshDecoder, LatentSizedByData)


class AskingEncoder(MeshEncoder):
    """An MLP encoder that asks for the decoder (as the SMAL encoder does)."""

    seen: list = []

    def attach_decoder(self, decoder):
        AskingEncoder.seen.append(decoder)


def test_model_attaches_its_decoder_to_an_encoder_that_asks():
    model = tiny_model()
    assert not isinstance(model.encoder, DecoderAttached)
    enc = {"_target_": f"{__name__}.AskingEncoder", "n_vertices": 40, "dim": 3, "latent_dim": 5}
    built = tiny_model(encoder=enc)
    assert isinstance(built.encoder, DecoderAttached)
    assert AskingEncoder.seen == [built.decoder]
    assert built.decode(torch.zeros(1, 5)).shape == (1, 40, 3)
