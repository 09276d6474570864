"""The dynamics and representation models on the one checkpoint contract: each kind round-trips through
``load_checkpoint(dir)`` with identical outputs, and a wrongly shaped tensor, a config that does not match the
weights, a setting of the wrong type and a corrupt ``config.json`` are each an InvalidInputError naming the
file and the field; nothing is unpickled."""

from __future__ import annotations

import json
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from skillweave.core.interfaces import StateSpec
from skillweave.core.validation import InvalidInputError
from skillweave.dynamics import DynamicsTrainConfig, MLPDynamics, MLPOutcomeModel, OutcomeConfig, RetrievalModel
from skillweave.dynamics.activations import Activations
from skillweave.networks.checkpoint import WEIGHTS_HASH_KEY, file_sha256, load_checkpoint
from skillweave.representation import VAE, ImageVAE, ImageVAEConfig, VAEConfig

torch.set_num_threads(1)
RNG = np.random.default_rng(0)
SPEC = StateSpec(4, binary=(2,), categorical={3: 3})


def _activations() -> Activations:
    paths = []
    for i in range(24):
        p = np.zeros((2 + i % 3, 4))
        p[:, :2] = RNG.normal(size=(len(p), 2)).cumsum(0)
        p[-1, 2], p[:, 3] = i % 2, i % 3
        paths.append(p)
    return Activations(paths, np.array([i % 3 for i in range(24)]), np.arange(24))


ACTS = _activations()
STATES = ACTS.starts[:5]
IMAGES16 = RNG.integers(0, 255, (8, 16, 16, 3), dtype=np.uint8)
IMAGES8 = RNG.integers(0, 255, (6, 8, 8, 3), dtype=np.uint8)


def _dynamics() -> MLPDynamics:
    s = RNG.normal(size=(60, 3))
    m = MLPDynamics(3, 8, n_mixtures=2, seed=1)
    m.fit(s, s + 0.1, DynamicsTrainConfig(epochs=2))
    return m


def _outcome() -> MLPOutcomeModel:
    m = MLPOutcomeModel(SPEC, OutcomeConfig(hidden=8, ensemble=2, epochs=1, min_updates=2))
    m.fit(ACTS)
    return m


def _vae() -> VAE:
    v = VAE(VAEConfig(latent_dim=2, feature_dim=8, epochs=1))
    v.fit(IMAGES16)
    return v


def _image_vae() -> ImageVAE:
    v = ImageVAE(ImageVAEConfig(image_size=8, widths=(4,), latent_dim=2, epochs=1, batch_size=4))
    v.fit(IMAGES8)
    return v


def _out_dynamics(m: Any) -> np.ndarray:
    return m.sample(np.asarray(STATES[:, :3]), 3, 4, np.random.default_rng(2))


def _out_outcome(m: Any) -> np.ndarray:
    o = m.sample_outcome(STATES, 6, np.random.default_rng(2))
    return np.concatenate([o.end.ravel(), o.status.ravel(), o.duration.ravel(), m.status_probs(STATES).ravel()])


def _out_vae(m: Any) -> np.ndarray:
    z = m.encode(IMAGES16 if isinstance(m, VAE) else IMAGES8)
    return np.concatenate([z.ravel(), m.decode(z).ravel().astype(np.float64)])


# kind → (build, outputs, (tensor to misshape), (config.json edit that no longer matches the weights, message))
CASES: dict[str, tuple[Callable[[], Any], Callable[[Any], np.ndarray], str, Callable[[dict], None], str]] = {
    "MLPDynamics": (_dynamics, _out_dynamics, "w1",
                    lambda c: c.update(hidden=9), r"config\.json implies w0 of shape \(3, 9\)"),
    "MLPOutcomeModel": (_outcome, _out_outcome, "b0",
                        lambda c: c["config"].update(n_mixtures=4), r"config\.json implies w2 of shape"),
    "RetrievalModel": (lambda: RetrievalModel(ACTS, 4, 3, SPEC), _out_outcome, "states",
                       lambda c: c["spec"].update(dim=5), r"StateSpec\.dim 5 != activations' d 4"),
    "VAE": (_vae, _out_vae, "mu.weight",
            lambda c: c["config"].update(latent_dim=3), r"config\.json does not match model\.safetensors"),
    "ImageVAE": (_image_vae, _out_vae, "mu.weight",
                 lambda c: c["config"].update(widths=[4, 4], image_size=16), r"frame_shape \[8, 8, 3\]"),
}
_MODELS: dict[str, Any] = {}


