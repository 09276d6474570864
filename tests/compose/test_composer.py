"""The Eq. 10 composer: selection, lifecycle, faults, ties, bad input, mixed vector/image skills."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from skillweave.compose import Composer, ComposerConfig, NoApplicableSkillError, Trace, plot_trace
from skillweave.core import IdentityEncoder, InvalidInputError, KeyEncoder, Skill, SkillSpaceError, SkillStatus
from skillweave.scoring.oracle import ProgressOracle
from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import make_thesis_skills


def rw_composer(n: int = 19, **cfg) -> Composer:
    return Composer(make_thesis_skills(n), ProgressOracle(1, n + 1), IdentityEncoder(), ComposerConfig(**cfg))


def test_decide_prefers_furthest_predicted_progress():
    c = rw_composer(n_samples=64)
    dec = c.decide(1, np.random.default_rng(0))
    # Expected 10-step progress: β=0.9 → ~6.5 states, β=0.5 → 2, β=0.2 → 1.25, random ~1, left 0.
    assert dec.chosen == "right_b0.9"
    s = dec.scores
    assert s["right_b0.9"] > s["right_b0.5"] > s["right_b0.2"] > s["left_b0.5"]
    assert dec.predicted["right_b0.9"].shape == (64, 10, 1)


def test_run_reaches_goal_and_traces_every_decision(tmp_path):
    trace = rw_composer(n_samples=8).run(RandomWalkEnv(19), seed=3)
    assert trace.success and trace.stop_reason == "goal reached"
    assert 1 <= trace.n_activations <= 10
    for d in trace.decisions:
        assert set(d.scores) == set(trace.skills)
        assert d.outcome is not None and d.outcome.status in ("success", "timeout")
    assert trace.decisions[-1].outcome.state_after == [20.0]
    path = tmp_path / "t.json"
    trace.to_json(path)
    back = Trace.load(path)
    assert back.sequence == trace.sequence and back.n_activations == trace.n_activations
    png = plot_trace(back, tmp_path / "t.png")
    assert png.stat().st_size > 5000


def test_same_seed_same_trace():
    a = rw_composer(n_samples=4).run(RandomWalkEnv(19), seed=11)
    b = rw_composer(n_samples=4).run(RandomWalkEnv(19), seed=11)
    for t in (a, b):  # wall-clock decision times are the one thing allowed to differ
        assert all(d.decide_ms > 0 for d in t.decisions)
        for d in t.decisions:
            d.decide_ms = 0.0
    assert a.to_json() == b.to_json()


class _ConstDynamics:
    def __init__(self, value: float) -> None:
        self.value = value

    def sample(self, states, n_steps, n_samples, rng):
        return np.full((states.shape[0], n_samples, n_steps, states.shape[1]), self.value)


class _Step(Skill):
    """Moves right; optional failure modes for the fault tests."""

    def __init__(self, name, n=19, pred=5.0, mode="ok", applicable=True):
        super().__init__(name, gym.spaces.Discrete(n + 2), gym.spaces.Discrete(2), _ConstDynamics(pred))
        self.mode, self.applicable = mode, applicable

    def observe(self, s):
        return int(s)

    def act(self, o):
        if self.mode == "raise":
            raise RuntimeError("gripper driver crashed")
        if self.mode == "nan":
            return np.nan
        if self.mode == "bad_action":
            return 7
        return 1

    def can_start(self, s):
        return self.applicable

    def termination(self, s):
        return 1.0


def test_tie_goes_to_first_listed_skill():
    skills = [_Step("b", pred=5.0), _Step("a", pred=5.0)]
    c = Composer(skills, ProgressOracle(1, 20), IdentityEncoder(), ComposerConfig(n_samples=2))
    assert c.decide(1, np.random.default_rng(0)).chosen == "b"


@pytest.mark.parametrize("mode", ["raise", "nan", "bad_action"])
def test_faulty_skill_is_recorded_and_composer_continues(mode):
    skills = [_Step("faulty", pred=15.0, mode=mode), _Step("steady", pred=3.0)]
    c = Composer(skills, ProgressOracle(1, 20), IdentityEncoder(),
                 ComposerConfig(n_samples=2, max_activations=60, fault_cooldown=None))
    trace = c.run(RandomWalkEnv(19), seed=0)
    assert trace.success
    assert trace.decisions[0].chosen == "faulty"
    assert trace.decisions[0].outcome.status == "failure"
    assert trace.faults and trace.faults[0]["skill"] == "faulty"
    assert all(d.chosen == "steady" for d in trace.decisions[1:])
    assert trace.decisions[1].errors["faulty"] == "excluded after a fault"


def test_fault_cooldown_lets_a_skill_back_in():
    skills = [_Step("faulty", pred=15.0, mode="raise"), _Step("steady", pred=3.0)]
    c = Composer(skills, ProgressOracle(1, 20), IdentityEncoder(),
                 ComposerConfig(n_samples=2, max_activations=5, fault_cooldown=1))
    trace = c.run(RandomWalkEnv(19), seed=0)
    assert [d.chosen for d in trace.decisions[:3]] == ["faulty", "steady", "faulty"]


def test_no_applicable_skill_error_or_stop():
    skills = [_Step("a", applicable=False)]
    with pytest.raises(NoApplicableSkillError, match="no applicable skill"):
        Composer(skills, ProgressOracle(1, 20), IdentityEncoder()).run(RandomWalkEnv(19), seed=0)
    trace = Composer(skills, ProgressOracle(1, 20), IdentityEncoder(),
                     ComposerConfig(no_applicable="stop")).run(RandomWalkEnv(19), seed=0)
    assert not trace.success and trace.stop_reason == "no applicable skill"


def test_nan_dynamics_prediction_excludes_that_skill():
    skills = [_Step("broken", pred=np.nan), _Step("fine", pred=4.0)]
    c = Composer(skills, ProgressOracle(1, 20), IdentityEncoder(), ComposerConfig(n_samples=2))
    dec = c.decide(1, np.random.default_rng(0))
    assert dec.chosen == "fine" and dec.scores["broken"] is None
    assert "NaN" in dec.errors["broken"]


def test_bad_inputs_get_clear_errors():
    with pytest.raises(InvalidInputError, match="unique"):
        Composer([_Step("a"), _Step("a")], ProgressOracle(1, 20), IdentityEncoder())
    with pytest.raises(InvalidInputError, match="at least one skill"):
        Composer([], ProgressOracle(1, 20), IdentityEncoder())
    c = Composer([_Step("a")], ProgressOracle(1, 20), IdentityEncoder())
    with pytest.raises(InvalidInputError, match="non-finite"):
        c.decide(np.nan, np.random.default_rng(0))
    with pytest.raises(ValueError, match="horizon"):
        ComposerConfig(horizon=0)


def test_skill_whose_observe_mismatches_its_space_is_rejected():
    class WrongObserve(_Step):
        def observe(self, s):
            return np.zeros(3)  # declared Discrete, returns a vector

    c = Composer([WrongObserve("w")], ProgressOracle(1, 20), IdentityEncoder())
    with pytest.raises(SkillSpaceError, match="observation_space"):
        c.run(RandomWalkEnv(19), seed=0)


def test_dynamics_of_wrong_dimension_is_rejected():
    class Wide(_ConstDynamics):
        def sample(self, states, n_steps, n_samples, rng):
            return np.zeros((states.shape[0], n_samples, n_steps, 3))

    s = _Step("a")
    s.dynamics = Wide(0.0)
    c = Composer([s], ProgressOracle(1, 20), IdentityEncoder())
    with pytest.raises(InvalidInputError, match="planning states of the encoder's dimension"):
        c.decide(1, np.random.default_rng(0))


# -- a vector-space skill and an image-space skill in one composer ---------------------------------------
class ReachEnv(gym.Env):
    """A point on a line rendered as a 16x16 image; the goal is x >= 1."""

    def __init__(self):
        self.observation_space = gym.spaces.Dict({
            "state": gym.spaces.Box(-2, 2, (1,), np.float32),
            "image": gym.spaces.Box(0, 255, (16, 16, 3), np.uint8),
        })
        self.action_space = gym.spaces.Box(-0.2, 0.2, (1,), np.float32)
        self.x = 0.0

    def _obs(self):
        img = np.zeros((16, 16, 3), np.uint8)
        col = int(np.clip((self.x + 2) / 4 * 15, 0, 15))
        img[:, col] = 255
        return {"state": np.array([self.x], np.float32), "image": img}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = -1.0
        return self._obs(), {}

    def step(self, a):
        self.x = float(np.clip(self.x + float(np.asarray(a).reshape(-1)[0]), -2, 2))
        done = self.x >= 1.0
        return self._obs(), float(done), done, False, {"success": done}


class LinearDynamics:
    def __init__(self, velocity, lo, hi):
        self.v, self.lo, self.hi = velocity, lo, hi

    def sample(self, states, n_steps, n_samples, rng):
        steps = np.arange(1, n_steps + 1)[None, None, :, None]
        x = states[:, None, None, :] + self.v * steps + 0.01 * rng.standard_normal(
            (states.shape[0], n_samples, n_steps, 1))
        return np.clip(x, self.lo, self.hi)


class VectorSkill(Skill):
    """Acts on the state vector; may start only left of 0."""

    def __init__(self):
        super().__init__("vector_reach", gym.spaces.Box(-2, 2, (1,), np.float32),
                         gym.spaces.Box(-0.2, 0.2, (1,), np.float32), LinearDynamics(0.1, -2, 0.2))

    def observe(self, s):
        return s["state"]

    def act(self, o):
        return np.array([0.1], np.float32)

    def can_start(self, s):
        return float(s["state"][0]) < 0.0

    def termination(self, s):
        return float(s["state"][0] >= 0.2)


class ImageSkill(Skill):
    """Acts on pixels: steps towards the bright column's right side."""

    def __init__(self):
        super().__init__("image_push", gym.spaces.Box(0, 255, (16, 16, 3), np.uint8),
                         gym.spaces.Discrete(3), LinearDynamics(0.15, -2, 2))

    def observe(self, s):
        return s["image"]

    def act(self, o):
        col = int(np.argmax(o[0, :, 0]))
        return 2 if col < 15 else 1  # 0 back, 1 stay, 2 forward

    def to_env_action(self, a):
        return np.array([(int(a) - 1) * 0.15], np.float32)

    def can_start(self, s):
        return float(s["state"][0]) >= 0.0

    def termination(self, s):
        return float(s["state"][0] >= 1.0)


