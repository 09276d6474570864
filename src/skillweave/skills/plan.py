"""The plan-playing skill: compute a plan when selected, then play it one waypoint per tick.

S_ω is ``shared_state[state_key][dims]`` (or the whole observation when ``state_key`` is None), a
vector; β_ω = 1 once the plan is played. What varies between plan-playing skills comes in as parts, not
subclasses of this one's lifecycle:

- the plan: a ``planner(start, shared_state)`` callable, or an override of :meth:`PlanPlayingSkill.make_plan`
  (the DMP and straight-line skills do that);
- ``hold(shared_state)``: the waypoint played when planning raises :class:`PlanningFailure` (the activation
  then ends with ``FAILURE`` instead of raising);
- ``guards``: :class:`Guard` checks run before every tick that may stop the activation with an action of
  their own (a dropped object, a blocked guarded move).

Plans made of segments that each hold some command columns constant (e.g. a gripper command along a
joint-space path) are joined by :func:`join_segments`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.interfaces import Dynamics
from skillweave.core.skill import Skill, SkillStatus
from skillweave.core.validation import InvalidInputError

Planner = Callable[[np.ndarray, Any], np.ndarray]
Segment = tuple[np.ndarray, Any]  # waypoints (K, n) and the command column(s) held along them: scalar or (m,)


class PlanningFailure(RuntimeError):
    """No plan could be made: no collision-free path, no IK solution within the budget, an unreachable goal."""


def join_segments(segments: Sequence[Segment]) -> np.ndarray:
    """One plan from segments: each segment's waypoints (K_i, n) with its command (scalar or (m,)) appended
    to every row; returns (ΣK_i, n + m)."""
    if len(segments) == 0:
        raise InvalidInputError("join_segments needs at least one segment")
    rows = []
    for w, c in segments:
        w = np.asarray(w, dtype=np.float64)
        c = np.atleast_1d(np.asarray(c, dtype=np.float64))
        rows.append(np.column_stack([w, np.broadcast_to(c, (len(w), len(c)))]))
    return np.concatenate(rows)


@dataclass(frozen=True)
class Stop:
    """A guard's verdict: end the activation with ``status`` and ``message``, sending ``action`` this tick."""

    action: Any
    message: str
    status: SkillStatus = SkillStatus.FAILURE


class Guard:
    """A check run before each tick of a :class:`PlanPlayingSkill`; returns a :class:`Stop` or None.

    ``reset`` is called on every selection (before the plan is made) so a guard may keep per-activation state.
    """

    def reset(self, skill: PlanPlayingSkill, shared_state: Any) -> None:
        """Start of an activation; default: nothing to reset."""

    def __call__(self, skill: PlanPlayingSkill, shared_state: Any) -> Stop | None:
        raise NotImplementedError


class PlanPlayingSkill(Skill):
    """Plans from the observed vector state on selection, then plays the plan.

    Args:
        name: skill name.
        observation_space / action_space: S_ω and A_ω, both vectors.
        state_key / dims: where S_ω (and the plan's start) is read from.
        to_env: maps (A_ω action, shared state) → environment action; default identity.
        can_start: I_ω predicate on the shared state; default always.
        dynamics: D_ω over the composer's planning state.
        planner: ``planner(start, shared_state) -> (n, d)`` waypoints, ``start`` excluded; needed unless a
            subclass overrides :meth:`make_plan`.
        hold: ``hold(shared_state) -> (d,)``, the waypoint played when the planner raises
            :class:`PlanningFailure`; None lets the failure propagate.
        guards: checks run before every tick, in order (see :class:`Guard`).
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
        *,
        planner: Planner | None = None,
        hold: Callable[[Any], np.ndarray] | None = None,
        guards: Sequence[Guard] = (),
    ) -> None:
        super().__init__(name, observation_space, action_space, dynamics)
        if planner is None and type(self).make_plan is PlanPlayingSkill.make_plan:
            raise InvalidInputError(f"plan-playing skill {name!r} needs a planner (or a make_plan override)")
        self.state_key = state_key
        self.dims = None if dims is None else list(dims)
        self._to_env, self._can_start = to_env, can_start
        self._planner, self._hold, self.guards = planner, hold, tuple(guards)
        self.plan = np.zeros((0, action_space.shape[0]))
        self._i = 0

    def make_plan(self, start: np.ndarray, shared_state: Any) -> np.ndarray:
        """Waypoints, shape (n, d), from ``start`` (excluded) for a start in ``shared_state``."""
        assert self._planner is not None  # checked at construction
        return self._planner(start, shared_state)

    @property
    def played(self) -> int:
        """Waypoints played in this activation."""
        return self._i

    def observe(self, shared_state: Any) -> np.ndarray:
        x = shared_state[self.state_key] if self.state_key is not None else shared_state
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        return x[self.dims] if self.dims is not None else x

    def on_selected(self, shared_state: Any, rng: np.random.Generator) -> None:
        super().on_selected(shared_state, rng)
        self._i = 0
        for g in self.guards:
            g.reset(self, shared_state)
        try:
            self.plan = self.make_plan(self.observe(shared_state), shared_state)
        except PlanningFailure as e:
            if self._hold is None:
                raise
            self.plan = np.asarray(self._hold(shared_state), dtype=np.float64)[None]
            self.finish(SkillStatus.FAILURE, f"planning failed: {e}")

    def next_waypoint(self) -> np.ndarray:
        """The next waypoint of the plan (the last one once played), advancing the plan."""
        wp = self.plan[min(self._i, len(self.plan) - 1)]
        self._i += 1
        return wp.copy()

    def step(self, shared_state: Any) -> Any:
        for g in self.guards:
            stop = g(self, shared_state)
            if stop is not None:
                self.finish(stop.status, stop.message)
                return stop.action
        return super().step(shared_state)

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.next_waypoint()

    def to_env_action(self, action: np.ndarray, shared_state: Any = None) -> Any:
        return self._to_env(action, shared_state) if self._to_env is not None else action

    def can_start(self, shared_state: Any) -> bool:
        return True if self._can_start is None else bool(self._can_start(shared_state))

    def termination(self, shared_state: Any) -> float:
        return 1.0 if self._i >= len(self.plan) else 0.0
