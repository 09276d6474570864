"""A generic Dynamic Movement Primitive skill over any vector state space (wraps ``movement_primitives``).

The DMP is fitted from demonstration trajectories (each (T_i, n_dims), resampled to the DMP's time grid;
forcing-term weights are averaged over demonstrations). On selection it is configured with a start
(default: the current state) and a goal (fixed or a function of the shared state) and plays its
open-loop trajectory, one waypoint per control tick. A :class:`Route` instead puts the DMP's motion
inside a longer plan: command columns held along it (e.g. a gripper command) and waypoints after it
(e.g. the contact moves that follow a DMP's approach).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from movement_primitives.dmp import DMP

from skillweave.core.interfaces import Dynamics
from skillweave.core.validation import InvalidInputError, check_finite
from skillweave.networks.checkpoint import Checkpoint, Checkpointable, CheckpointData
from skillweave.skills.plan import Guard, PlanPlayingSkill, join_segments


@dataclass
class DMPConfig:
    """DMP settings (movement_primitives' discrete DMP).

    Args:
        execution_time: duration of one movement (s); the plan has execution_time/dt + 1 waypoints.
        dt: time between waypoints (one control tick of the skill).
        n_weights_per_dim: radial basis functions of the forcing term per dimension.
        alpha_y / beta_y: spring-damper gains of the transformation system.
        regularization: ridge coefficient of the weight fit.
    """

    execution_time: float = 1.0
    dt: float = 0.02
    n_weights_per_dim: int = 10
    alpha_y: float = 25.0
    beta_y: float = 6.25
    regularization: float = 1e-6


class DMPModel(Checkpointable, kind="DMPModel"):
    """A fitted DMP: ``fit`` demonstrations, then ``rollout(start, goal)``.

    Args:
        n_dims: dimension of the state space.
        config: see :class:`DMPConfig`.
    """

    def __init__(self, n_dims: int, config: DMPConfig | None = None) -> None:
        self.n_dims = int(n_dims)
        self.config = config or DMPConfig()
        c = self.config
        self._dmp = DMP(
            self.n_dims,
            execution_time=c.execution_time,
            dt=c.dt,
            n_weights_per_dim=c.n_weights_per_dim,
            alpha_y=c.alpha_y,
            beta_y=c.beta_y,
        )
        self.fitted = False
        self.demo_start = np.zeros(self.n_dims)
        self.demo_goal = np.zeros(self.n_dims)

    def fit(self, trajectories: Sequence[np.ndarray]) -> DMPModel:
        """Fit from demonstrations, each array of shape (T_i, n_dims) with T_i ≥ 2."""
        if len(trajectories) == 0:
            raise InvalidInputError("DMPModel.fit needs at least one demonstration trajectory")
        weights, starts, goals = [], [], []
        for i, y in enumerate(trajectories):
            y = check_finite(y, f"DMP demonstration {i}")
            if y.ndim != 2 or y.shape[1] != self.n_dims:
                raise InvalidInputError(f"DMP demonstration {i} must have shape (T, {self.n_dims}), got {y.shape}")
            if len(y) < 2:
                raise InvalidInputError(f"DMP demonstration {i} has a single point; need at least 2")
            t = np.linspace(0.0, self.config.execution_time, len(y))
            self._dmp.imitate(t, y, regularization_coefficient=self.config.regularization)
            weights.append(self._dmp.get_weights().copy())
            starts.append(y[0])
            goals.append(y[-1])
        self._dmp.set_weights(np.mean(weights, axis=0))
        self.demo_start, self.demo_goal = np.mean(starts, 0), np.mean(goals, 0)
        self.fitted = True
        return self

    def rollout(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """array, shape (n_waypoints, n_dims): the open-loop plan from ``start`` to ``goal``."""
        if not self.fitted:
            raise RuntimeError("DMPModel is not fitted; call fit() or load()")
        start = check_finite(start, "DMP start").reshape(self.n_dims)
        goal = check_finite(goal, "DMP goal").reshape(self.n_dims)
        self._dmp.configure(start_y=start, goal_y=goal)
        try:
            _, y = self._dmp.open_loop(step_function="rk4-cython")
        except (ImportError, ValueError):  # the compiled stepper is optional in movement_primitives
            _, y = self._dmp.open_loop(step_function="rk4")
        return np.asarray(y, dtype=np.float64)

    # -- persistence: Checkpointable ------------------------------------------------------------------
    def checkpoint_data(self) -> CheckpointData:
        """``n_dims`` and settings; the forcing weights and the demonstrations' start / goal."""
        if not self.fitted:
            raise RuntimeError("nothing to save: the DMP is not fitted")
        t = {
            "weights": torch.from_numpy(self._dmp.get_weights().copy()),
            "demo_start": torch.from_numpy(self.demo_start.copy()),
            "demo_goal": torch.from_numpy(self.demo_goal.copy()),
        }
        return CheckpointData({"n_dims": self.n_dims, "config": dataclasses.asdict(self.config)}, t)

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> DMPModel:
        """Every tensor's shape is checked against ``n_dims`` and the settings."""
        m = cls(int(checkpoint.config.get("n_dims", 0)), checkpoint.settings(DMPConfig))
        m._dmp.set_weights(checkpoint.tensor("weights", m._dmp.get_weights().shape).numpy())
        m.demo_start = checkpoint.tensor("demo_start", (m.n_dims,)).numpy()
        m.demo_goal = checkpoint.tensor("demo_goal", (m.n_dims,)).numpy()
        m.fitted = True
        return m


@dataclass(frozen=True)
class Route:
    """Where a DMP's motion goes and what a plan adds around it.

    Args:
        goal: the DMP's goal, (n_dims,).
        command: held constant along the DMP's waypoints as extra plan columns (scalar or (m,)); None: none.
        then: waypoints played after the DMP's motion, (K, n_dims + m); None: none.
    """

    goal: np.ndarray
    command: Any = None
    then: np.ndarray | None = None


class DMPSkill(PlanPlayingSkill):
    """Skill that plays a DMP from the current state to a goal.

    S_ω is ``shared_state[state_key][dims]`` (or the whole observation when ``state_key`` is None); A_ω
    is the next waypoint (``action="target"``) or the step to it (``action="delta"``), both (n_dims,).
    β_ω = 1 once the plan is exhausted.

    Args:
        name: skill name.
        model: a fitted :class:`DMPModel`.
        goal: fixed goal (n_dims,) or ``goal(shared_state) -> (n_dims,)``; default: the demonstrations' goal.
        state_key / dims: where S_ω is read from.
        action: ``"target"`` or ``"delta"``.
        to_env: maps (A_ω action, shared state) → environment action; default identity.
        can_start: I_ω predicate on the shared state; default always.
        dynamics: D_ω over the composer's planning state.
        low / high: bounds of S_ω (and of target actions).
        route: ``route(shared_state) -> Route`` instead of ``goal``: the goal together with the command
            columns and the waypoints that follow the DMP's motion (``action="target"`` only).
        action_space: A_ω when the plan has command columns; default: S_ω's box (target) or unbounded (delta).
        hold / guards: see :class:`~skillweave.skills.plan.PlanPlayingSkill`.
    """

    def __init__(
        self,
        name: str,
        model: DMPModel,
        goal: np.ndarray | Callable[[Any], np.ndarray] | None = None,
        state_key: str | None = "observation.state",
        dims: Sequence[int] | None = None,
        action: str = "target",
        to_env: Callable[[np.ndarray, Any], Any] | None = None,
        can_start: Callable[[Any], bool] | None = None,
        dynamics: Dynamics | None = None,
        low: float = -np.inf,
        high: float = np.inf,
        *,
        route: Callable[[Any], Route] | None = None,
        action_space: gym.spaces.Box | None = None,
        hold: Callable[[Any], np.ndarray] | None = None,
        guards: Sequence[Guard] = (),
    ) -> None:
        if action not in ("target", "delta"):
            raise InvalidInputError(f"DMPSkill action must be 'target' or 'delta', got {action!r}")
        if route is not None and (goal is not None or action != "target"):
            raise InvalidInputError(f"DMPSkill {name!r}: a route replaces the goal and needs action='target'")
        n = model.n_dims
        space = gym.spaces.Box(low, high, (n,), np.float64)
        if action_space is None:
            action_space = gym.spaces.Box(-np.inf, np.inf, (n,), np.float64) if action == "delta" else space
        super().__init__(name, space, action_space, state_key, dims, to_env, can_start, dynamics,
                         hold=hold, guards=guards)
        self.model, self.goal, self.action_mode, self.route = model, goal, action, route

    def goal_for(self, shared_state: Any) -> np.ndarray:
        """The goal used when the skill starts in ``shared_state``."""
        if self.goal is None:
            return self.model.demo_goal
        if callable(self.goal):
            return np.asarray(self.goal(shared_state), dtype=np.float64)
        return np.asarray(self.goal, dtype=np.float64)

    def make_plan(self, start: np.ndarray, shared_state: Any) -> np.ndarray:
        if self.route is None:
            return self.model.rollout(start, self.goal_for(shared_state))[1:]
        r = self.route(shared_state)
        plan = self.model.rollout(start, np.asarray(r.goal, dtype=np.float64))[1:]
        if r.command is not None:
            plan = join_segments([(plan, r.command)])
        return plan if r.then is None else np.concatenate([plan, np.asarray(r.then, dtype=np.float64)])

    def act(self, observation: np.ndarray) -> np.ndarray:
        target = self.next_waypoint()
        return target if self.action_mode == "target" else target - observation
