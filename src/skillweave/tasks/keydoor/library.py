"""The KeyDoor skill library: seven user-written skills on the :class:`~skillweave.core.skill.Skill` contract.

Task skills: ``go_to_key``, ``pick_key``, ``go_to_door``, ``open_door``, ``go_to_goal``. A **distractor**,
``go_to_corner`` (walks to a random corner of the current room, always applicable), and a **regressive**
skill, ``drop_key`` (undoes ``pick_key``). The navigation skills path-find with BFS on the grid, so they
hold a reference to the environment (passed explicitly): they read only its *layout* (walls, door cell,
which is fixed within an episode) and take everything that changes (agent, key, flags) from the
observation, so the same skill object also acts correctly in a ``copy.deepcopy`` of the environment.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.interfaces import Dynamics
from skillweave.core.skill import Skill
from skillweave.tasks.keydoor.env import (
    DOOR_OPEN_DIM,
    DROP,
    GOAL,
    GOAL_ROOM,
    HELD,
    KEY,
    LEFT_ROOM,
    OPEN_DOOR,
    PICK,
    ROOM,
    STATE_DIM,
    STATE_KEY,
    Cell,
    KeyDoorEnv,
    move_towards,
    shortest_path,
)

SKILL_NAMES = ("go_to_key", "pick_key", "go_to_door", "open_door", "go_to_goal", "go_to_corner", "drop_key")
TASK_SEQUENCE = ("go_to_key", "pick_key", "go_to_door", "open_door", "go_to_goal")


class KeyDoorSkill(Skill):
    """Shared plumbing: S_ω is the full state vector (11,), A_ω the environment's ``Discrete(7)``.

    Args:
        name: the skill's name.
        env: the environment whose layout the skill reads (its ``unwrapped`` :class:`KeyDoorEnv`).
        dynamics: D_ω (set later by the experiment once learned).
    """

    def __init__(self, name: str, env: gym.Env, dynamics: Dynamics | None = None) -> None:
        super().__init__(
            name,
            gym.spaces.Box(0.0, 2.0, (STATE_DIM,), np.float32),
            gym.spaces.Discrete(7),
            dynamics,
        )
        base = env.unwrapped
        if not isinstance(base, KeyDoorEnv):
            raise TypeError(f"skill {name!r} needs a KeyDoorEnv, got {type(base).__name__}")
        self.env = base

    def observe(self, shared_state: Any) -> np.ndarray:
        return np.asarray(shared_state[STATE_KEY], np.float32)

    def agent(self, shared_state: Any) -> Cell:
        return self.env.cell_of(shared_state[STATE_KEY])

    @staticmethod
    def flag(shared_state: Any, dim: int) -> bool:
        return bool(shared_state[STATE_KEY][dim] > 0.5)


class NavigateSkill(KeyDoorSkill):
    """Walks a BFS shortest path to a target cell fixed when the skill is selected; terminates there.

    Subclasses define :meth:`target` (the cell) and :meth:`applies` (the rest of the initiation set);
    ``can_start`` also requires the target to be reachable and not already reached.
    """

    def target(self, shared_state: Any) -> Cell:
        raise NotImplementedError

    def applies(self, shared_state: Any) -> bool:
        return True

    def _path(self, shared_state: Any, goal: Cell) -> list[Cell] | None:
        door_open = self.flag(shared_state, DOOR_OPEN_DIM)
        return shortest_path(self.env.blocked(door_open), self.agent(shared_state), goal)

    def can_start(self, shared_state: Any) -> bool:
        if not self.applies(shared_state):
            return False
        goal = self.target(shared_state)
        return goal != self.agent(shared_state) and self._path(shared_state, goal) is not None

    def on_selected(self, shared_state: Any, rng: np.random.Generator) -> None:
        super().on_selected(shared_state, rng)
        self._goal = self.target(shared_state)

    def act(self, observation: np.ndarray) -> int:
        path = self._path({STATE_KEY: observation}, self._goal)
        if path is None or len(path) < 2:  # cannot happen from the initiation set; a real fault otherwise
            raise RuntimeError(f"{self.name}: no path from {self.env.cell_of(observation)} to {self._goal}")
        return move_towards(path)

    def termination(self, shared_state: Any) -> float:
        return float(self.agent(shared_state) == self._goal)


class GoToKey(NavigateSkill):
    """Walk to the key while it lies on the floor."""

    def __init__(self, env: gym.Env, dynamics: Dynamics | None = None) -> None:
        super().__init__("go_to_key", env, dynamics)

    def applies(self, shared_state: Any) -> bool:
        return not self.flag(shared_state, HELD) and not self.flag(shared_state, DOOR_OPEN_DIM)

    def target(self, shared_state: Any) -> Cell:
        return self.env.cell_of(shared_state[STATE_KEY], KEY)


class GoToDoor(NavigateSkill):
    """Walk to the cell in front of the closed door (with or without the key)."""

    def __init__(self, env: gym.Env, dynamics: Dynamics | None = None) -> None:
        super().__init__("go_to_door", env, dynamics)

    def applies(self, shared_state: Any) -> bool:
        return not self.flag(shared_state, DOOR_OPEN_DIM)

    def target(self, shared_state: Any) -> Cell:
        return self.env.approach_cell()


class GoToGoal(NavigateSkill):
    """Walk through the open door to the goal (the episode ends there)."""

    def __init__(self, env: gym.Env, dynamics: Dynamics | None = None) -> None:
        super().__init__("go_to_goal", env, dynamics)

    def applies(self, shared_state: Any) -> bool:
        return self.flag(shared_state, DOOR_OPEN_DIM)

    def target(self, shared_state: Any) -> Cell:
        return self.env.cell_of(shared_state[STATE_KEY], GOAL)


class GoToCorner(NavigateSkill):
    """Distractor: walk to a corner of the current room drawn at random when selected (never the agent's)."""

    def __init__(self, env: gym.Env, dynamics: Dynamics | None = None) -> None:
        super().__init__("go_to_corner", env, dynamics)

    def _corners(self, shared_state: Any) -> list[Cell]:
        room = LEFT_ROOM if round(float(shared_state[STATE_KEY][ROOM])) == LEFT_ROOM else GOAL_ROOM
        here = self.agent(shared_state)
        return [c for c in self.env.room_corners(room) if c != here]

    def can_start(self, shared_state: Any) -> bool:
        return bool(self._corners(shared_state))

    def target(self, shared_state: Any) -> Cell:
        corners = self._corners(shared_state)
        return corners[int(self.rng.integers(len(corners)))]  # self.rng: the activation's, set on selection


class OneActionSkill(KeyDoorSkill):
    """Takes one primitive action and terminates when the state flag it is meant to set has the new value."""

    action: int
    dim: int
    value: bool

    def act(self, observation: np.ndarray) -> int:
        return self.action

    def termination(self, shared_state: Any) -> float:
        return float(self.flag(shared_state, self.dim) == self.value)


class PickKey(OneActionSkill):
    """Pick up the key the agent stands on (before the door is open)."""

    action, dim, value = PICK, HELD, True

    def __init__(self, env: gym.Env, dynamics: Dynamics | None = None) -> None:
        super().__init__("pick_key", env, dynamics)

    def can_start(self, shared_state: Any) -> bool:
        s = shared_state[STATE_KEY]
        return (not self.flag(shared_state, HELD) and not self.flag(shared_state, DOOR_OPEN_DIM)
                and self.agent(shared_state) == self.env.cell_of(s, KEY))


class OpenDoor(OneActionSkill):
    """Open the door with the held key from the cell in front of it (the key stays in the lock)."""

    action, dim, value = OPEN_DOOR, DOOR_OPEN_DIM, True

    def __init__(self, env: gym.Env, dynamics: Dynamics | None = None) -> None:
        super().__init__("open_door", env, dynamics)

    def can_start(self, shared_state: Any) -> bool:
        return (self.flag(shared_state, HELD) and not self.flag(shared_state, DOOR_OPEN_DIM)
                and self.agent(shared_state) == self.env.approach_cell())


class DropKey(OneActionSkill):
    """Regressive: drop the held key where the agent stands."""

    action, dim, value = DROP, HELD, False

    def __init__(self, env: gym.Env, dynamics: Dynamics | None = None) -> None:
        super().__init__("drop_key", env, dynamics)

    def can_start(self, shared_state: Any) -> bool:
        return self.flag(shared_state, HELD)


def make_library(env: gym.Env, dynamics: dict[str, Dynamics] | None = None) -> list[Skill]:
    """All seven skills in :data:`SKILL_NAMES` order, acting in ``env``; ``dynamics`` maps names to D_ω."""
    dyn = dynamics or {}
    classes = (GoToKey, PickKey, GoToDoor, OpenDoor, GoToGoal, GoToCorner, DropKey)
    return [cls(env, dyn.get(name)) for cls, name in zip(classes, SKILL_NAMES)]
