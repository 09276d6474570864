import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from skillweave.core.validation import InvalidInputError
from skillweave.representation import ImageVAE, ImageVAEConfig, gaussian_kl, reparameterize, ssim, structural_loss
from skillweave.representation.losses import image_sharpness

torch.set_num_threads(1)
# 16 px and two blocks: the same code paths as the 64 px / four-block default at 1/16 of the pixels
TINY = ImageVAEConfig(image_size=16, widths=(8, 16), latent_dim=16, epochs=60, batch_size=8, lr=3e-3)


def _discs(n: int, seed: int = 0, size: int = 16) -> np.ndarray:
    """Coloured discs at random places on a light background, (n, size, size, 3) uint8."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:size, :size]
    out = np.full((n, size, size, 3), 240, np.uint8)
    colours = np.array([[220, 30, 30], [30, 190, 40], [30, 60, 230], [150, 40, 190]])
    for i in range(n):
        c, r = rng.uniform(0.2, 0.8, 2) * size, rng.uniform(0.12, 0.22) * size
        out[i][(yy - c[0]) ** 2 + (xx - c[1]) ** 2 < r * r] = colours[i % 4]
    return out


def test_fit_reduces_loss_fine_tune_continues_and_checkpoint_round_trips(tmp_path):
    images = _discs(24)
    vae = ImageVAE(TINY)
    rec = vae.fit(images)
    assert rec.losses[-1] < 0.7 * rec.losses[0]
    assert rec.images_per_s > 0 and rec.n_images == 24 and rec.epochs == 60
    z = vae.encode(images)
    assert z.shape == (24, 16) and z.dtype == np.float64
    out = vae.decode(z)
    assert out.shape == images.shape and out.dtype == np.uint8
    # each reconstruction is closer to its own frame than the frames' mean image is
    own = ((out.astype(float) - images) ** 2).mean(axis=(1, 2, 3))
    mean = ((images.mean(0, keepdims=True) - images) ** 2).mean(axis=(1, 2, 3))
    assert own.mean() < 0.7 * mean.mean()
    ft = vae.fine_tune(_discs(8, seed=1), epochs=2)
    assert ft.n_images == 8 and len(vae.history) == 2
    vae.save(tmp_path / "vae")
    meta = json.loads((tmp_path / "vae" / "config.json").read_text())
    assert meta["kind"] == "ImageVAE" and meta["config"]["latent_dim"] == 16 and meta["n_fits"] == 2
    back = ImageVAE.load(tmp_path / "vae")
    np.testing.assert_array_equal(back.encode(images[:4]), vae.encode(images[:4]))
    # a config that does not match the weights names the mismatch
    meta["config"]["widths"] = [8, 32]
    (tmp_path / "vae" / "config.json").write_text(json.dumps(meta))
    with pytest.raises(InvalidInputError, match=r"config\.json does not match model\.safetensors"):
        ImageVAE.load(tmp_path / "vae")


def test_same_seed_same_weights_and_bad_input_is_named():
    images = _discs(20)
    cfg = ImageVAEConfig(image_size=16, widths=(8, 16), latent_dim=8, epochs=2, batch_size=10)
    a, b = ImageVAE(cfg), ImageVAE(cfg)
    a.fit(images)
    b.fit(images)
    np.testing.assert_array_equal(a.encode(images), b.encode(images))
    with pytest.raises(InvalidInputError, match=r"expected images \(N, 16, 16, 3\)"):
        a.fine_tune(images[:, :8, :8], epochs=1)
    with pytest.raises(InvalidInputError, match="image_size 32 must be"):
        ImageVAEConfig(image_size=32)
    with pytest.raises(RuntimeError, match="not trained"):
        ImageVAE(cfg).encode(images)


def test_structural_loss_penalises_blur_more_than_pixel_error_does():
    x = torch.from_numpy(_discs(4, size=64).transpose(0, 3, 1, 2).astype(np.float32) / 255)
    blurred = torch.nn.functional.avg_pool2d(x, 5, 1, 2, count_include_pad=False)
    shifted = (x + 0.04).clamp(0, 1)  # a brightness change with a similar pixel MSE
    mse_blur, mse_shift = ((blurred - x) ** 2).mean(), ((shifted - x) ** 2).mean()
    assert mse_blur < 2 * mse_shift
    assert (structural_loss(blurred, x) > 2 * structural_loss(shifted, x)).all()
    assert torch.allclose(ssim(x, x), torch.ones(4))
    assert (image_sharpness(blurred) < image_sharpness(x)).all()


def test_reparameterisation_and_kl():
    mu, logvar = torch.zeros(3, 5), torch.zeros(3, 5)
    assert torch.equal(gaussian_kl(mu, logvar), torch.zeros(3, 5))
    g1, g2 = torch.Generator().manual_seed(1), torch.Generator().manual_seed(1)
    assert torch.equal(reparameterize(mu, logvar, g1), reparameterize(mu, logvar, g2))
    assert torch.equal(reparameterize(mu + 2, torch.full((3, 5), -40.0)).round(), torch.full((3, 5), 2.0))


def test_saturation_weight_keeps_a_small_coloured_part_that_the_plain_likelihood_blurs_away():
    from skillweave.representation.image_vae import pixel_weights

    unit = torch.tensor([[[[0.9]], [[0.9]], [[0.9]]], [[[0.6]], [[0.15]], [[0.75]]]])  # grey, purple (N, 3, 1, 1)
    np.testing.assert_allclose(pixel_weights(unit, 4.0).flatten().numpy(), [1.0, 1.0 + 4.0 * 0.8], rtol=1e-6)
    # a 3x3 purple dot somewhere on a light 16 px frame: 3.5 % of the pixels
    rng = np.random.default_rng(0)
    images = np.full((32, 16, 16, 3), 240, np.uint8)
    for im in images:
        y, x = rng.integers(2, 11, 2)
        im[y : y + 3, x : x + 3] = (150, 40, 190)
    dot = (images != 240).any(-1)

    def dot_saturation(weight: float) -> float:
        vae = ImageVAE(replace(TINY, epochs=30, saturation_weight=weight))
        vae.fit(images)
        rec = vae.reconstruct(images).astype(float) / 255
        sat = (rec.max(-1) - rec.min(-1)) / np.maximum(rec.max(-1), 1e-6)
        return float(sat[dot].mean())

    plain, weighted = dot_saturation(0.0), dot_saturation(8.0)
    assert weighted > plain + 0.1, (plain, weighted)
    with pytest.raises(InvalidInputError, match="saturation_weight >= 0"):
        ImageVAEConfig(saturation_weight=-1.0)
