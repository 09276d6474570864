import gymnasium as gym
import numpy as np
import pytest

from skillweave.compose.shield import SafetyShield, ShieldConfig
from skillweave.core.skill import Skill, SkillStatus
from skillweave.core.validation import InvalidInputError


class _Jump(Skill):
    """Moves joint 0 by `step` each tick."""

    def __init__(self, step):
        super().__init__("jump", gym.spaces.Box(-10, 10, (2,)), gym.spaces.Box(-10, 10, (2,)))
        self.stepsize = step

    def observe(self, s):
        return np.asarray(s, np.float32)

    def act(self, o):
        return np.array([o[0] + self.stepsize * (self._steps + 1), o[1]])

    def can_start(self, s):
        return True

    def termination(self, s):
        return 0.0


CFG = ShieldConfig(q_low=(-1.0, -1.0), q_high=(1.0, 1.0), v_max=(1.0, 1.0), dt=0.1, margin=0.0)


def test_safe_commands_pass_through():
    sh = SafetyShield(_Jump(0.05), CFG, lambda s: np.asarray(s))
    sh.on_selected(np.zeros(2), np.random.default_rng(0))
    a = sh.step(np.zeros(2))
    np.testing.assert_allclose(a, [0.05, 0.0])
    assert sh.result().status is SkillStatus.RUNNING and not sh.events


def test_velocity_violation_stops_and_records():
    sh = SafetyShield(_Jump(0.5), CFG, lambda s: np.asarray(s))  # 0.5 rad in 0.1 s = 5 rad/s
    sh.on_selected(np.zeros(2), np.random.default_rng(0))
    a = sh.step(np.zeros(2))
    np.testing.assert_allclose(a, [0.0, 0.0])  # held, not executed
    assert sh.result().status is SkillStatus.VIOLATION
    assert sh.events and sh.events[0]["kind"] == "velocity" and sh.events[0]["joint"] == 0
    assert sh.pterm(np.zeros(2)) == 1.0


def test_position_violation():
    sh = SafetyShield(_Jump(0.05), CFG, lambda s: np.asarray(s))
    sh.on_selected(np.array([0.98, 0.0]), np.random.default_rng(0))
    sh.step(np.array([0.98, 0.0]))
    assert sh.result().status is SkillStatus.VIOLATION and sh.events[0]["kind"] == "position"


def test_bad_config():
    with pytest.raises(InvalidInputError):
        ShieldConfig(q_low=(0.0,), q_high=(1.0, 2.0), v_max=(1.0,))
