"""Composer faults: no false 'goal reached', inf actions rejected, and a fault never loses the trace."""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from skillweave.compose import Composer, ComposerConfig, NoApplicableSkillError, Trace
from skillweave.compose.baselines import SMDPQLearner, run_fixed_policy
from skillweave.core import IdentityEncoder, InvalidInputError, Skill
from skillweave.scoring.oracle import ProgressOracle
from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import make_thesis_skills


class _WalkWithoutSuccessKey(RandomWalkEnv):
    """Sutton's walk with the terminal failure state 0, reporting no ``info["success"]``."""

    def __init__(self) -> None:
        super().__init__(5, left_terminal=True)

    def step(self, action: Any) -> tuple[int, float, bool, bool, dict]:
        obs, r, terminated, truncated, _ = super().step(action)
        return obs, r, terminated, truncated, {}


class _LeftOnly(RandomWalkEnv):
    """Every action moves left: from state 1 the walk falls into the failure state 0 at once."""

    def __init__(self, report_success: bool) -> None:
        super().__init__(5, left_terminal=True)
        self.report_success = report_success

    def step(self, action: Any) -> tuple[int, float, bool, bool, dict]:
        obs, r, terminated, truncated, info = super().step(0)
        return obs, r, terminated, truncated, (info if self.report_success else {})


def _composer(n: int = 5, **cfg: Any) -> Composer:
    return Composer(make_thesis_skills(n), ProgressOracle(1, n + 1), IdentityEncoder(),
                    ComposerConfig(n_samples=2, **cfg))


def test_termination_without_success_key_is_not_goal_reached():
    trace = _composer().run(_LeftOnly(report_success=False), seed=0)
    assert trace.decisions[-1].outcome.state_after == [0.0]  # the walk fell off the left end
    assert trace.success is False
    assert trace.stop_reason == "environment terminated (success unknown)"
    assert trace.decisions[-1].outcome.status == "failure"
    assert "success unknown" in trace.decisions[-1].outcome.message


def test_termination_with_success_false_is_a_failure():
    trace = _composer().run(_LeftOnly(report_success=True), seed=0)
    assert not trace.success and trace.stop_reason == "environment terminated (failure)"


def test_reaching_the_goal_without_success_key_is_unknown_not_success():
    # Even the goal state counts only if the env says so: the rule is about info, not about luck.
    trace = _composer().run(_WalkWithoutSuccessKey(), seed=0)
    assert trace.stop_reason == "environment terminated (success unknown)" and not trace.success


class _Push(gym.Env):
    """A 1-D point pushed by a Box action; its observation can be poisoned with NaN after ``nan_after`` steps."""

    def __init__(self, nan_after: int | None = None, raise_after: int | None = None) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)
        self.action_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)
        self.nan_after, self.raise_after = nan_after, raise_after

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.x, self.t = 0.0, 0
        return np.array([self.x]), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        if self.raise_after is not None and self.t > self.raise_after:
            raise RuntimeError("simulator diverged")
        self.x += float(np.asarray(action).reshape(-1)[0])
        obs = np.array([np.nan if self.nan_after is not None and self.t > self.nan_after else self.x])
        done = self.x >= 10.0
        return obs, float(done), done, False, {"success": done}


class _Const:
    def __init__(self, v: float) -> None:
        self.v = v

    def sample(self, states: np.ndarray, n_steps: int, n_samples: int, rng: np.random.Generator) -> np.ndarray:
        return np.full((states.shape[0], n_samples, n_steps, states.shape[1]), self.v)


class _PushSkill(Skill):
    """Pushes by ``push`` for ``steps`` ticks per activation."""

    def __init__(self, name: str, push: float, pred: float, steps: int = 2) -> None:
        box = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)
        super().__init__(name, box, box, _Const(pred))
        self.push, self.steps = push, steps

    def observe(self, s: Any) -> np.ndarray:
        return np.asarray(s, dtype=np.float64)

    def act(self, o: np.ndarray) -> np.ndarray:
        return np.array([self.push])

    def can_start(self, s: Any) -> bool:
        return True

    def termination(self, s: Any) -> float:
        return 1.0 if self._steps >= self.steps else 0.0


class _Progress:
    def score(self, states: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(states)[:, 0] / 10.0, 0.0, 1.0)


