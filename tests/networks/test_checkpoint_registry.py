"""One checkpoint contract: every model saves and loads through ``Checkpointable`` and the kind registry;
``load_checkpoint(dir)`` dispatches on ``config.json``'s kind; the shipped (older) checkpoints still load."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from skillweave.core.episode import Episode
from skillweave.core.validation import InvalidInputError
from skillweave.networks.checkpoint import (
    BUILTIN_KINDS,
    Checkpoint,
    Checkpointable,
    CheckpointData,
    checkpoint_kinds,
    is_saved,
    load_checkpoint,
    model_class,
)
from skillweave.scoring import GoalScoreEstimator
from skillweave.skills.dmp import DMPConfig, DMPModel
from skillweave.skills.neural import NeuralPolicy, NeuralPolicyConfig, NeuralPolicyEnsemble

torch.set_num_threads(1)
ASSETS = Path(__file__).resolve().parents[2] / "src" / "skillweave" / "assets" / "gear-assembly"


def test_every_builtin_kind_resolves_to_a_class_with_load():
    for kind in BUILTIN_KINDS:
        cls = model_class(kind)
        assert cls.__name__ == kind and callable(cls.load)
    assert set(BUILTIN_KINDS) <= set(checkpoint_kinds())
    with pytest.raises(InvalidInputError, match="no model is registered for checkpoint kind 'Nope'"):
        model_class("Nope")


@pytest.mark.parametrize("prefix, kind", [("gse_", "GoalScoreEstimator"), ("cnn_", "NeuralPolicy"),
                                          ("dmp_", "DMPModel"), ("vae_", "VAE")])
def test_shipped_checkpoints_load_by_kind(prefix, kind):
    folders = sorted(p for p in ASSETS.glob(f"{prefix}*") if p.is_dir())
    assert folders, f"no {prefix}* checkpoint under {ASSETS}"
    for d in folders:
        model = load_checkpoint(d)  # the shipped insert is a NeuralPolicyEnsemble, itself a NeuralPolicy
        assert isinstance(model, model_class(kind)) and type(model).__name__.startswith(kind)
        assert type(model).load(d) is not model  # the class's own load reads the same files


def test_shipped_policy_round_trips_bit_for_bit(tmp_path):
    src = next(p for p in ASSETS.glob("cnn_*") if p.is_dir())
    policy = NeuralPolicy.load(src)
    policy.save(tmp_path / "p")
    for name in ("config.json", "normalization.json", "model.safetensors"):  # the layout did not change
        assert (tmp_path / "p" / name).read_bytes() == (src / name).read_bytes(), name


def _policy(seed: int) -> NeuralPolicy:
    rng = np.random.default_rng(seed)
    ep = Episode({"observation.images.top": rng.integers(0, 255, (12, 16, 16, 3), dtype=np.uint8),
                  "action": rng.normal(size=(12, 2)).astype(np.float32)})
    pol = NeuralPolicy(NeuralPolicyConfig(image_key="observation.images.top", epochs=1, latent_dim=4,
                                          feature_dim=16, seed=seed))
    pol.fit([ep])
    return pol


def test_ensemble_is_one_checkpoint_and_the_member_layout_still_loads(tmp_path):
    ens = NeuralPolicyEnsemble([_policy(0), _policy(1)])
    img = np.random.default_rng(2).integers(0, 255, (16, 16, 3), dtype=np.uint8)
    ens.save(tmp_path / "e")
    assert json.loads((tmp_path / "e" / "config.json").read_text())["kind"] == "NeuralPolicyEnsemble"
    again = load_checkpoint(tmp_path / "e")
    assert isinstance(again, NeuralPolicyEnsemble) and len(again.members) == 2
    np.testing.assert_allclose(again.act(img), ens.act(img), atol=1e-6)
    for i, m in enumerate(ens.members):  # the layout before the registry: one checkpoint per member
        m.save(tmp_path / "old" / f"member{i}")
    np.testing.assert_allclose(NeuralPolicyEnsemble.load(tmp_path / "old").act(img), ens.act(img), atol=1e-6)
    # a save cut off before its commit point (config.json, written last) is not a saved checkpoint
    assert is_saved(tmp_path / "e") and not is_saved(tmp_path / "old") and not is_saved(tmp_path / "none")
    (tmp_path / "e" / "config.json").unlink()
    assert not is_saved(tmp_path / "e") and (tmp_path / "e" / "model.safetensors").is_file()


def test_policy_stats_must_match_the_features_it_reads(tmp_path):
    _policy(0).save(tmp_path / "p")
    stats = json.loads((tmp_path / "p" / "normalization.json").read_text())
    del stats["action"]
    (tmp_path / "p" / "normalization.json").write_text(json.dumps(stats))
    cfg = json.loads((tmp_path / "p" / "config.json").read_text())
    del cfg["normalization_sha256"]  # an old checkpoint: no hash, so the stats themselves are checked
    (tmp_path / "p" / "config.json").write_text(json.dumps(cfg))
    with pytest.warns(UserWarning), pytest.raises(InvalidInputError, match=r"must map \['action', 'image'\]"):
        NeuralPolicy.load(tmp_path / "p")


def test_dmp_tensor_shapes_are_checked_against_its_dimensions(tmp_path):
    t = np.linspace(0, 1, 30)[:, None]
    DMPModel(2, DMPConfig()).fit([np.hstack([t, t ** 2])]).save(tmp_path / "d")
    cfg = json.loads((tmp_path / "d" / "config.json").read_text())
    cfg["n_dims"] = 3
    (tmp_path / "d" / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(InvalidInputError, match=r"config\.json implies weights of shape"):
        load_checkpoint(tmp_path / "d")


class _Affine(Checkpointable, kind="TestAffine"):
    """A user's own model on the contract: y = a x + b with input statistics."""

    checkpoint_normalization = True

    def __init__(self, a: np.ndarray, b: np.ndarray, mean: np.ndarray) -> None:
        self.a, self.b, self.mean = a, b, mean

    def checkpoint_data(self) -> CheckpointData:
        return CheckpointData({"dim": len(self.b)}, {"a": torch.from_numpy(self.a), "b": torch.from_numpy(self.b)},
                              {"mean": self.mean.tolist()})

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> _Affine:
        n = int(checkpoint.config["dim"])
        return cls(checkpoint.tensor("a", (n, n)).numpy(), checkpoint.tensor("b", (n,)).numpy(),
                   checkpoint.stat("mean", n))


def test_a_users_model_registers_its_kind_and_its_stats_are_checked(tmp_path):
    m = _Affine(np.eye(2), np.ones(2), np.zeros(2))
    m.save(tmp_path / "a")
    again = load_checkpoint(tmp_path / "a")
    assert isinstance(again, _Affine) and np.array_equal(again.a, m.a)
    _Affine(np.eye(2), np.ones(2), np.zeros(3)).save(tmp_path / "bad")  # stats of another dimension
    with pytest.raises(InvalidInputError, match=r"normalization\.json: mean must be 2 finite values"):
        _Affine.load(tmp_path / "bad")
    with pytest.raises(InvalidInputError, match="holds a 'TestAffine', expected a 'GoalScoreEstimator'"):
        GoalScoreEstimator.load(tmp_path / "a")
    with pytest.raises(ValueError, match="already registered"):
        type("Other", (Checkpointable,), {}, kind="TestAffine")
