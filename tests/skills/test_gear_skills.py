import numpy as np
import pytest

from skillweave.compose.composer import run_activation
from skillweave.skills.dmp import DMPConfig, DMPModel
from skillweave.tasks.gear.demonstrator import mp_reference
from skillweave.tasks.gear.env import GearAssemblyConfig, GearAssemblyEnv
from skillweave.tasks.gear.kinematics import GearKinematics, GearSkillConfig
from skillweave.tasks.gear.library import (
    cartesian_labels,
    cartesian_to_env,
    delta_to_env,
    dmp_skill,
    initiation,
    mp_skill,
)
from skillweave.tasks.gear.metrics import subtask_success


@pytest.fixture(scope="module")
def world():
    env = GearAssemblyEnv(GearAssemblyConfig(render=False))
    return env, GearKinematics(), GearSkillConfig()


def test_initiation_sets_at_the_start(world):
    env, _, cfg = world
    obs, _ = env.reset(seed=0)
    assert initiation("pick", cfg)(obs)
    assert not initiation("move", cfg)(obs)
    assert not initiation("insert", cfg)(obs)


def test_mp_pick_then_move(world):
    env, kin, cfg = world
    obs, _ = env.reset(seed=2)
    rng = np.random.default_rng(0)
    pick = mp_skill("MP_pick", "pick", kin, cfg)
    obs, *_ = run_activation(pick, env, obs, rng, 300)
    assert pick.result().status.value == "success" and subtask_success("pick", obs)
    assert initiation("move", cfg)(obs) and not initiation("pick", cfg)(obs)
    move = mp_skill("MP_move", "move", kin, cfg)
    obs, *_ = run_activation(move, env, obs, rng, 300)
    assert subtask_success("move", obs) and initiation("insert", cfg)(obs)


def test_dmp_pick_learned_from_mp(world):
    env, kin, cfg = world
    refs = []
    for seed in (5, 6):
        obs, _ = env.reset(seed=seed)
        refs.append(mp_reference(kin, "pick", obs, cfg))
    T = int(np.median([len(r) for r in refs]))
    dmp = DMPModel(7, DMPConfig(execution_time=(T - 1) * 0.05, dt=0.05, n_weights_per_dim=15)).fit(refs)
    obs, _ = env.reset(seed=7)
    sk = dmp_skill("DMP_pick", "pick", kin, cfg, dmp)
    obs, *_ = run_activation(sk, env, obs, np.random.default_rng(0), 300)
    assert subtask_success("pick", obs)


def test_delta_to_env():
    obs = {"observation.state": np.arange(16, dtype=np.float32)}
    a = delta_to_env(np.r_[np.full(7, 0.1), 3.0], obs)
    np.testing.assert_allclose(a[:7], np.arange(7) + 0.1)
    assert a[7] == 1.0


def test_cartesian_action_roundtrips_through_ik(world):
    """A Δ grip-site action maps to joint targets that move the grip site by it, and back to the same label."""
    env, kin, _ = world
    obs, _ = env.reset(seed=0)
    q = np.asarray(obs["observation.state"][:7], np.float64)
    step = np.array([0.002, -0.001, -0.004])
    a = cartesian_to_env(kin)(np.r_[step, 5.0], obs)
    assert a.shape == (8,) and a[7] == 1.0
    label = cartesian_labels(kin, obs["observation.state"][None], np.r_[a[:7] - q, 1.0][None])
    np.testing.assert_allclose(label[0, :3], step, atol=2e-4)
    assert label[0, 3] == 1.0


def test_open_loop_insert_needs_a_centred_grasp_and_the_expert_corrects(world):
    """0.5 mm clearance and a 1 mm chamfer: MP's open-loop insert is blocked by a 6-7 mm grasp offset
    (seed 6), the expert's visually corrected insert seats the same grasp."""
    from skillweave.tasks.gear.demonstrator import expert_insert_action
    from skillweave.tasks.gear.metrics import seated

    env, kin, cfg = world
    rng = np.random.default_rng(0)
    for kind in ("mp", "expert"):
        obs, _ = env.reset(seed=6)
        for task in ("pick", "move"):
            obs, *_ = run_activation(mp_skill(task, task, kin, cfg), env, obs, rng, 300)
        assert abs(env.grasp_offset()[0]) > 0.004
        if kind == "mp":
            sk = mp_skill("MP_insert", "insert", kin, cfg)
            obs, *_ = run_activation(sk, env, obs, rng, 300)
            assert not env.inserted() and "guarded move stopped" in sk.result().message
        else:
            for _ in range(45):
                if seated(obs):
                    break
                obs, *_ = env.step(expert_insert_action(kin, obs, cfg, rng))
            assert env.inserted()
