"""The random-walk and StageTask helpers the reproductions are built from: frame recording, the scripted
walker, the oracle composer's summary over seeds, stride transitions, seeds per cell."""

from __future__ import annotations

import numpy as np

from skillweave.compose import ComposerConfig, run_activation
from skillweave.envs.recording import FrameRecorder
from skillweave.scoring.oracle import ProgressOracle
from skillweave.sweep import chunks
from skillweave.tasks.random_walk import RandomWalkEnv, make_thesis_skills, oracle_composer
from skillweave.tasks.random_walk.demonstrator import STATE_KEY, demonstrations
from skillweave.tasks.random_walk.metrics import composed_walks
from skillweave.tasks.stage import StageTaskConfig, StageTaskEnv
from skillweave.tasks.stage.demonstrator import insertion_episodes, transport_paths
from skillweave.tasks.stage.env import NOMINAL_SLOT
from skillweave.tasks.stage.library import skill_start, stride_transitions


def test_frame_recorder_keeps_the_episode_and_restarts_on_reset():
    env = FrameRecorder(RandomWalkEnv(5))
    obs, _ = env.reset(seed=0)
    run_activation(make_thesis_skills(5)[0], env, obs, np.random.default_rng(0), 50)
    walk = [int(f) for f in env.frames]
    assert walk[0] == 1 and (np.abs(np.diff(walk)) == 1).all()
    env.reset(seed=1, options={"start": 3})
    assert env.frames == [3]


def test_walker_demonstrations_end_at_the_goal():
    demos = demonstrations(6, 3, 0.8, np.random.default_rng(0))
    for d in demos:
        s = d[STATE_KEY][:, 0]
        assert s[0] == 1 and s[-1] == 7 and (s[:-1] < 7).all() and (np.abs(np.diff(s)) <= 1).all()


def test_oracle_composer_and_its_summary_are_seeded():
    cfg = ComposerConfig(horizon=10, n_samples=1, max_activations=200, max_steps_per_activation=200)
    a = oracle_composer(19, 0.2, 0.2, 3, cfg).run(RandomWalkEnv(19), seed=3)
    b = oracle_composer(19, 0.2, 0.2, 3, cfg).run(RandomWalkEnv(19), seed=3)
    assert a.sequence == b.sequence and a.success
    s = composed_walks(19, range(5), cfg, lambda k: ProgressOracle(1, 20))
    assert s["n_seeds"] == 5 and s["success_rate"] == 1.0 and s["n_training_seeds"] == 0
    lo, hi = s["success_rate_wilson95"]
    assert lo < 1.0 <= hi and s["median_activations"] >= 1


def test_stride_transitions_stay_put_after_the_end():
    seqs = [np.arange(5.0)[:, None], np.arange(3.0)[:, None] + 10]
    s, s1, idx = stride_transitions(seqs, 2)
    assert s[:, 0].tolist() == [0, 1, 2, 3, 4, 10, 11, 12]
    assert s1[:, 0].tolist() == [2, 3, 4, 4, 4, 12, 12, 12]
    assert idx.tolist() == [2, 3, 4, 4, 4, 7, 7, 7]


def test_stage_data_sets_and_skill_starts():
    cfg = StageTaskConfig(image_size=16)
    rng = np.random.default_rng(0)
    bc = insertion_episodes(cfg, rng, 2)
    assert bc and all(e["action"].shape[1] == 2 and len(e["observation.images.top"]) == len(e) for e in bc)
    for path in transport_paths(cfg, rng, 2):
        assert path.shape[1] == 2 and np.allclose(path[-1], NOMINAL_SLOT)
    env = StageTaskEnv(cfg)
    start = skill_start("cnn_insert", env, rng, 1)
    assert start["held"] and np.abs(np.asarray(start["block"]) - NOMINAL_SLOT).max() <= 0.06
    assert not skill_start("planner_reach", env, rng, 1)["held"]


def test_chunks_split_seeds_into_at_most_n_cells():
    assert chunks(list(range(10)), 3) == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    assert chunks([], 4) == [] and chunks([1], 8) == [[1]]
