"""When and how the robot intervenes during a demonstration (Algorithm 1, lines 7–13).

The trigger compares the learned policy π with the demonstrator Π over the last k steps,
Δπ = (1/k) Σ (1 − cos(π(o_j), Π(o_j))) — the mean cosine *distance* (THESIS-NOTES, Chapter 5: only this
reading makes "aligns well ⇒ Δπ ≤ e_r ⇒ intervene" and "larger e_r explores more" agree). An intervention
of magnitude M and direction V̂_I lasts k steps and is executed impedance-style: a low-gain attractor at
the intervened location x_p + V̂_I pulls the robot while the demonstrator keeps commanding its own step,

    executed_t = Π(o_t) + gain · (V̂_I − Σ_{s<t} executed_s),

with displacements measured from where the intervention began. Everything here is in action space
(actions are displacements), so the same code serves the 2-D task and the later end-effector one.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from skillweave.core.validation import InvalidInputError


class Strategy(StrEnum):
    """Intervention strategies of §5.4."""

    NONE = "none"
    RANDOM_EPS = "random_eps"
    CONDITIONAL_RANDOM = "conditional_random"
    CONDITIONAL_LFII = "conditional_lfii"


@dataclass(frozen=True)
class InterventionConfig:
    """Constants of the trigger and of the push.

    Args:
        window: k, steps in the alignment window and duration of an intervention.
        threshold: e_r on the mean cosine distance (intervene when Δπ ≤ e_r).
        magnitude: M, length of the intervention vector V̂_I.
        gain: attractor gain per step (low: the demonstrator can fight it).
        epsilon: random_eps probability per step.
        eps_magnitude: random_eps push length (the expert's step size); a one-step push.
        explore_epsilon: ε-greedy variant of the conditional trigger: with this probability the threshold is 1.
        max_action_norm: executed steps are shortened to this norm (the robot's limit).
        floor_factor: the threshold is max(e_r, floor_factor · fit floor), where the fit floor
            (:attr:`InterventionController.fit_floor`) is the mean cosine distance between π and the very
            commands it was fitted on — the disagreement with this demonstrator that no amount of learning
            removes (heading noise; a keyboard's 45° key spacing against a smooth π). Below it the window
            mean can only drop under e_r by luck, so the robot would hardly ever intervene. A demonstrator
            whose floor is well under e_r (the expert's ≈ 0.005) keeps e_r exactly. 0: e_r is absolute, as
            in the thesis.
        active_dims: the action dimensions every push direction lies in (the rest stay zero), e.g. ``(0, 1)``
            for the table plane of a 3-D end-effector action; LfII's direction is then orthogonal to π's action
            within them. ``None``: all dimensions (the thesis's 2-D task, where orthogonal is tangential).
    """

    window: int = 10
    threshold: float = 0.05
    magnitude: float = 1.0
    gain: float = 0.25
    epsilon: float = 0.05
    eps_magnitude: float = 0.1
    explore_epsilon: float = 0.0
    max_action_norm: float = 0.5
    floor_factor: float = 1.5
    active_dims: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.window < 1:
            raise InvalidInputError(f"window must be >= 1, got {self.window}")
        if not 0 < self.gain <= 1:
            raise InvalidInputError(f"gain must be in (0, 1], got {self.gain}")
        if self.floor_factor < 0:
            raise InvalidInputError(f"floor_factor must be >= 0, got {self.floor_factor}")
        if self.magnitude < 0 or self.eps_magnitude < 0:
            raise InvalidInputError("intervention magnitudes must be non-negative")
        if self.active_dims is not None:
            object.__setattr__(self, "active_dims", tuple(int(i) for i in self.active_dims))
            if not self.active_dims or len(set(self.active_dims)) != len(self.active_dims) or min(self.active_dims) < 0:
                raise InvalidInputError(f"active_dims must be distinct non-negative indices, got {self.active_dims}")


def cosine_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """1 − cos between rows of a and b (..., d) -> (...); 1 when either is zero (no agreement)."""
    na = np.linalg.norm(a, axis=-1)
    nb = np.linalg.norm(b, axis=-1)
    dot = (a * b).sum(-1)
    ok = (na > 1e-12) & (nb > 1e-12)
    return np.where(ok, 1.0 - dot / np.where(ok, na * nb, 1.0), 1.0)


def fit_floor(policy_actions: np.ndarray, commands: np.ndarray) -> float:
    """Mean cosine distance between π's actions (n, d) at its training inputs and the commands (n, d) it was
    fitted on: how closely π can agree with this demonstrator at best (see ``floor_factor``)."""
    return float(cosine_distance(policy_actions, commands).mean()) if len(commands) else 0.0


def random_direction(d: int, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Uniform unit vector(s) in R^d: shape (d,) or (n, d)."""
    v = rng.normal(size=(1 if n is None else n, d))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return v[0] if n is None else v


def orthogonal_direction(policy_action: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random unit vector orthogonal to ``policy_action`` (d,): the d-dimensional form of π(o) × random.

    Falls back to a random direction when the policy action is zero (nothing to be orthogonal to).
    """
    d = policy_action.shape[0]
    n = np.linalg.norm(policy_action)
    for _ in range(16):
        v = rng.normal(size=d)
        if n > 1e-12:
            u = policy_action / n
            v = v - (v @ u) * u
        nv = np.linalg.norm(v)
        if nv > 1e-9:
            return v / nv
    raise InvalidInputError("could not draw a direction orthogonal to the policy action (d must be >= 2)")


def attractor_step(demo_action: np.ndarray, target: np.ndarray, offset: np.ndarray, gain: float) -> np.ndarray:
    """Impedance-style blend, batched: demo (..., d) + gain·(target − offset) (..., d)."""
    return demo_action + gain * (target - offset)


def limit_norm(a: np.ndarray, cap: float) -> np.ndarray:
    """Shorten rows of a (..., d) to at most ``cap``."""
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return a * np.minimum(1.0, cap / np.maximum(n, 1e-12))


class InterventionController:
    """Per-step decision of Algorithm 1: feed (π(o), Π(o)); get the executed action and whether it was pushed."""

    def __init__(self, strategy: Strategy | str, config: InterventionConfig, rng: np.random.Generator):
        self.strategy = Strategy(strategy)
        self.config = config
        self.rng = rng
        self.fit_floor = 0.0  # set after each refit of π (see fit_floor); 0 until then
        self.reset()

    def reset(self) -> None:
        """Start of a demonstration: empty window, no active intervention."""
        self._window: deque[float] = deque(maxlen=self.config.window)
        self._target: np.ndarray | None = None
        self._offset: np.ndarray | None = None
        self._left = 0
        self._gain = self.config.gain
        self.n_interventions = 0

    @property
    def active(self) -> bool:
        return self._left > 0

    def alignment(self) -> float:
        """Δπ over the current window (nan while it is not full)."""
        if len(self._window) < self.config.window:
            return float("nan")
        return float(np.mean(self._window))

    @property
    def threshold(self) -> float:
        """What Δπ is compared with: max(e_r, floor_factor · fit floor)."""
        return max(self.config.threshold, self.config.floor_factor * self.fit_floor)

    def _start(self, direction: np.ndarray, magnitude: float, duration: int, gain: float) -> None:
        self._target = magnitude * direction
        self._offset = np.zeros_like(direction)
        self._mask = np.zeros_like(direction)
        self._mask[self._dims(len(direction))] = 1.0
        self._left = duration
        self._gain = gain
        self.n_interventions += 1

    def _dims(self, d: int) -> list[int]:
        """The action dimensions pushes act in (``active_dims``, or all d)."""
        dims = self.config.active_dims
        if dims is None:
            return list(range(d))
        if max(dims) >= d:
            raise InvalidInputError(f"active_dims {dims} do not fit an action of {d} dimensions")
        return list(dims)

    def _direction(self, policy_action: np.ndarray, orthogonal: bool) -> np.ndarray:
        """A unit push direction (d,) in ``active_dims``: orthogonal to π's action there, or uniform."""
        idx = self._dims(len(policy_action))
        sub = orthogonal_direction(policy_action[idx], self.rng) if orthogonal else random_direction(len(idx), self.rng)
        out = np.zeros(len(policy_action))
        out[idx] = sub
        return out

    def _trigger(self, policy_action: np.ndarray) -> None:
        cfg, s = self.config, self.strategy
        if s is Strategy.NONE:
            return
        if s is Strategy.RANDOM_EPS:
            if self.rng.random() < cfg.epsilon:
                self._start(self._direction(policy_action, False), cfg.eps_magnitude, 1, 1.0)
            return
        if len(self._window) < cfg.window:
            return
        threshold = 1.0 if self.rng.random() < cfg.explore_epsilon else self.threshold
        if float(np.mean(self._window)) <= threshold:
            direction = self._direction(policy_action, s is Strategy.CONDITIONAL_LFII)
            self._start(direction, cfg.magnitude, cfg.window, cfg.gain)

    def step(self, policy_action: np.ndarray, demo_action: np.ndarray) -> tuple[np.ndarray, bool]:
        """Executed action (d,) and whether this step is part of an intervention (goes to D_I)."""
        if not self.active:
            self._window.append(float(cosine_distance(policy_action, demo_action)))
            self._trigger(policy_action)
        if not self.active:
            return demo_action, False
        assert self._target is not None and self._offset is not None
        executed = limit_norm(
            attractor_step(demo_action, self._target, self._offset, self._gain), self.config.max_action_norm
        )
        self._offset = self._offset + executed * self._mask  # the spring acts in active_dims only
        self._left -= 1
        if self._left == 0:
            self._window.clear()  # judge alignment afresh after the push
        return executed, True
