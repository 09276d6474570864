"""Sutton's random walk (thesis §3.4.1, Fig 15) with N non-terminal states.

States 1..N are non-terminal, N+1 is the goal (+1 reward, terminated). Each step moves one state left
(action 0) or right (action 1). The episode starts at state 1, the leftmost non-terminal state. Left of
state 1 is a wall by default (moving left stays at 1) so every episode can still reach the goal and the
activation count is defined; ``left_terminal=True`` restores Sutton's terminal state 0 (a failure).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym


class RandomWalkEnv(gym.Env):
    """The N-state random walk.

    Observation: ``Discrete(N + 2)``, the current state index. Action: ``Discrete(2)``, 0 left / 1 right.
    """

    metadata = {"render_modes": ["ansi"]}  # noqa: RUF012  (Gymnasium convention)

    def __init__(self, n_states: int = 19, left_terminal: bool = False, max_episode_steps: int | None = None,
                 render_mode: str | None = None) -> None:
        if n_states < 1:
            raise ValueError(f"n_states must be >= 1, got {n_states}")
        self.n_states = n_states
        self.left_terminal = left_terminal
        self.max_episode_steps = max_episode_steps or 100 * n_states
        self.observation_space = gym.spaces.Discrete(n_states + 2)
        self.action_space = gym.spaces.Discrete(2)
        self.render_mode = render_mode
        self.state = 1
        self._t = 0

    @property
    def goal(self) -> int:
        return self.n_states + 1

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict]:
        super().reset(seed=seed)
        start = int((options or {}).get("start", 1))
        if not 1 <= start <= self.n_states:
            raise ValueError(f"start must be a non-terminal state in [1, {self.n_states}], got {start}")
        self.state = start
        self._t = 0
        return self.state, {}

    def step(self, action: Any) -> tuple[int, float, bool, bool, dict]:
        a = int(action)
        if a not in (0, 1):
            raise ValueError(f"random walk actions are 0 (left) or 1 (right), got {action!r}")
        self._t += 1
        state = self.state + (1 if a == 1 else -1)
        if state < 1 and not self.left_terminal:
            state = 1
        self.state = state
        success = state == self.n_states + 1  # the goal
        terminated = success or state == 0
        truncated = not terminated and self._t >= self.max_episode_steps
        return state, float(success), terminated, truncated, {"success": success}

    def render(self) -> str:
        cells = ["G" if i == self.goal else ("@" if i == self.state else ".") for i in range(self.n_states + 2)]
        return "".join(cells)
