import json

import numpy as np
import pytest
import torch

from skillweave.compose.composer import ActivationRun
from skillweave.core.episode import Episode
from skillweave.core.skill import SkillStatus
from skillweave.core.validation import InvalidInputError
from skillweave.skills.neural import NeuralPolicy, NeuralPolicyConfig, NeuralPolicyEnsemble, NeuralSkill

torch.set_num_threads(1)


def _episodes(n: int, rng, size: int = 16) -> list[Episode]:
    """The action points from a bright square to the image centre: learnable only from the pixels."""
    eps = []
    for _ in range(n):
        T = 6
        imgs = np.zeros((T, size, size, 3), np.uint8)
        acts = np.zeros((T, 2), np.float32)
        for t in range(T):
            r, c = rng.integers(0, size - 3, 2)
            imgs[t, r : r + 3, c : c + 3] = 255
            acts[t] = np.array([size / 2 - c, size / 2 - r]) / size
        eps.append(Episode({"observation.images.cam": imgs, "action": acts, "observation.state": acts * 0}))
    return eps


def test_bc_policy_learns_image_to_action_and_roundtrips(tmp_path):
    rng = np.random.default_rng(0)
    train, test = _episodes(40, rng), _episodes(5, rng)
    cfg = NeuralPolicyConfig(
        image_key="observation.images.cam",
        epochs=25,
        feature_dim=32,
        latent_dim=8,
        hidden=(64,),
        batch_size=60,
        n_mixtures=3,
    )
    pol = NeuralPolicy(cfg)
    rep = pol.fit(train)
    assert rep.train_loss[-1] < rep.train_loss[0]
    imgs = np.concatenate([e["observation.images.cam"] for e in test])
    target = np.concatenate([e["action"] for e in test])
    pred = pol.act(imgs)
    assert pred.shape == target.shape
    assert np.abs(pred - target).mean() < 0.6 * np.abs(target - target.mean(0)).mean()
    assert pol.act(imgs[0]).shape == (2,)
    pol.save(tmp_path / "pol")
    again = NeuralPolicy.load(tmp_path / "pol")
    np.testing.assert_allclose(again.act(imgs[:4]), pol.act(imgs[:4]), atol=1e-5)
    skill = NeuralSkill("cnn", again, -1.0, 1.0, max_steps=2)
    shared = {"observation.images.cam": imgs[0]}
    skill.on_selected(shared, rng)
    a = skill.step(shared)
    assert a.shape == (2,) and np.all(np.abs(a) <= 1)
    assert skill.pterm(shared) == 0.0
    skill.step(shared)
    assert skill.pterm(shared) == 1.0
    assert skill.result().status is SkillStatus.TIMEOUT  # its own cap is not a success
    # through the activation loop: the cap's TIMEOUT survives the β draw; a goal reached at the cap is SUCCESS
    for goal, status in ((None, SkillStatus.TIMEOUT), (lambda s: 1.0, SkillStatus.SUCCESS)):
        sk = NeuralSkill("cnn", again, -1.0, 1.0, max_steps=2, termination=goal)
        run = ActivationRun(sk, shared, np.random.default_rng(1), 10)
        while not run.ended:
            go, _ = run.next_action(shared)
            if go:
                run.after_step(shared, False, False, {})
        assert sk.result().status is status and sk.result().steps == (2 if goal is None else 1)
    meta = json.loads((tmp_path / "pol" / "config.json").read_text())
    meta["config"]["latent_dim"] = 4
    (tmp_path / "pol" / "config.json").write_text(json.dumps(meta))
    with pytest.raises(InvalidInputError, match="does not match"):
        NeuralPolicy.load(tmp_path / "pol")


