"""GymStateEncoder: any (nested) Gymnasium observation → a flat planning-state vector with its StateSpec."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from skillweave.core import STATE, Episode, GymStateEncoder, InvalidInputError, StateSpec
from skillweave.scoring import GSEConfig


def test_box_discrete_dict_tuple_layout_and_spec():
    space = gym.spaces.Dict({
        "pos": gym.spaces.Box(-1, 1, (2,)),
        "mode": gym.spaces.Discrete(3, start=1),
        "flags": gym.spaces.MultiBinary(2),
        "pair": gym.spaces.Tuple([gym.spaces.Discrete(4), gym.spaces.MultiDiscrete([2, 3])]),
    })
    enc = GymStateEncoder(space)
    obs = {"pos": np.array([0.5, -0.25]), "mode": 3, "flags": np.array([1, 0]), "pair": (2, np.array([1, 2]))}
    # Gymnasium's Dict keeps sorted keys: flags, mode, pair, pos
    np.testing.assert_array_equal(enc.encode(obs), [1, 0, 2, 2, 1, 2, 0.5, -0.25])
    assert enc.spec == StateSpec(8, binary=(0, 1), categorical={2: 3, 3: 4, 4: 2, 5: 3})
    assert enc.names[:3] == ["flags[0]", "flags[1]", "mode"]
    for _ in range(5):  # every sample of the space encodes to the spec's dimension
        assert enc.encode(space.sample()).shape == (enc.dim,)
    hot = GymStateEncoder(space, discrete="onehot", ordinal=(("mode",),))
    v = hot.encode(obs)
    assert hot.dim == 2 + 1 + 4 + 2 + 3 + 2 and v[2] == 2  # mode stays one ordered (continuous) dimension
    assert 2 not in hot.spec.binary and hot.spec.categorical == {}
    np.testing.assert_array_equal(v[3:7], [0, 0, 1, 0])


def test_discrete_env_with_preprocess_and_episode_frames():
    env = gym.make("FrozenLake-v1")
    enc = GymStateEncoder(env.observation_space)
    obs, _ = env.reset(seed=0)
    assert enc.encode(obs).tolist() == [0.0] and enc.spec.categorical == {0: 16}
    grid = GymStateEncoder(gym.spaces.Tuple([gym.spaces.Discrete(4)] * 2), preprocess=lambda s: divmod(int(s), 4),
                           ordinal=((0,), (1,)))
    frames = grid.encode_many([0, 5, 15])
    np.testing.assert_array_equal(frames, [[0, 0], [1, 1], [3, 3]])
    assert grid.spec.continuous == (0, 1)
    ep = Episode({STATE: frames})
    assert len(ep) == 3 and ep.progress()[-1] == 1.0


def test_errors_name_the_part():
    enc = GymStateEncoder(gym.spaces.Dict({"a": gym.spaces.Discrete(2)}))
    with pytest.raises(InvalidInputError, match="no part"):
        enc.encode({"b": 0})
    with pytest.raises(InvalidInputError, match="outside its 2 classes"):
        enc.encode({"a": 5})
    with pytest.raises(InvalidInputError, match="cannot flatten"):
        GymStateEncoder(gym.spaces.Text(5))
    with pytest.raises(InvalidInputError, match="not Discrete"):
        GymStateEncoder(gym.spaces.Box(0, 1, (2,)), ordinal=((0,),))


def test_gse_vector_defaults_leave_the_image_default_alone():
    assert GSEConfig().feature_keys == ("observation.images.head",) and GSEConfig().input_noise == 0.0
    v = GSEConfig.for_vectors(epochs=7)
    assert v.feature_keys == (STATE,) and v.epochs == 7 and v.input_noise == 0.05
    assert GSEConfig.for_vectors("latent", input_noise=0.0).feature_keys == ("latent",)
