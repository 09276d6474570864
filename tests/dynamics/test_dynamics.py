import json

import numpy as np
import pytest
import torch

from skillweave.core.interfaces import BatchableDynamics, Dynamics
from skillweave.core.validation import InvalidInputError
from skillweave.dynamics import AnalyticDynamics, DynamicsTrainConfig, MLPDynamics, nstep_errors
from skillweave.networks.normalization import images_to_unit
from skillweave.representation import VAE, VAEConfig

torch.set_num_threads(1)


def _spiral(n_seq: int, T: int, rng) -> list[np.ndarray]:
    out = []
    for _ in range(n_seq):
        x = rng.uniform(-1, 1, 3)
        seq = [x]
        for _ in range(T - 1):
            x = x + 0.1 * np.array([-x[1], x[0], -0.5 * x[2]]) + rng.normal(0, 0.003, 3)
            seq.append(x)
        out.append(np.array(seq))
    return out


def test_random_init_models_batch_like_single_models():
    models = [MLPDynamics(4, 16, seed=i) for i in range(3)]
    assert isinstance(models[0], BatchableDynamics) and isinstance(models[0], Dynamics)
    states = np.random.default_rng(0).normal(size=(2, 4))
    many = MLPDynamics.sample_many(models, states, 5, 7, np.random.default_rng(0))
    assert many.shape == (3, 2, 7, 5, 4)
    # deterministic part: with the noise scale at ~0, the batched roll-out equals each model alone
    for m in models:
        with pytest.raises(ValueError, match="read-only"):  # stacked for inference: edit by replacing
            m.biases[-1][1 + 4 :] = -50.0
        b = m.biases[-1].copy()
        b[1 + 4 :] = -50.0
        m.biases[-1] = b
    many = MLPDynamics.sample_many(models, states, 5, 2, np.random.default_rng(0))
    assert np.abs(np.diff(many, axis=2)).max() < 5e-3  # the replaced biases are used, not a stale stack
    for i, m in enumerate(models):
        np.testing.assert_allclose(many[i], m.sample(states, 5, 2, np.random.default_rng(1)), atol=5e-3)
    with pytest.raises(InvalidInputError, match="one batch_key"):
        MLPDynamics.sample_many([models[0], MLPDynamics(4, 8)], states, 2, 2, np.random.default_rng(0))


@pytest.mark.parametrize("k", [1, 3])
def test_learned_dynamics_beats_copy_last(tmp_path, k):
    rng = np.random.default_rng(0)
    seqs = _spiral(30, 25, rng)
    s = np.concatenate([q[:-1] for q in seqs])
    s1 = np.concatenate([q[1:] for q in seqs])
    m = MLPDynamics(3, 32, n_mixtures=k)
    rep = m.fit(s, s1, DynamicsTrainConfig(epochs=80))
    assert rep.train_loss[-1] < rep.train_loss[0]
    err = nstep_errors(m, _spiral(5, 25, rng), 5, 8, np.random.default_rng(0))
    assert err["learned"] < 0.5 * err["copy_last"], err
    m.save(tmp_path / "d")
    again = MLPDynamics.load(tmp_path / "d")
    np.testing.assert_allclose(again.predict_mean(s[:5]), m.predict_mean(s[:5]))
    cfg = json.loads((tmp_path / "d" / "config.json").read_text())
    cfg["hidden"] = 16
    (tmp_path / "d" / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(InvalidInputError, match=r"model\.safetensors has"):
        MLPDynamics.load(tmp_path / "d")


def test_fit_rejects_bad_transitions():
    m = MLPDynamics(3)
    with pytest.raises(InvalidInputError, match="shape"):
        m.fit(np.zeros((5, 2)), np.zeros((5, 2)))
    bad = np.zeros((5, 3))
    bad[2, 1] = np.nan
    with pytest.raises(InvalidInputError, match="non-finite"):
        m.fit(bad, np.zeros((5, 3)))


def test_analytic_dynamics_follows_its_step_function():
    d = AnalyticDynamics(lambda s, rng: s + 1.0)
    out = d.sample(np.zeros((2, 1)), 4, 3, np.random.default_rng(0))
    assert out.shape == (2, 3, 4, 1)
    np.testing.assert_allclose(out[0, 0, :, 0], [1, 2, 3, 4])


def _blob_images(n: int, rng, size: int = 16) -> np.ndarray:
    imgs = np.full((n, size, size, 3), 30, np.uint8)
    pos = rng.integers(0, size - 4, (n, 2))
    for i, (r, c) in enumerate(pos):
        imgs[i, r : r + 4, c : c + 4] = (250, 80, 20)
    return imgs


def test_vae_roundtrip_and_shared_decoder_loss(tmp_path):
    rng = np.random.default_rng(0)
    imgs = _blob_images(200, rng)
    vae = VAE(VAEConfig(latent_dim=4, feature_dim=32, epochs=8, batch_size=50))
    rep = vae.fit(imgs)
    assert rep.train_loss[-1] < rep.train_loss[0]
    z = vae.encode(imgs[:10])
    assert z.shape == (10, 4)
    rec = vae.decode(z)
    assert rec.shape == (10, 16, 16, 3) and rec.dtype == np.uint8
    vae.save(tmp_path / "vae")
    again = VAE.load(tmp_path / "vae")
    np.testing.assert_allclose(again.encode(imgs[:3]), vae.encode(imgs[:3]), atol=1e-5)
    # dynamics trained through the (frozen) shared decoder: its predictions stay decodable
    zs = vae.encode(imgs)
    m = MLPDynamics(4, 16)
    before = [p.detach().clone() for p in vae.decoder.parameters()]
    m.fit(
        zs[:-1],
        zs[1:],
        DynamicsTrainConfig(epochs=3, decoder_weight=0.1),
        decoder=vae.decoder,
        next_images=images_to_unit(imgs[1:]),
    )
    assert all(torch.equal(a, b) for a, b in zip(before, vae.decoder.parameters()))
    with pytest.raises(InvalidInputError, match="H, W, C"):
        VAE().fit(np.zeros((4, 16, 16)))
    with pytest.raises(InvalidInputError, match="trained shape"):
        vae.encode(np.zeros((2, 16, 16, 1), np.uint8))
