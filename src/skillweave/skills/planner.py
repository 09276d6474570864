"""A straight-line waypoint planner skill acting in a vector state space (analytic, no learning).

On selection it plans straight segments from the current state through the target waypoint(s) with
at most ``step_size`` per control tick, then plays the plan one waypoint per tick. Because the plan is
known, :meth:`WaypointPlannerSkill.plan_from` also serves analytic dynamics.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.interfaces import Dynamics
from skillweave.core.validation import InvalidInputError
from skillweave.skills.plan import PlanPlayingSkill

TargetFn = Callable[[Any], np.ndarray]


class WaypointPlannerSkill(PlanPlayingSkill):
    """Straight-line planner over ``shared_state[state_key][dims]``.

    A_ω is the next waypoint (n_dims,). β_ω = 1 once the plan is played, or earlier when ``done``
    holds.

    Args:
        name: skill name.
        n_dims: dimension of the planning space.
        targets: ``targets(shared_state) -> (n_dims,)`` or ``(W, n_dims)`` waypoints to visit in order.
        step_size: largest move per tick (Euclidean).
        state_key / dims: where S_ω is read from.
        to_env: maps (waypoint, shared state) → environment action; default identity.
        can_start: I_ω predicate; default always.
        done: extra termination predicate on the shared state.
        dynamics: D_ω over the composer's planning state.
    """

    def __init__(
        self,
        name: str,
        n_dims: int,
        targets: TargetFn,
        step_size: float,
        state_key: str | None = "observation.state",
        dims: Sequence[int] | None = None,
        to_env: Callable[[np.ndarray, Any], Any] | None = None,
        can_start: Callable[[Any], bool] | None = None,
        done: Callable[[Any], bool] | None = None,
        dynamics: Dynamics | None = None,
    ) -> None:
        if step_size <= 0:
            raise InvalidInputError(f"planner step_size must be > 0, got {step_size}")
        space = gym.spaces.Box(-np.inf, np.inf, (n_dims,), np.float64)
        super().__init__(name, space, space, state_key, dims, to_env, can_start, dynamics)
        self.n_dims, self.targets, self.step_size = n_dims, targets, float(step_size)
        self._done = done

    def plan_from(self, start: np.ndarray, shared_state: Any) -> np.ndarray:
        """Waypoints, shape (n, n_dims), from ``start`` through the targets (``start`` excluded)."""
        wps = np.atleast_2d(np.asarray(self.targets(shared_state), dtype=np.float64))
        if wps.shape[1] != self.n_dims:
            raise InvalidInputError(f"planner {self.name!r}: targets must have {self.n_dims} dims, got {wps.shape}")
        out, cur = [], np.asarray(start, dtype=np.float64)
        for wp in wps:
            n = max(1, int(np.ceil(np.linalg.norm(wp - cur) / self.step_size)))
            out.append(cur + np.linspace(0, 1, n + 1)[1:, None] * (wp - cur))
            cur = wp
        return np.concatenate(out)

    def make_plan(self, start: np.ndarray, shared_state: Any) -> np.ndarray:
        return self.plan_from(start, shared_state)

    def termination(self, shared_state: Any) -> float:
        if self._done is not None and self._done(shared_state):
            return 1.0
        return super().termination(shared_state)
