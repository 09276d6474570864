"""The skill contract: the thesis's controller c_ω = (π_ω, S_ω, A_ω, I_ω, β_ω, D_ω).

The lifecycle follows dm_robotics AgentFlow options: a composer calls ``on_selected`` once when it picks
the skill, then, each control tick, ``done`` (may the skill end *before* acting?) and ``step`` while
``pterm`` (the termination probability β_ω, checked after acting) says go on, and finally reads
``result``. Each skill acts on *its own* observation and action spaces; ``observe`` maps the shared world
state S* (whatever the environment returns) into the skill's S_ω.
"""

from __future__ import annotations

import enum
import inspect
import math
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.interfaces import Dynamics
from skillweave.core.validation import SkillSpaceError


class SkillStatus(enum.Enum):
    """How an activation of a skill ended."""

    RUNNING = "running"
    SUCCESS = "success"  # terminated by its own β_ω
    TIMEOUT = "timeout"  # the composer's per-activation step cap was reached
    FAILURE = "failure"  # the skill raised, returned NaN, or declared failure
    VIOLATION = "violation"  # a safety shield stopped it (the thesis's "*" entries)


@dataclass
class SkillResult:
    """Outcome of one activation, returned by :meth:`Skill.result`."""

    status: SkillStatus
    steps: int = 0
    message: str = ""
    info: dict[str, Any] = field(default_factory=dict)


class Skill(ABC):
    """A controller the composer can select.

    Subclasses implement :meth:`observe`, :meth:`act`, :meth:`can_start` and :meth:`termination`, and
    carry a :class:`~skillweave.core.interfaces.Dynamics` model over the composer's planning state.

    Args:
        name: unique name within a composer.
        observation_space: the skill's own S_ω (``observe`` must return elements of it).
        action_space: the skill's own A_ω (``act`` must return elements of it).
        dynamics: D_ω, predicting the planning state when this skill runs; analytic or learned.
    """

    def __init__(
        self,
        name: str,
        observation_space: gym.Space,
        action_space: gym.Space,
        dynamics: Dynamics | None = None,
    ) -> None:
        if not name:
            raise ValueError("a skill needs a non-empty name")
        self.name = name
        self.observation_space = observation_space
        self.action_space = action_space
        self.dynamics = dynamics
        self._steps = 0
        self._status = SkillStatus.RUNNING
        self._message = ""
        self._info: dict[str, Any] = {}
        self.rng = np.random.default_rng(0)

    # -- the policy π_ω on its own spaces ---------------------------------------------------------------
    @abstractmethod
    def observe(self, shared_state: Any) -> Any:
        """Map the shared state S* (the environment observation) to this skill's S_ω."""

    @abstractmethod
    def act(self, observation: Any) -> Any:
        """π_ω: an action in A_ω for an observation in S_ω."""

    @abstractmethod
    def can_start(self, shared_state: Any) -> bool:
        """The initiation set I_ω as a predicate on S*."""

    @abstractmethod
    def termination(self, shared_state: Any) -> float:
        """β_ω: probability in [0, 1] that the skill terminates in this state."""

    def to_env_action(self, action: Any, shared_state: Any = None) -> Any:
        """Translate an action in A_ω to the environment's action, given the shared state S* it was chosen
        in (e.g. a joint-space skill's delta added to the current joints); identity unless overridden.

        Overrides with the older one-argument form ``to_env_action(self, action)`` still work: ``step``
        inspects the signature once per class and calls them without the state (with a
        ``DeprecationWarning``)."""
        return action

    def done(self, shared_state: Any) -> bool:
        """Whether the activation may end *before acting* in ``shared_state`` (e.g. already at its goal when
        selected). Checked before every act; ``True`` ends the activation with ``SUCCESS`` and no step taken.
        Default ``False``: the skill acts at least once and ``termination`` (checked after acting) ends it."""
        return False

    # -- lifecycle ----------------------------------------------------------------------------------------
    def on_selected(self, shared_state: Any, rng: np.random.Generator) -> None:
        """Called once when the composer selects the skill; resets per-activation state."""
        self.rng = rng
        self._steps = 0
        self._status = SkillStatus.RUNNING
        self._message = ""
        self._info = {}

    def step(self, shared_state: Any) -> Any:
        """One control tick: observe, check spaces, act, and return the environment action."""
        obs = self.observe(shared_state)
        if not _in_space(obs, self.observation_space):
            raise SkillSpaceError(
                f"skill {self.name!r}: observe() returned a value outside its observation_space "
                f"{self.observation_space} (got {_describe(obs)}); fix observe() or the declared space"
            )
        action = self.act(obs)
        if _has_non_finite(action):
            raise FloatingPointError(f"skill {self.name!r} produced a non-finite (NaN or inf) action")
        if not _in_space(action, self.action_space):
            raise SkillSpaceError(
                f"skill {self.name!r}: act() returned {_describe(action)} outside its action_space "
                f"{self.action_space}"
            )
        self._steps += 1
        if _takes_state(type(self)):
            return self.to_env_action(action, shared_state)
        return self.to_env_action(action)  # type: ignore[call-arg]  # a one-argument override

    def pterm(self, shared_state: Any) -> float:
        """Termination probability, validated to lie in [0, 1]."""
        p = float(self.termination(shared_state))
        if not 0.0 <= p <= 1.0:  # NaN fails the comparison too
            raise ValueError(f"skill {self.name!r}: termination() must be a probability, got {p}")
        return p

    def finish(self, status: SkillStatus, message: str = "", **info: Any) -> None:
        """Record how the activation ended (called by the composer, or by the skill itself)."""
        self._status = status
        self._message = message
        self._info.update(info)

    def result(self) -> SkillResult:
        """The outcome of the current/last activation."""
        return SkillResult(self._status, self._steps, self._message, dict(self._info))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


