"""Base for skills that compute a plan when selected and then play it one waypoint per tick.

S_ω is ``shared_state[state_key][dims]`` (or the whole observation when ``state_key`` is None), a
vector; β_ω = 1 once the plan is played. Subclasses implement :meth:`make_plan` (and may override
:meth:`act` to turn a waypoint into another kind of action).
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.interfaces import Dynamics
from skillweave.core.skill import Skill


class PlanPlayingSkill(Skill):
    """Plans from the observed vector state on selection, then plays the plan.

    Args:
        name: skill name.
        observation_space / action_space: S_ω and A_ω, both vectors.
        state_key / dims: where S_ω is read from.
        to_env: maps (A_ω action, shared state) → environment action; default identity.
        can_start: I_ω predicate on the shared state; default always.
        dynamics: D_ω over the composer's planning state.
    """

    def __init__(
        self,
        name: str,
        observation_space: gym.spaces.Box,
        action_space: gym.spaces.Box,
        state_key: str | None,
        dims: Sequence[int] | None,
        to_env: Callable[[np.ndarray, Any], Any] | None,
        can_start: Callable[[Any], bool] | None,
        dynamics: Dynamics | None,
    ) -> None:
        super().__init__(name, observation_space, action_space, dynamics)
        self.state_key = state_key
        self.dims = None if dims is None else list(dims)
        self._to_env, self._can_start = to_env, can_start
        self.plan = np.zeros((0, observation_space.shape[0]))
        self._i = 0

    @abstractmethod
    def make_plan(self, start: np.ndarray, shared_state: Any) -> np.ndarray:
        """Waypoints, shape (n, n_dims), from ``start`` (excluded) for a start in ``shared_state``."""

    def observe(self, shared_state: Any) -> np.ndarray:
        x = shared_state[self.state_key] if self.state_key is not None else shared_state
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        return x[self.dims] if self.dims is not None else x

    def on_selected(self, shared_state: Any, rng: np.random.Generator) -> None:
        super().on_selected(shared_state, rng)
        self.plan = self.make_plan(self.observe(shared_state), shared_state)
        self._i = 0

    def next_waypoint(self) -> np.ndarray:
        """The next waypoint of the plan (the last one once played), advancing the plan."""
        wp = self.plan[min(self._i, len(self.plan) - 1)]
        self._i += 1
        return wp.copy()

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.next_waypoint()

    def to_env_action(self, action: np.ndarray, shared_state: Any = None) -> Any:
        return self._to_env(action, shared_state) if self._to_env is not None else action

    def can_start(self, shared_state: Any) -> bool:
        return True if self._can_start is None else bool(self._can_start(shared_state))

    def termination(self, shared_state: Any) -> float:
        return 1.0 if self._i >= len(self.plan) else 0.0
