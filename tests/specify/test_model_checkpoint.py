"""SpecificationModel checkpoints go through networks.checkpoint: hash, finite weights, tensor shapes."""

from __future__ import annotations

import json

import numpy as np
import pytest
from safetensors.torch import load_file, save_file

from skillweave.core.validation import InvalidInputError
from skillweave.networks.checkpoint import WEIGHTS_HASH_KEY
from skillweave.specify.model import SpecificationConfig, SpecificationModel

CFG = SpecificationConfig(user_types=("left",), steps=3, channels=(4, 4, 2), hidden=16, latent_dim=4)


@pytest.fixture()
def saved(tmp_path):
    model = SpecificationModel(CFG)
    model.save(tmp_path / "m")
    return model, tmp_path / "m"


def _probe(model: SpecificationModel) -> np.ndarray:
    image = np.random.default_rng(0).uniform(0, 1, size=(100, 100, 3)).astype(np.float32)
    z = np.random.default_rng(1).uniform(0.1, 0.9, size=(5, 2))
    return model.predict_proba(image, z, "left")


def test_round_trip_records_the_weights_hash(saved):
    model, d = saved
    assert len(json.loads((d / "config.json").read_text())[WEIGHTS_HASH_KEY]) == 64
    np.testing.assert_allclose(_probe(SpecificationModel.load(d)), _probe(model), atol=1e-6)


@pytest.mark.parametrize("damage", ["truncate", "flip"])
def test_damaged_weights_are_named(saved, damage):
    _, d = saved
    w = d / "model.safetensors"
    data = bytearray(w.read_bytes())
    if damage == "truncate":
        data = data[: len(data) // 2]
    else:
        data[-10] ^= 0x04
    w.write_bytes(bytes(data))
    with pytest.raises(InvalidInputError, match=r"model\.safetensors is corrupt"):
        SpecificationModel.load(d)


def test_config_that_does_not_match_the_weights_names_the_tensor(saved):
    _, d = saved
    doc = json.loads((d / "config.json").read_text())
    doc["hidden"] = 32
    (d / "config.json").write_text(json.dumps(doc))
    with pytest.raises(InvalidInputError, match="shape mismatch"):
        SpecificationModel.load(d)
    doc["hidden"], doc["no_such_setting"] = 16, 1
    (d / "config.json").write_text(json.dumps(doc))
    with pytest.raises(InvalidInputError, match=r"config\.json has unknown, missing or invalid settings"):
        SpecificationModel.load(d)


def test_checkpoint_from_before_kinds_and_hashes_loads_with_a_warning(saved):
    model, d = saved
    doc = json.loads((d / "config.json").read_text())
    del doc["kind"], doc[WEIGHTS_HASH_KEY]  # what SpecificationModel.save wrote before this module
    (d / "config.json").write_text(json.dumps(doc))
    with pytest.warns(UserWarning, match="no weights_sha256"):
        again = SpecificationModel.load(d)
    np.testing.assert_allclose(_probe(again), _probe(model), atol=1e-6)
    t = load_file(str(d / "model.safetensors"))
    name = sorted(t)[0]
    t[name] = t[name].clone().fill_(float("inf"))
    save_file(t, str(d / "model.safetensors"))
    with pytest.warns(UserWarning), pytest.raises(InvalidInputError, match=f"tensor '{name}' holds"):
        SpecificationModel.load(d)