_TAKES_STATE: dict[type, bool] = {}


def _takes_state(cls: type) -> bool:
    """Whether ``cls.to_env_action`` accepts the shared state (decided once per class)."""
    if cls not in _TAKES_STATE:
        params = list(inspect.signature(cls.to_env_action).parameters.values())[1:]  # drop self
        positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
        new = any(p.kind is p.VAR_POSITIONAL for p in params) or len(positional) >= 2
        if not new:
            warnings.warn(f"{cls.__name__}.to_env_action(action) is deprecated: define "
                          "to_env_action(self, action, shared_state) to receive the shared state",
                          DeprecationWarning, stacklevel=3)
        _TAKES_STATE[cls] = new
    return _TAKES_STATE[cls]


def _as_space_sample(x: Any, space: gym.Space) -> Any:
    # Gymnasium's Box.contains is strict about dtype/shape; cast arrays to the space's dtype first.
    if isinstance(space, gym.spaces.Box):
        arr = np.asarray(x)
        if arr.shape != space.shape:
            return arr  # shape mismatch is reported by contains()
        return arr.astype(space.dtype, copy=False)
    if isinstance(space, gym.spaces.Discrete):
        return np.int64(x) if np.ndim(x) == 0 else x
    return x


_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1
_Box, _Discrete = gym.spaces.Box, gym.spaces.Discrete
_INT64 = np.dtype(np.int64)


def _in_space(x: Any, space: gym.Space) -> bool:
    """``space.contains(_as_space_sample(x, space))``, with fast paths that give the same answer for the
    common cases: a Python/NumPy integer in an int64 ``Discrete``, an array of the right shape in a ``Box``
    (exactly those classes: a subclass may override ``contains``). Anything else takes the general path,
    so the same values pass, fail, or raise as before."""
    t = type(space)
    if t is _Discrete and space.dtype == _INT64:
        tx = type(x)
        if (tx is int and _INT64_MIN <= x <= _INT64_MAX) or tx is np.int64:
            start = int(space.start)
            return start <= int(x) < start + int(space.n)
    elif t is _Box:
        arr = np.asarray(x)
        if arr.shape == space.shape:
            arr = arr.astype(space.dtype, copy=False)
            # Box.contains: can_cast(dtype, dtype) holds; the shape matches; then the bounds, NaN failing them.
            return bool((arr >= space.low).all() and (arr <= space.high).all())
    return bool(space.contains(_as_space_sample(x, space)))


def _has_non_finite(x: Any) -> bool:
    # +-inf is as unusable as NaN: a Box with infinite bounds would accept it and the simulator blow up.
    tx = type(x)
    if tx is int and _INT64_MIN <= x <= _INT64_MAX:  # converts to a finite float (huge ints raise below)
        return False
    if tx is float:
        return not math.isfinite(x)
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        return False
    return not bool(np.isfinite(arr).all())


def _describe(x: Any) -> str:
    arr = np.asarray(x) if not isinstance(x, dict) else None
    if arr is not None and arr.ndim > 0:
        return f"array shape {arr.shape} dtype {arr.dtype}"
    return repr(x)
