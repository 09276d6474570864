"""The LfII policy of ch. 5 as a skill: the trained GP policy π (``interact/policy.py``) on its own spaces.

Learning from inverse intervention yields a :class:`~skillweave.interact.policy.GPPolicy` from policy inputs
to displacement actions. :class:`LfiiSkill` gives it the rest of a controller c_ω: S_ω (the observation the
policy reads, through the same :class:`~skillweave.interact.lfii.StateMaps` Algorithm 1 trained with), A_ω
(a Box of displacements bounded by the policy's step), an initiation set, a termination and a dynamics
model, so a composer can select it beside skills of other kinds.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.interfaces import Dynamics
from skillweave.core.skill import Skill
from skillweave.core.validation import InvalidInputError
from skillweave.interact.lfii import StateMaps
from skillweave.interact.policy import GPPolicy


class LfiiSkill(Skill):
    """A trained LfII GP policy as a :class:`~skillweave.core.Skill`.

    Args:
        name: skill name.
        policy: a fitted :class:`GPPolicy` (e.g. ``run_lfii(...).policy``).
        maps: the :class:`StateMaps` the policy was trained with (``policy_input`` maps observations
            (T, d_obs) → policy inputs (T, d_in)), or that function itself.
        observation_space: S_ω, a Box of the observations the skill reads (e.g. ``env.observation_space``).
        max_action: A_ω is the Box [-max_action, max_action]^d_a; default: the policy's
            ``max_action_norm`` (its predicted steps never exceed it).
        can_start: I_ω on the shared state; default: always.
        termination: β_ω on the shared state (probability or bool); default: never (the step cap or the
            episode ends it).
        done: ends the activation before acting (e.g. its sub-goal already holds); default: never.
        dynamics: D_ω over the composer's planning state.
        to_env: (action, shared state) → environment action; default: the displacement itself.
    """

    def __init__(
        self,
        name: str,
        policy: GPPolicy,
        maps: StateMaps | Callable[[np.ndarray], np.ndarray],
        observation_space: gym.spaces.Box,
        max_action: float | None = None,
        can_start: Callable[[Any], bool] | None = None,
        termination: Callable[[Any], float | bool] | None = None,
        done: Callable[[Any], bool] | None = None,
        dynamics: Dynamics | None = None,
        to_env: Callable[[np.ndarray, Any], Any] | None = None,
    ) -> None:
        if not policy.fitted:
            raise InvalidInputError(f"LfiiSkill {name!r} needs a fitted GP policy (run_lfii(...).policy)")
        if not isinstance(observation_space, gym.spaces.Box):
            raise InvalidInputError(f"LfiiSkill {name!r}: observation_space must be a Box, got {observation_space}")
        d_a = policy.action_dim or 2
        cap = max_action if max_action is not None else policy.config.max_action_norm
        if cap is None or not cap > 0:
            raise InvalidInputError(f"LfiiSkill {name!r}: give max_action > 0 (the policy's steps are not bounded)")
        super().__init__(name, observation_space,
                         gym.spaces.Box(-float(cap), float(cap), (d_a,), np.float64), dynamics)
        self.policy = policy
        self.policy_input = maps.policy_input if isinstance(maps, StateMaps) else maps
        self._can_start, self._termination, self._done, self._to_env = can_start, termination, done, to_env

    def observe(self, shared_state: Any) -> np.ndarray:
        return np.asarray(shared_state, np.float64).reshape(self.observation_space.shape)

    def act(self, observation: np.ndarray) -> np.ndarray:
        x = self.policy_input(observation.reshape(1, -1))[0]
        a = self.policy.act(x)
        return np.clip(a, self.action_space.low, self.action_space.high)  # norm-capped already; clip the box

    def can_start(self, shared_state: Any) -> bool:
        return True if self._can_start is None else bool(self._can_start(shared_state))

    def done(self, shared_state: Any) -> bool:
        return False if self._done is None else bool(self._done(shared_state))

    def termination(self, shared_state: Any) -> float:
        return 0.0 if self._termination is None else float(self._termination(shared_state))

    def to_env_action(self, action: np.ndarray, shared_state: Any = None) -> Any:
        return action if self._to_env is None else self._to_env(action, shared_state)
