"""Safety shield (thesis Table 2 "*"): joint position and velocity limits around any skill.

:class:`SafetyShield` wraps a skill whose environment actions are joint position targets (first
``n_joints`` entries). Before an action reaches the environment it checks the targets against the joint
limits (less a margin) and the commanded joint velocity — the change of the target since the previous
command (since the measured joints for the first command), over dt — against the velocity limits. A
violating command is not executed: the shield holds the current joints, ends the activation with
``SkillStatus.VIOLATION`` and appends an event to :attr:`events`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from skillweave.core.skill import Skill, SkillResult, SkillStatus
from skillweave.core.validation import InvalidInputError


@dataclass(frozen=True)
class ShieldConfig:
    """Limits enforced by the shield.

    Args:
        q_low / q_high: joint position limits (rad), shape (n_joints,).
        v_max: joint velocity limits (rad/s), shape (n_joints,).
        dt: control period (s) over which a target jump counts as velocity.
        margin: distance (rad) kept from the position limits.
    """

    q_low: tuple[float, ...]
    q_high: tuple[float, ...]
    v_max: tuple[float, ...]
    dt: float = 0.05
    margin: float = 0.02

    def __post_init__(self) -> None:
        n = len(self.q_low)
        if not (len(self.q_high) == len(self.v_max) == n) or n == 0:
            raise InvalidInputError("ShieldConfig: q_low, q_high and v_max need the same non-zero length")
        if self.dt <= 0:
            raise InvalidInputError(f"ShieldConfig.dt must be > 0, got {self.dt}")
        if np.any(np.asarray(self.q_high) <= np.asarray(self.q_low)):
            raise InvalidInputError("ShieldConfig: every q_high must exceed q_low")


class SafetyShield(Skill):
    """A skill wrapper that stops its inner skill on unsafe joint commands.

    Args:
        skill: the wrapped skill (its name, spaces, dynamics, I_ω and β_ω are reused).
        config: the limits.
        joints_of: maps the shared state to the current joint positions, shape (n_joints,).
    """

    def __init__(self, skill: Skill, config: ShieldConfig, joints_of: Callable[[Any], np.ndarray]) -> None:
        super().__init__(skill.name, skill.observation_space, skill.action_space, skill.dynamics)
        self.inner = skill
        self.config = config
        self.joints_of = joints_of
        self.events: list[dict[str, Any]] = []
        self._low = np.asarray(config.q_low) + config.margin
        self._high = np.asarray(config.q_high) - config.margin
        self._vmax = np.asarray(config.v_max)
        self._violated = False
        self._last_target: np.ndarray | None = None

    def observe(self, shared_state: Any) -> Any:
        return self.inner.observe(shared_state)

    def act(self, observation: Any) -> Any:
        return self.inner.act(observation)

    def can_start(self, shared_state: Any) -> bool:
        return self.inner.can_start(shared_state)

    def termination(self, shared_state: Any) -> float:
        return 1.0 if self._violated else self.inner.termination(shared_state)

    def on_selected(self, shared_state: Any, rng: np.random.Generator) -> None:
        super().on_selected(shared_state, rng)
        self._violated = False
        self._last_target = None
        self.inner.on_selected(shared_state, rng)

    def step(self, shared_state: Any) -> Any:
        action = np.asarray(self.inner.step(shared_state), dtype=np.float64).copy()
        n = len(self._low)
        q = np.asarray(self.joints_of(shared_state), dtype=np.float64).reshape(n)
        target = action[:n].copy()
        ref = q if self._last_target is None else self._last_target
        speed = np.abs(target - ref) / self.config.dt
        self._last_target = target
        bad_pos = np.flatnonzero((target < self._low) | (target > self._high))
        bad_vel = np.flatnonzero(speed > self._vmax)
        if bad_pos.size or bad_vel.size:
            kind = "position" if bad_pos.size else "velocity"
            j = int((bad_pos if bad_pos.size else bad_vel)[0])
            msg = (f"{kind} limit: joint {j + 1} target {target[j]:.3f} rad "
                   f"(speed {speed[j]:.2f} rad/s, limit {self._vmax[j]:.2f})")
            self.events.append({"skill": self.name, "step": self.inner.result().steps, "kind": kind,
                                "joint": j, "message": msg})
            self._violated = True
            self.inner.finish(SkillStatus.VIOLATION, msg)
            action[:n] = q  # hold still instead of executing the unsafe command
        return action

    def finish(self, status: SkillStatus, message: str = "", **info: Any) -> None:
        self.inner.finish(status, message, **info)

    def result(self) -> SkillResult:
        return self.inner.result()
