"""The composer on the gear task: a gear dropped mid-move is recorded and pick-up is re-selected."""

import dataclasses
from pathlib import Path

import numpy as np

from skillweave.compose import Composer, ComposerConfig
from skillweave.experiments.gear_assembly import Config, make_config, model_paths
from skillweave.tasks.gear.env import TABLE_Z, GearAssemblyConfig, GearAssemblyEnv
from skillweave.tasks.gear.kinematics import GearKinematics, GearSkillConfig
from skillweave.tasks.gear.library import mp_skill
from skillweave.tasks.gear.metrics import holding, seated
from skillweave.tasks.gear.training import member_path


class _Features:
    """Planning state [held, gear height, gear-peg distance, seated] (analytic, for this test)."""

    def encode(self, obs):
        g, p = obs["gear_pose"][:3], obs["peg_pose"][:3]
        return np.array([float(holding(obs)), g[2] - TABLE_Z, np.linalg.norm(g[:2] - p[:2]), float(seated(obs))])


class _Progress:
    def score(self, s):
        s = np.atleast_2d(s)
        return np.clip(0.3 * s[:, 0] + 0.3 * np.exp(-s[:, 2] / 0.05) * s[:, 0] + 0.4 * s[:, 3], 0, 1)


class _Towards:
    """Analytic D_ω: moves the state linearly to the skill's nominal outcome."""

    def __init__(self, target):
        self.target = np.asarray(target, float)

    def sample(self, states, n_steps, n_samples, rng):
        a = np.linspace(1 / n_steps, 1, n_steps)[None, None, :, None]
        s = states[:, None, None, :]
        return np.broadcast_to(s + (self.target - s) * a, (len(states), n_samples, n_steps, states.shape[1])).copy()


class _DropDuringMove:
    """Opens the gripper for a while once the held gear has been carried 8 cm (inside the move; once)."""

    def __init__(self, env):
        self.env, self.unwrapped = env, env
        self.grasped_at, self.open_left, self.dropped = None, 0, False

    def reset(self, **kw):
        return self.env.reset(**kw)

    def step(self, action):
        a = np.array(action, float)
        if not self.dropped and self.env.gear_in_hand() and self.env.gear_pos()[2] > TABLE_Z + 0.03:
            if self.grasped_at is None:
                self.grasped_at = self.env.gear_pos()[:2]
            if np.linalg.norm(self.env.gear_pos()[:2] - self.grasped_at) > 0.08:
                self.open_left, self.dropped = 25, True
        if self.open_left > 0:
            a[7] = -1.0
            self.open_left -= 1
        return self.env.step(a)


def test_dropped_gear_mid_move_reselects_pick_up():
    env = GearAssemblyEnv(GearAssemblyConfig(render=False))
    kin, cfg = GearKinematics(), GearSkillConfig()
    skills = [
        mp_skill("MP_pick", "pick", kin, cfg, dynamics=_Towards([1, 0.13, 0.3, 0])),
        mp_skill("MP_move", "move", kin, cfg, dynamics=_Towards([1, 0.06, 0.0, 0])),
        mp_skill("MP_insert", "insert", kin, cfg, dynamics=_Towards([1, 0.0, 0.0, 1])),
    ]
    composer = Composer(skills, _Progress(), _Features(),
                        ComposerConfig(horizon=10, n_samples=2, max_activations=3, no_applicable="stop"))
    wrapped = _DropDuringMove(env)
    trace = composer.run(wrapped, seed=3)
    chosen = [d.chosen for d in trace.decisions]
    assert wrapped.dropped
    assert chosen[:3] == ["MP_pick", "MP_move", "MP_pick"], chosen
    assert trace.faults and trace.faults[0]["skill"] == "MP_move" and "dropped" in trace.faults[0]["message"]


