"""The LfII GP policy as a Skill on the 2-D navigation task, alone and inside a composer."""

from __future__ import annotations

import numpy as np
import pytest

from skillweave.compose import Composer, ComposerConfig, run_activation
from skillweave.core import IdentityEncoder, InvalidInputError, SkillStatus
from skillweave.dynamics import ExplorationSchedule, RetrievalModel, collect_activations
from skillweave.envs.navigation2d import Navigation2DEnv, NavigationTask
from skillweave.interact.demonstrators import ExpertDemonstrator
from skillweave.interact.interventions import InterventionConfig, Strategy
from skillweave.interact.lfii import LfiiConfig, StateMaps, run_lfii
from skillweave.interact.nodes import NodeConfig
from skillweave.interact.policy import GPPolicy, GPPolicyConfig
from skillweave.scoring.oracle import ProgressOracle
from skillweave.skills import LfiiSkill

MAPS = StateMaps(policy_input=lambda o: o[:, :3], node_state=lambda o: o[:, :2])  # (x, y, n_visited)


@pytest.fixture(scope="module")
def trained():
    task = NavigationTask()
    cfg = LfiiConfig(strategy=Strategy.CONDITIONAL_LFII, n_initial=2, n_demos=4,
                     intervention=InterventionConfig(window=10, threshold=0.02, magnitude=1.0, gain=0.25),
                     nodes=NodeConfig(stride=3), policy=GPPolicyConfig(context_dims=1))
    env = Navigation2DEnv(task)
    return env, run_lfii(env, ExpertDemonstrator(task.targets), MAPS, cfg, np.random.default_rng(0)).policy


def _visit(k: int, env, policy) -> LfiiSkill:
    """Visit target k: starts once k targets are visited, ends when k + 1 are (or before acting if so)."""
    return LfiiSkill(f"visit{k}", policy, MAPS, env.observation_space,
                     can_start=lambda s: round(s[2]) == k, termination=lambda s: float(s[2] >= k + 1),
                     done=lambda s: s[2] >= k + 1)


def test_lfii_skill_has_its_own_spaces_and_drives_the_env_to_success(trained):
    env, policy = trained
    skill = LfiiSkill("navigate", policy, MAPS, env.observation_space)
    assert skill.action_space.shape == (2,) and np.isclose(skill.action_space.high[0], 0.1)
    obs, _ = env.reset(seed=7)
    obs, _, terminated, _, info = run_activation(skill, env, obs, np.random.default_rng(0), 400)
    assert terminated and info["success"] and skill.result().status is SkillStatus.SUCCESS
    assert skill.result().steps > 50  # the four targets are ~10 units apart; steps are at most 0.1 long


def test_composer_sequences_lfii_skills_on_navigation(trained):
    env, policy = trained
    skills = [_visit(k, env, policy) for k in range(4)]
    log, _ = collect_activations(env, skills, IdentityEncoder(), range(6), ExplorationSchedule(epsilon=0.0),
                                 max_steps_per_activation=200)
    assert set(log) == {s.name for s in skills}
    for s in skills:
        s.dynamics = RetrievalModel(log[s.name], n_phases=10, k=3)
    composer = Composer(skills, ProgressOracle(0, 4, dim=2), IdentityEncoder(),
                        ComposerConfig(n_samples=3, max_steps_per_activation=200))
    for seed in (100, 101):
        trace = composer.run(env, seed=seed)
        assert trace.success, trace.stop_reason
        assert [r.chosen for r in trace.decisions] == ["visit0", "visit1", "visit2", "visit3"]


def test_unfitted_policy_is_refused(trained):
    env, _ = trained
    with pytest.raises(InvalidInputError, match="fitted"):
        LfiiSkill("x", GPPolicy(), MAPS, env.observation_space)