@pytest.fixture(params=sorted(CASES))
def saved(request, tmp_path) -> tuple[str, Any, Path]:
    kind = request.param
    if kind not in _MODELS:  # one small fit per kind for the whole module
        _MODELS[kind] = CASES[kind][0]()
    return kind, _MODELS[kind], _MODELS[kind].save(tmp_path / kind)


def _edit_config(d: Path, edit: Callable[[dict], None]) -> None:
    cfg = json.loads((d / "config.json").read_text())
    edit(cfg)
    (d / "config.json").write_text(json.dumps(cfg))


def test_round_trip_through_load_checkpoint_never_unpickles(saved, monkeypatch):
    kind, model, d = saved
    assert json.loads((d / "config.json").read_text())["kind"] == kind

    def refuse(*_: Any, **__: Any) -> None:
        raise AssertionError("a checkpoint load unpickled something")

    for mod, name in ((pickle, "load"), (pickle, "loads"), (pickle, "Unpickler"), (torch, "load")):
        monkeypatch.setattr(mod, name, refuse)
    again = load_checkpoint(d)
    assert type(again) is type(model)
    out = CASES[kind][1]
    np.testing.assert_array_equal(out(again), out(model))  # the same numbers, bit for bit


def test_a_wrongly_shaped_tensor_is_named(saved):
    kind, _, d = saved
    name = CASES[kind][2]
    t = load_file(str(d / "model.safetensors"))
    assert name in t, sorted(t)
    t[name] = torch.cat([t[name], t[name][:1]])  # one row too many
    save_file(t, str(d / "model.safetensors"))
    _edit_config(d, lambda c: c.update({WEIGHTS_HASH_KEY: file_sha256(d / "model.safetensors")}))
    with pytest.raises(InvalidInputError) as e:
        load_checkpoint(d)
    msg = str(e.value)
    assert str(d) in msg and ("model.safetensors" in msg or name in msg), msg


def test_a_config_that_does_not_match_the_weights_is_named(saved):
    kind, _, d = saved
    _, _, _, edit, match = CASES[kind]
    _edit_config(d, edit)
    with pytest.raises(InvalidInputError, match=match) as e:
        load_checkpoint(d)
    assert str(d) in str(e.value)


def test_a_corrupt_config_or_a_setting_of_the_wrong_type_is_named(saved):
    kind, _, d = saved
    good = (d / "config.json").read_text()
    (d / "config.json").write_text(good[: len(good) // 2])
    with pytest.raises(InvalidInputError, match=r"config\.json is not valid JSON"):
        load_checkpoint(d)
    (d / "config.json").write_text(good)
    setting = {"MLPDynamics": "hidden", "RetrievalModel": "k", "MLPOutcomeModel": "hidden"}.get(kind, "latent_dim")
    if "config" in json.loads(good):  # dataclass settings under "config"
        _edit_config(d, lambda c: c["config"].update({setting: "8"}))
    else:
        _edit_config(d, lambda c: c.update({setting: "8"}))
    with pytest.raises(InvalidInputError, match=rf"config\.json.*setting '{setting}' of a {kind} must be int"):
        load_checkpoint(d)
    (d / "config.json").write_text(good)
    _edit_config(d, lambda c: c.update(unknown_setting=1) if "config" not in c else c["config"].update(nope=1))
    with pytest.raises(InvalidInputError, match=r"config\.json.*unexpected .*'(nope|unknown_setting)'"):
        load_checkpoint(d)
