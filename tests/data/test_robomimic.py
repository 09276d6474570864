"""robomimic HDF5: own -> robomimic -> own exactly, and a file written by plain h5py code in robomimic's
documented layout loads, validates and fits a Goal Score Estimator."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from skillweave.core.episode import Episode
from skillweave.core.validation import InvalidInputError
from skillweave.data.robomimic import read_env_args, read_robomimic, write_robomimic
from skillweave.scoring import GoalScoreEstimator, GSEConfig, spearman

torch.set_num_threads(1)


def _own_episodes(rng: np.random.Generator, with_rewards: bool) -> list[Episode]:
    eps = []
    for i, T in enumerate((6, 9, 7)):
        f = {
            "observation.state": rng.normal(size=(T, 3)),
            "observation.images.wrist": rng.integers(0, 256, (T, 8, 6, 3), dtype=np.uint8),
            "action": rng.normal(size=(T, 2)).astype(np.float32),
            "intervention": rng.random(T) < 0.4,
            "skill": rng.integers(0, 2, T),
            "datagen_info/eef_pose": rng.normal(size=(T, 4, 4)),
        }
        if with_rewards:
            f["next.reward"] = rng.normal(size=T)
            f["next.done"] = (np.arange(T) == T - 1).astype(np.int64)
        eps.append(Episode(f, {"seed": i, "skill_names": ["mp", "dmp"], "task": "gear"}))
    return eps


@pytest.mark.parametrize("with_rewards", [False, True])
def test_robomimic_roundtrip_is_exact(tmp_path, with_rewards):
    eps = _own_episodes(np.random.default_rng(0), with_rewards)
    path = write_robomimic(eps, tmp_path / "demo.hdf5", filter_keys={"train": [0, 2], "valid": [1]})
    back = read_robomimic(path)
    assert len(back) == 3
    for a, b in zip(eps, back):
        assert a.metadata == b.metadata
        assert sorted(a.features) == sorted(b.features)
        for k, v in a.features.items():
            assert b[k].dtype == v.dtype and b[k].shape == v.shape, k
            np.testing.assert_array_equal(b[k], v, err_msg=k)
    assert [e.metadata["seed"] for e in read_robomimic(path, filter_key="train")] == [0, 2]


def test_robomimic_file_follows_the_documented_layout(tmp_path):
    eps = _own_episodes(np.random.default_rng(1), with_rewards=False)
    path = write_robomimic(
        eps,
        tmp_path / "demo.hdf5",
        env_args={"env_name": "Lift", "type": 1, "env_kwargs": {}},
        filter_keys={"train": [0, 1]},
    )
    with h5py.File(path, "r") as f:
        assert f["data"].attrs["total"] == 22
        assert json.loads(f["data"].attrs["env_args"])["env_name"] == "Lift"
        g = f["data/demo_1"]
        assert g.attrs["num_samples"] == 9
        assert g["actions"].shape == (9, 2) and g["rewards"].shape == (9,) and g["dones"][-1] == 1
        assert g["obs/state"].shape == (9, 3) and g["obs/wrist_image"].dtype == np.uint8
        np.testing.assert_array_equal(g["next_obs/state"][:-1], g["obs/state"][1:])
        assert [n.decode() for n in f["mask/train"][()]] == ["demo_0", "demo_1"]
    assert read_env_args(path) == {"env_name": "Lift", "type": 1, "env_kwargs": {}}
    # without env_args: robomimic's env_meta for a Gymnasium environment (EnvType.GYM_TYPE = 2)
    default = write_robomimic(eps, tmp_path / "default.hdf5")
    assert read_env_args(default) == {"env_name": "skillweave", "type": 2, "env_kwargs": {}}


def _write_foreign_robomimic(
    path: Path, lengths=(30, 42, 36, 48, 40), nan_at: tuple[int, int] | None = None, total_offset: int = 0
) -> list[np.ndarray]:
    """A robomimic-style file as robosuite + robomimic's dataset_states_to_obs would leave it, written
    with plain h5py: obs/robot0_eef_pos, obs/object, obs/agentview_image, states, next_obs, a mask."""
    rng = np.random.default_rng(0)
    eef = []
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        for i, T in enumerate(lengths):
            s = np.linspace(0, 1, T)
            pos = np.stack([s, np.sin(2 * s), 0.8 + 0 * s], 1) + rng.normal(0, 0.01, (T, 3))
            if nan_at is not None and nan_at[0] == i:
                pos[nan_at[1], 1] = np.nan
            eef.append(pos)
            g = data.create_group(f"demo_{i}")
            g.attrs["num_samples"] = T
            g.attrs["model_file"] = "<mujoco model='lift'/>"
            g.create_dataset("states", data=rng.normal(size=(T, 32)))
            g.create_dataset("actions", data=rng.uniform(-1, 1, (T, 7)))
            g.create_dataset("rewards", data=(np.arange(T) == T - 1).astype(np.float64))
            g.create_dataset("dones", data=(np.arange(T) == T - 1).astype(np.int64))
            for grp in ("obs", "next_obs"):
                shift = 0 if grp == "obs" else 1
                g.create_dataset(f"{grp}/robot0_eef_pos", data=np.roll(pos, -shift, 0))
                g.create_dataset(f"{grp}/object", data=np.roll(rng.normal(size=(T, 10)), -shift, 0))
                g.create_dataset(f"{grp}/agentview_image", data=rng.integers(0, 256, (T, 8, 8, 3), dtype=np.uint8))
            g.create_dataset("datagen_info/eef_pose", data=np.tile(np.eye(4), (T, 1, 1)))  # as MimicGen adds
        data.attrs["total"] = sum(lengths) + total_offset
        # robomimic's env_meta (type 1: EnvType.ROBOSUITE_TYPE); robosuite's collection script leaves the rest
        env_meta = {"env_name": "Lift", "env_version": "1.5.2", "type": 1, "env_kwargs": {"control_freq": 20}}
        data.attrs["env_args"] = json.dumps(env_meta)
        data.attrs.update({"date": "12-19-2026", "time": "22:00:00", "repository_version": "1.5.2", "env": "Lift"})
        f.create_dataset("mask/train", data=np.array([b"demo_0", b"demo_1", b"demo_2", b"demo_3"]))
        f.create_dataset("mask/valid", data=np.array([b"demo_4"]))
    return eef


def test_robomimic_file_from_another_writer_loads_and_fits_gse(tmp_path):
    path = tmp_path / "low_dim.hdf5"
    eef = _write_foreign_robomimic(path)
    train = read_robomimic(path, filter_key="train")
    (held,) = read_robomimic(path, filter_key="valid")
    assert [len(e) for e in train] == [30, 42, 36, 48]
    assert sorted(held.features) == [
        "action",
        "datagen_info/eef_pose",
        "next.done",
        "next.reward",
        "observation.images.agentview",
        "observation.object",
        "observation.robot0_eef_pos",
        "states",
    ]
    assert held.metadata == {"demo": "demo_4"}
    assert read_env_args(path)["type"] == 1 and read_env_args(path)["env_kwargs"] == {"control_freq": 20}
    assert held["datagen_info/eef_pose"].shape == (40, 4, 4)
    np.testing.assert_array_equal(held["observation.robot0_eef_pos"], eef[4])
    gse = GoalScoreEstimator(GSEConfig(feature_keys=("observation.robot0_eef_pos",), epochs=60, n_mixtures=8))
    gse.fit(train)
    assert spearman(gse.score(held["observation.robot0_eef_pos"]), held.progress()) > 0.9


def test_robomimic_reader_names_demo_and_field_of_bad_data(tmp_path):
    _write_foreign_robomimic(tmp_path / "nan.hdf5", (5, 6, 7, 5, 5), nan_at=(2, 4))
    with pytest.raises(InvalidInputError, match=r"demo demo_2.*'observation.robot0_eef_pos'.*frame 4"):
        read_robomimic(tmp_path / "nan.hdf5")
    _write_foreign_robomimic(tmp_path / "total.hdf5", (5, 6, 7, 5, 5), total_offset=3)
    with pytest.raises(InvalidInputError, match=r"attrs\['total'\] is 31 but the demos hold 28"):
        read_robomimic(tmp_path / "total.hdf5")
    path = tmp_path / "short.hdf5"
    _write_foreign_robomimic(path, (5, 6, 7, 5, 5))
    with h5py.File(path, "a") as f:
        del f["data/demo_1/actions"]
        f["data/demo_1/actions"] = np.zeros((4, 7))
    with pytest.raises(InvalidInputError, match=r"demo demo_1: field 'action' has 4 rows, num_samples is 6"):
        read_robomimic(path)
    with pytest.raises(InvalidInputError, match="no filter key mask/test"):
        read_robomimic(path, filter_key="test")
    with h5py.File(tmp_path / "empty.hdf5", "w") as f:
        f.create_group("demos")
    with pytest.raises(InvalidInputError, match="has no 'data' group"):
        read_robomimic(tmp_path / "empty.hdf5")


def test_robomimic_writer_needs_actions_and_refuses_clashing_names(tmp_path):
    with pytest.raises(InvalidInputError, match="lack the feature 'action'"):
        write_robomimic([Episode({"observation.state": np.zeros((3, 2))})], tmp_path / "a.hdf5")
    with pytest.raises(InvalidInputError, match=r"'rewards'.*taken"):
        write_robomimic([Episode({"action": np.zeros((3, 2)), "rewards": np.zeros(3)})], tmp_path / "b.hdf5")
    ep = Episode({"action": np.zeros((3, 2)), "skill": np.zeros(3, np.int64)}, {"skill_names": ["a"]})
    with pytest.raises(InvalidInputError, match=r"filter key 'valid' names episodes \[4\]"):
        write_robomimic([ep], tmp_path / "d.hdf5", filter_keys={"valid": [4]})
    assert list(tmp_path.glob("d.hdf5*")) == []
    with pytest.raises(InvalidInputError, match=r"'obs/x'.*taken"):
        write_robomimic([Episode({"action": np.zeros((3, 2)), "obs/x": np.zeros(3)})], tmp_path / "c.hdf5")