@pytest.mark.parametrize("bad", [np.inf, -np.inf, np.nan])
def test_non_finite_actions_fail_the_skill_like_nan(bad):
    skills = [_PushSkill("wild", push=bad, pred=9.0), _PushSkill("steady", push=1.0, pred=1.0)]
    c = Composer(skills, _Progress(), IdentityEncoder(),
                 ComposerConfig(n_samples=2, max_activations=20, fault_cooldown=None))
    trace = c.run(_Push(), seed=0)
    first = trace.decisions[0]
    assert first.chosen == "wild" and first.outcome.status == "failure"
    assert "non-finite" in first.outcome.message and first.outcome.steps == 0
    assert first.outcome.state_after == [0.0]  # the inf never reached the environment
    assert trace.success and set(trace.sequence[1:]) == {"steady"}


def _fault_trace(c: Composer, env: gym.Env, exc: type[BaseException], match: str) -> Trace:
    with pytest.raises(exc, match=match) as info:
        c.run(env, seed=0)
    trace = info.value.trace
    assert isinstance(trace, Trace)
    assert trace.stop_reason.startswith("fault: ") and not trace.success
    assert trace.faults[-1]["status"] == "error"
    assert any("exc.trace" in n for n in info.value.__notes__)
    Trace.from_dict(json.loads(trace.to_json()))  # the partial trace still serialises
    return trace


def test_nan_observation_mid_episode_keeps_the_trace():
    c = Composer([_PushSkill("p", push=1.0, pred=2.0)], _Progress(), IdentityEncoder(), ComposerConfig(n_samples=2))
    trace = _fault_trace(c, _Push(nan_after=5), InvalidInputError, "non-finite")
    # activations 0 and 1 (4 steps) finished before the poisoned step 6, which was in activation 2
    assert [d.outcome.steps for d in trace.decisions[:2]] == [2, 2]
    assert trace.decisions[2].outcome is None
    assert trace.faults[-1]["decision"] == 2 and trace.faults[-1]["skill"] == "p"


def test_raising_env_step_keeps_the_trace():
    c = Composer([_PushSkill("p", push=1.0, pred=2.0)], _Progress(), IdentityEncoder(), ComposerConfig(n_samples=2))
    trace = _fault_trace(c, _Push(raise_after=3), RuntimeError, "simulator diverged")
    assert trace.n_activations == 1 and trace.decisions[0].outcome.state_after == [2.0]
    assert trace.faults[-1] == {"decision": 1, "skill": "p", "status": "error",
                                "message": "RuntimeError: simulator diverged"}


def test_raising_scorer_keeps_the_trace():
    class _Flaky(_Progress):
        calls = 0

        def score(self, states: np.ndarray) -> np.ndarray:
            self.calls += 1
            if self.calls == 3:
                raise ValueError("GSE weights went missing")
            return super().score(states)

    c = Composer([_PushSkill("p", push=1.0, pred=2.0)], _Flaky(), IdentityEncoder(), ComposerConfig(n_samples=2))
    trace = _fault_trace(c, _Push(), ValueError, "GSE weights")
    assert trace.n_activations == 2 and len(trace.decisions) == 2
    assert trace.faults[-1]["decision"] == 2 and trace.faults[-1]["skill"] is None


def test_no_applicable_skill_error_carries_the_trace():
    class _Never(_PushSkill):
        def can_start(self, s: Any) -> bool:
            return False

    c = Composer([_Never("n", push=1.0, pred=1.0)], _Progress(), IdentityEncoder(), ComposerConfig(n_samples=2))
    trace = _fault_trace(c, _Push(), NoApplicableSkillError, "no applicable skill")
    assert len(trace.decisions) == 1 and trace.decisions[0].chosen is None


@pytest.mark.parametrize("report_success", [False, True])
def test_baselines_do_not_count_a_silent_termination_as_success(report_success):
    env = _LeftOnly(report_success=report_success)
    stats = run_fixed_policy(env, make_thesis_skills(5), lambda s, rng: 0, seed=0,
                             max_activations=5, max_steps_per_activation=10)
    assert stats.activations == 1 and stats.success is False
    learner = SMDPQLearner(7, make_thesis_skills(5))
    assert learner.train_episode(_LeftOnly(report_success=report_success), seed=0).success is False
    # and the real goal still counts: the walk's own info["success"] is read
    assert run_fixed_policy(RandomWalkEnv(5), make_thesis_skills(5), lambda s, rng: 0, seed=0,
                            max_activations=50, max_steps_per_activation=200).success