def test_retrieval_keeps_failure_modes_and_weighs_neighbours_equally():
    from skillweave.dynamics.activations import Activations
    from skillweave.dynamics.retrieval import RetrievalModel

    # 7 of 10 recorded activations reach 1, 3 stall at 0.2: the failures must survive into the prediction
    ok = [np.column_stack([np.linspace(0, 1, 21), np.full(21, i * 1e-3)]) for i in range(7)]
    bad = [np.column_stack([np.linspace(0, 0.2, 21), np.full(21, (7 + i) * 1e-3)]) for i in range(3)]
    dyn = RetrievalModel(Activations(ok + bad, np.r_[np.zeros(7), np.ones(3)]), n_phases=10, k=10)
    paths = dyn.sample(np.zeros((4, 2)), 10, 10, np.random.default_rng(0))
    ends = paths[:, :, -1, 0]
    # stratified: 10 samples over 10 neighbours take each recorded activation once, from every state
    np.testing.assert_allclose(np.sort(ends, axis=1), np.sort(np.r_[np.full(3, 0.2), np.ones(7)])[None].repeat(4, 0))
    # a chained one-step model would mix them; the expected end (what Eq. 10 scores) is exactly 0.76
    np.testing.assert_allclose(ends.mean(1), 0.76)
    assert np.all(np.diff(paths[..., 0], axis=2) >= 0)  # along the recordings
    np.testing.assert_allclose(dyn.status_probs(np.zeros((1, 2)))[0], [0.7, 0.3, 0.0])


def test_training_seeds_key_every_artifact_and_stream():
    base = make_config(False, None)
    other = dataclasses.replace(base, train_seed=1)
    p, q = model_paths(base, Path("m")), model_paths(other, Path("m"))
    assert all(p[k] != q[k] for k in ("demos", "vae_head", "cnn_insert_small", "dmp_pick", "dynamics", "gse_head"))
    assert base.seed(base.demo_seed0, 3) == base.demo_seed0 + 3 and other.seed(other.demo_seed0, 3) != base.seed(
        base.demo_seed0, 3)
    assert set(base.eval_seeds()).isdisjoint(base.design_seeds)  # evaluation seeds are not the design seeds


def test_quick_is_the_same_models_and_code_path():
    quick, full = make_config(True, None), make_config(False, None)
    # --quick trains and reads the same models (it only leaves out Table 1's deep heads)
    pq, pf = model_paths(quick, Path("m")), model_paths(full, Path("m"))
    assert pq.items() <= pf.items() and quick.trials < full.trials
    assert set(pf) - set(pq) == {"cnn_insert_resnet18", "cnn_insert_resnet50"}
    changed = make_config(False, None)
    changed.cnn_epochs = {**changed.cnn_epochs, "insert": 1}
    p, q = model_paths(full, Path("m")), model_paths(changed, Path("m"))
    assert p["cnn_insert_small"] != q["cnn_insert_small"] and p["dynamics"] != q["dynamics"]
    assert p["demos"] == q["demos"] and p["vae_head"] == q["vae_head"]  # upstream artifacts are reused
    assert make_config(True, 3).trials == 3


def test_insert_action_settings_key_the_insert_models():
    import pytest

    from skillweave.core.validation import InvalidInputError
    from skillweave.experiments.gear_assembly import Config

    base = make_config(False, None)
    p = model_paths(base, Path("m"))
    for change in ({"insert_action": "joint" if base.insert_action == "cartesian" else "cartesian"},
                   {"cnn_min_log_scale": {**base.cnn_min_log_scale, "insert": base.cnn_min_log_scale["insert"] + 1}}):
        q = model_paths(dataclasses.replace(base, **change), Path("m"))
        assert q["cnn_insert_small"] != p["cnn_insert_small"] and q["cnn_insert_resnet18"] != p["cnn_insert_resnet18"]
        assert q["cnn_move_small"] == p["cnn_move_small"] and q["vae_wrist"] == p["vae_wrist"]
        assert q["dynamics"] != p["dynamics"] and q["gse_wrist"] != p["gse_wrist"]
    with pytest.raises(InvalidInputError, match="insert_action"):
        Config(insert_action="polar")


def test_ensemble_members_key_only_the_small_cnn_and_have_their_own_folders():
    base = Config()
    p = model_paths(base, Path("/m"))
    one = model_paths(dataclasses.replace(base, cnn_members={**base.cnn_members, "insert": 1}), Path("/m"))
    assert one["cnn_insert_small"] != p["cnn_insert_small"]
    assert one["cnn_insert_resnet18"] == p["cnn_insert_resnet18"] and one["cnn_move_small"] == p["cnn_move_small"]
    assert member_path(p["cnn_insert_small"], 2) == Path(f"{p['cnn_insert_small']}-member2")