def test_vector_and_image_skills_compose():
    skills = [ImageSkill(), VectorSkill()]
    c = Composer(skills, ProgressOracle(-1.0, 1.0), KeyEncoder("state"), ComposerConfig(horizon=5, n_samples=4))
    trace = c.run(ReachEnv(), seed=0)
    assert trace.success
    assert trace.sequence[0] == "vector_reach" and trace.sequence[-1] == "image_push"
    assert trace.decisions[0].applicable == {"image_push": False, "vector_reach": True}


def test_skill_lifecycle_result():
    s = make_thesis_skills(19)[0]
    s.on_selected(1, np.random.default_rng(0))
    assert s.step(1) == 1
    res = s.result()
    assert res.status is SkillStatus.RUNNING and res.steps == 1
    s.finish(SkillStatus.SUCCESS)
    assert s.result().status is SkillStatus.SUCCESS


def test_fault_backoff_benches_a_repeat_offender_longer():
    skills = [_Step("faulty", pred=15.0, mode="raise"), _Step("steady", pred=3.0)]
    c = Composer(skills, ProgressOracle(1, 20), IdentityEncoder(),
                 ComposerConfig(n_samples=2, max_activations=9, fault_cooldown=1, fault_backoff=2.0))
    trace = c.run(RandomWalkEnv(19), seed=0)
    chosen = [d.chosen for d in trace.decisions]
    # faults at decisions 0, 2 and 5: benched for 1, then 2, then 4 decisions
    assert [i for i, n in enumerate(chosen) if n == "faulty"] == [0, 2, 5]
