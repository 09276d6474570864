"""Reusable neural building blocks: encoder heads, decoders and the Mixture Density Network tail."""

from skillweave.networks.decoders import BroadcastDecoder, ConvDecoder, MLPDecoder, make_decoder
from skillweave.networks.encoders import (
    ENCODER_KINDS,
    MLPEncoder,
    ResNetEncoder,
    SmallConvEncoder,
    make_encoder,
)
from skillweave.networks.mdn import (
    MDNHead,
    MixtureParams,
    mdn_log_prob,
    mdn_mean,
    mdn_mode_mean,
    mdn_nll,
    mdn_sample,
)

__all__ = [
    "ENCODER_KINDS",
    "BroadcastDecoder",
    "ConvDecoder",
    "MDNHead",
    "MLPDecoder",
    "MLPEncoder",
    "MixtureParams",
    "ResNetEncoder",
    "SmallConvEncoder",
    "make_decoder",
    "make_encoder",
    "mdn_log_prob",
    "mdn_mean",
    "mdn_mode_mean",
    "mdn_nll",
    "mdn_sample",
]
