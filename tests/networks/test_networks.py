import numpy as np
import pytest
import torch

from skillweave.core.validation import InvalidInputError
from skillweave.networks import ConvDecoder, MDNHead, make_encoder, mdn_mean, mdn_nll, mdn_sample
from skillweave.networks.mdn import MixtureParams

torch.set_num_threads(1)


@pytest.mark.parametrize("kind", ["small", "resnet18", "resnet50"])
def test_image_encoders_map_to_features(kind):
    enc = make_encoder(kind, (3, 32, 32), 10, **({"width": 8} if kind != "small" else {}))
    out = enc(torch.rand(2, 3, 32, 32))
    assert out.shape == (2, 10) and enc.out_dim == 10
    out.sum().backward()  # trainable end to end
    assert all(p.grad is not None for p in enc.parameters() if p.requires_grad)


def test_small_head_follows_thesis_structure():
    enc = make_encoder("small", (3, 64, 64), 8)
    convs = [m for m in enc.modules() if isinstance(m, torch.nn.Conv2d)]
    assert len(convs) == 5 and all(c.kernel_size == (4, 4) for c in convs)
    assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in enc.modules()) == 5
    thesis = make_encoder("small", (3, 16, 16), 8, strided=False)
    assert all(c.stride == (1, 1) for c in thesis.modules() if isinstance(c, torch.nn.Conv2d))


def test_mlp_encoder_and_decoder_shapes():
    assert make_encoder("mlp", (7,), 5, hidden=(16,))(torch.zeros(3, 7)).shape == (3, 5)
    assert ConvDecoder(4, (3, 16, 16))(torch.zeros(2, 4)).shape == (2, 3, 16, 16)
    with pytest.raises(InvalidInputError, match="unknown encoder kind"):
        make_encoder("vgg", (3, 8, 8), 4)
    with pytest.raises(InvalidInputError, match="divisible by 8"):
        ConvDecoder(4, (3, 12, 12))


def test_mdn_nll_matches_gaussian_and_sampling_moments():
    mu, sd = 0.3, 0.2
    p = MixtureParams(torch.zeros(1, 1), torch.full((1, 1, 1), mu), torch.full((1, 1, 1), np.log(sd)))
    x = torch.tensor([[0.5]])
    expected = -torch.distributions.Normal(mu, sd).log_prob(x).sum()
    assert torch.allclose(mdn_nll(p, x), expected)
    # two equal modes at ±1: mean 0, samples split between the modes
    p2 = MixtureParams(torch.zeros(1, 2), torch.tensor([[[-1.0], [1.0]]]), torch.full((1, 2, 1), np.log(0.05)))
    s = mdn_sample(p2, 4000, torch.Generator().manual_seed(0))
    assert s.shape == (1, 4000, 1)
    assert abs(float(s.mean())) < 0.08 and abs(float((s > 0).float().mean()) - 0.5) < 0.05
    assert torch.allclose(mdn_mean(p2), torch.zeros(1, 1), atol=1e-6)


def test_mdn_fits_a_bimodal_target_better_than_one_gaussian():
    torch.manual_seed(0)
    x = torch.rand(512, 1)
    y = torch.where(torch.rand(512, 1) < 0.5, x, 1 - x) + 0.01 * torch.randn(512, 1)

    def fit(k):
        net = torch.nn.Sequential(torch.nn.Linear(1, 32), torch.nn.Tanh())
        head = MDNHead(32, 1, k)
        opt = torch.optim.Adam([*net.parameters(), *head.parameters()], lr=1e-2)
        for _ in range(300):
            loss = mdn_nll(head(net(x)), y).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        return float(loss.detach())

    assert fit(5) < fit(1) - 0.5