def test_policy_with_state_input_and_bad_inputs():
    rng = np.random.default_rng(0)
    cfg = NeuralPolicyConfig(
        image_key="observation.images.cam",
        state_key="observation.state",
        epochs=1,
        feature_dim=8,
        latent_dim=4,
        hidden=(8,),
    )
    pol = NeuralPolicy(cfg)
    eps = _episodes(3, rng)
    pol.fit(eps)
    img = eps[0]["observation.images.cam"]
    assert pol.act(img[:2], np.zeros((2, 2))).shape == (2, 2)
    with pytest.raises(InvalidInputError, match="pass state"):
        pol.act(img[:2])
    with pytest.raises(InvalidInputError, match="trained shape"):
        pol.act(np.zeros((2, 8, 8, 3), np.uint8), np.zeros((2, 2)))
    with pytest.raises(InvalidInputError, match="lacks feature"):
        NeuralPolicy(NeuralPolicyConfig(image_key="observation.images.other")).fit(eps)


def test_narrow_resnet_head_through_encoder_kwargs(tmp_path):
    rng = np.random.default_rng(1)
    cfg = NeuralPolicyConfig(image_key="observation.images.cam", encoder="resnet18", encoder_kwargs={"width": 8},
                             epochs=1, feature_dim=16, latent_dim=4, hidden=(16,), batch_size=60, n_mixtures=2)
    pol = NeuralPolicy(cfg)
    pol.fit(_episodes(4, rng))
    first_conv = next(m for m in pol.net.encoder.modules() if isinstance(m, torch.nn.Conv2d))
    assert first_conv.out_channels == 8
    pol.save(tmp_path / "pol")
    again = NeuralPolicy.load(tmp_path / "pol")
    assert again.config.encoder_kwargs == {"width": 8}
    imgs = np.concatenate([e["observation.images.cam"] for e in _episodes(1, rng)])
    np.testing.assert_allclose(again.act(imgs[:3]), pol.act(imgs[:3]), atol=1e-5)
    with pytest.raises(InvalidInputError, match="encoder_kwargs"):
        NeuralPolicyConfig(encoder_kwargs=[("width", 8)])


def test_ensemble_averages_members_and_roundtrips(tmp_path):
    rng = np.random.default_rng(0)
    train = _episodes(20, rng)
    base = dict(image_key="observation.images.cam", epochs=3, feature_dim=16, latent_dim=4, hidden=(32,),
                batch_size=60, n_mixtures=2)
    members = [NeuralPolicy(NeuralPolicyConfig(**base, seed=s)) for s in (0, 1)]
    ens = NeuralPolicyEnsemble(members)
    ens.fit(train)
    imgs = np.concatenate([e["observation.images.cam"] for e in train[:2]])
    np.testing.assert_allclose(ens.act(imgs), (members[0].act(imgs) + members[1].act(imgs)) / 2, atol=1e-6)
    np.testing.assert_allclose(ens.encode(imgs), members[0].encode(imgs))
    ens.save(tmp_path / "ens")
    again = NeuralPolicyEnsemble.load(tmp_path / "ens")
    np.testing.assert_allclose(again.act(imgs), ens.act(imgs), atol=1e-5)
    assert NeuralSkill("cnn", again, -1.0, 1.0).act(imgs[0]).shape == (2,)
    other = NeuralPolicy(NeuralPolicyConfig(**{**base, "image_key": "observation.images.other"}))
    other.fit([Episode({"observation.images.other": e["observation.images.cam"], "action": e["action"]})
               for e in train])
    with pytest.raises(InvalidInputError, match="differently"):
        NeuralPolicyEnsemble([members[0], other])
    with pytest.raises(InvalidInputError, match="at least one"):
        NeuralPolicyEnsemble([])


def test_min_log_scale_clamps_the_mdn():
    rng = np.random.default_rng(0)
    cfg = NeuralPolicyConfig(image_key="observation.images.cam", epochs=2, feature_dim=16, latent_dim=4,
                             hidden=(32,), batch_size=60, n_mixtures=2, min_log_scale=-2.0)
    pol = NeuralPolicy(cfg)
    rep = pol.fit(_episodes(10, rng))
    assert np.isfinite(rep.train_loss).all()
    assert pol.net.mdn.lo == -2.0
