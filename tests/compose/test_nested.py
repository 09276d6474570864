"""Shared skill contracts: termination before acting, to_env_action with the state, a Composer as a Skill."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

from skillweave.compose import ComposedSkill, Composer, ComposerConfig, run_activation
from skillweave.core import IdentityEncoder, Skill, SkillStatus
from skillweave.dynamics import ExplorationSchedule, RetrievalModel, collect_activations
from skillweave.scoring.oracle import ProgressOracle
from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import RandomWalkDynamics, make_thesis_skills

N = 10


class GoTo(Skill):
    """Walks right until state ``target``; already there, it ends before acting."""

    def __init__(self, name: str, target: int) -> None:
        super().__init__(name, gym.spaces.Discrete(N + 2), gym.spaces.Discrete(2),
                         RandomWalkDynamics("right", 1.0, N))
        self.target = target
        self.seen: list[int] = []

    def observe(self, s):
        return int(s)

    def act(self, o):
        return 1

    def can_start(self, s):
        return 1 <= int(s) <= N

    def done(self, s):
        return int(s) >= self.target

    def termination(self, s):
        return float(self.done(s))

    def to_env_action(self, action, shared_state):
        self.seen.append(int(shared_state))  # the state the action was chosen in
        return action


class OldStyle(GoTo):
    def to_env_action(self, action):  # the one-argument form of before the state was passed
        return action


def test_done_before_acting_is_a_zero_step_success_without_fault():
    env = RandomWalkEnv(N)
    obs, _ = env.reset(options={"start": 5})
    skill = GoTo("to4", 4)
    obs2, reward, *_ = run_activation(skill, env, obs, np.random.default_rng(0), 50)
    res = skill.result()
    assert (res.status, res.steps, obs2, reward) == (SkillStatus.SUCCESS, 0, 5, 0.0)
    # inside a composer: a zero-step activation is a success, not a fault
    trace = Composer([GoTo("to4", 4), GoTo("to_goal", N + 1)], ProgressOracle(1, N + 1), IdentityEncoder(),
                     ComposerConfig(n_samples=2, stall_cooldown=1)).run(RandomWalkEnv(N), seed=0)
    assert trace.success and not trace.faults
    steps = {(r.chosen, r.outcome.steps) for r in trace.decisions}
    assert ("to_goal", N) in steps or ("to4", 3) in steps


def test_random_walk_skills_keep_their_behaviour():
    # the default done() is False and draws nothing: the thesis controllers act at least once as before
    env = RandomWalkEnv(N)
    skill = make_thesis_skills(N)[0]
    run_activation(skill, env, env.reset(seed=0)[0], np.random.default_rng(3), 200)
    assert skill.result().steps >= 1 and skill.result().status is SkillStatus.SUCCESS


def test_to_env_action_gets_the_state_and_the_old_form_still_works():
    env = RandomWalkEnv(N)
    new = GoTo("new", 4)
    run_activation(new, env, env.reset(seed=0)[0], np.random.default_rng(0), 50)
    assert new.seen == [1, 2, 3]
    old = OldStyle("old", 4)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obs, *_ = run_activation(old, env, env.reset(seed=0)[0], np.random.default_rng(0), 50)
    assert obs == 4 and old.result().steps == 3
    assert any(issubclass(w.category, DeprecationWarning) and "to_env_action" in str(w.message) for w in caught)


def _inner() -> ComposedSkill:
    right, left = make_thesis_skills(N)[0], make_thesis_skills(N)[4]  # right β=0.9, left β=0.5
    inner = Composer([left, right], ProgressOracle(1, 6), IdentityEncoder(), ComposerConfig(n_samples=4))
    return ComposedSkill(inner, "to_middle", termination=lambda s: int(s) >= 6)


def test_composed_skill_runs_inner_activations_and_ends_at_its_goal():
    env = RandomWalkEnv(N)
    cs = _inner()
    obs, *_ = run_activation(cs, env, env.reset(seed=0)[0], np.random.default_rng(0), 200)
    res = cs.result()
    assert res.status is SkillStatus.SUCCESS and obs >= 6
    inner = res.info["inner"]
    assert inner and {a["skill"] for a in inner} <= {"right_b0.9", "left_b0.5"}
    assert sum(a["steps"] for a in inner) == res.steps == obs - 1
    assert all(a["status"] == "success" for a in inner[:-1]) and inner[-1]["status"] in ("success", "interrupted")
    # at its goal when selected: done before acting, 0 steps, no inner activation
    run_activation(cs, env, env.reset(options={"start": 7})[0], np.random.default_rng(0), 200)
    assert (cs.result().status, cs.result().steps, cs.result().info["inner"]) == (SkillStatus.SUCCESS, 0, [])


def test_nested_composition_reaches_the_goal_with_a_learned_model_of_the_composed_skill():
    env = RandomWalkEnv(N)
    cs, other = _inner(), make_thesis_skills(N)[2]  # right β=0.2: a short hop
    skills = [cs, other]
    log, _ = collect_activations(env, skills, IdentityEncoder(), range(20),
                                 ExplorationSchedule(epsilon=1.0, max_activations=6))
    cs.dynamics = RetrievalModel(log["to_middle"], n_phases=10, k=3)  # D_ω learned from its activations
    outer = Composer(skills, ProgressOracle(1, N + 1), IdentityEncoder(), ComposerConfig(n_samples=6))
    for seed in range(3):
        trace = outer.run(env, seed=seed)
        assert trace.success and not trace.faults, trace.stop_reason
        first = trace.decisions[0]
        assert first.chosen == "to_middle" and first.outcome.state_after[0] >= 6
        assert first.outcome.steps >= 5


def test_composed_skill_without_applicable_inner_skill_fails():
    inner = Composer(make_thesis_skills(N)[:1], ProgressOracle(1, 6), IdentityEncoder(), ComposerConfig(n_samples=2))
    cs = ComposedSkill(inner, "never", can_start=lambda s: True)
    cs.composer.skills[0].can_start = lambda s: False  # type: ignore[method-assign]
    env = RandomWalkEnv(N)
    run_activation(cs, env, env.reset(seed=0)[0], np.random.default_rng(0), 50)
    assert cs.result().status is SkillStatus.FAILURE and "no applicable inner skill" in cs.result().message
    with pytest.raises(Exception, match="Composer"):
        ComposedSkill(object(), "bad")  # type: ignore[arg-type]


class KeywordOnly(GoTo):
    def to_env_action(self, action, *, scale=1):  # one positional argument: the old form, keywords aside
        return action * scale


def test_keyword_only_extras_do_not_count_as_the_state_argument():
    env = RandomWalkEnv(N)
    skill = KeywordOnly("kw", 3)
    obs, *_ = run_activation(skill, env, env.reset(seed=0)[0], np.random.default_rng(0), 50)
    assert obs == 3 and skill.result().status is SkillStatus.SUCCESS


def test_run_sequence_records_a_demonstration_episode():
    from skillweave.dynamics import run_sequence

    env = RandomWalkEnv(N)
    skills = [GoTo("to4", 4), GoTo("to_goal", N + 1)]
    ep = run_sequence(env, skills, ["to4", "to4", "to_goal"], IdentityEncoder(), seed=0)
    assert ep["observation.state"][:, 0].tolist() == list(range(1, N + 2))
    assert ep["skill.index"].tolist() == [0] * 3 + [1] * 7 + [-1]
    assert ep.metadata["success"] and [a["steps"] for a in ep.metadata["activations"]] == [3, 0, 7]


def test_composed_skill_applies_the_inner_configs_stall_rule():
    def composed(stall):
        inner = Composer([GoTo("to4", 4), GoTo("to9", 9)], ProgressOracle(1, N + 1), IdentityEncoder(),
                         ComposerConfig(n_samples=2, max_activations=5, stall_cooldown=stall))
        return ComposedSkill(inner, "to9_via", termination=lambda s: int(s) >= 9)

    env = RandomWalkEnv(N)
    stuck = composed(None)  # the tie goes to "to4", which ends before acting at 5 and is chosen again
    run_activation(stuck, env, env.reset(options={"start": 5})[0], np.random.default_rng(0), 100)
    assert stuck.result().status is SkillStatus.TIMEOUT
    assert {a["skill"] for a in stuck.result().info["inner"]} == {"to4"}
    moving = composed(1)  # no progress: "to4" sits out the next inner decision
    obs, *_ = run_activation(moving, env, env.reset(options={"start": 5})[0], np.random.default_rng(0), 100)
    inner = moving.result().info["inner"]
    assert moving.result().status is SkillStatus.SUCCESS and obs == 9
    assert [a["skill"] for a in inner] == ["to4", "to9"] and set(inner[0]["scores"]) == {"to4", "to9"}
