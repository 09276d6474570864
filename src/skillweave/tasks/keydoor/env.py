"""KeyDoor: a two-room grid world with a key, a locked door and a goal (a discrete-state long-horizon task).

The grid has an outer wall and one vertical inner wall with a single door. The agent starts in the left
room with the key somewhere in it; the goal lies in the right room. The door opens only for an agent that
holds the key and stands next to it, and opening uses the key up. Every reset seed draws a new layout:
the inner wall's column, the door's row, a few obstacle cells, and the agent, key and goal cells.

Observation ``{"observation.state": (11,) float32}`` mixes continuous and discrete dimensions:

====  ==========  =====================================================================
dims  name        meaning
====  ==========  =====================================================================
0-1   agent x, y  cell normalised to [0, 1] (x / (width - 1), y / (height - 1))
2-3   key x, y    the key's cell (the agent's while held, the door's once used up)
4-5   door x, y   the door's cell
6-7   goal x, y   the goal's cell
8     key held    binary {0, 1}
9     door open   binary {0, 1}
10    room        categorical code: 0 left room, 1 doorway, 2 goal room
====  ==========  =====================================================================

Actions (``Discrete(7)``): 0 up, 1 down, 2 left, 3 right, 4 pick up, 5 drop, 6 open. A move into a wall
or the closed door, or an action whose precondition fails, leaves the state unchanged. Reaching the goal
terminates with reward 1 and ``info["success"] = True``. The environment is pure NumPy, so
``copy.deepcopy(env)`` is an independent clone (the selection diagnostic uses that for true futures).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

STATE_KEY = "observation.state"
AGENT, KEY, DOOR, GOAL = slice(0, 2), slice(2, 4), slice(4, 6), slice(6, 8)
HELD, DOOR_OPEN_DIM, ROOM = 8, 9, 10
STATE_DIM = 11
N_ROOMS = 3  # categorical codes of dim ROOM
LEFT_ROOM, DOORWAY, GOAL_ROOM = 0, 1, 2
UP, DOWN, LEFT, RIGHT, PICK, DROP, OPEN_DOOR = range(7)
MOVES = {UP: (0, -1), DOWN: (0, 1), LEFT: (-1, 0), RIGHT: (1, 0)}

Cell = tuple[int, int]  # (x, y)


@dataclass(frozen=True)
class KeyDoorConfig:
    """Grid size (outer walls included), obstacles per room and the episode step limit."""

    width: int = 11
    height: int = 7
    obstacles_per_room: int = 2
    max_episode_steps: int = 300

    def __post_init__(self) -> None:
        if self.width < 9 or self.height < 5:
            raise ValueError(f"KeyDoorConfig needs width >= 9 and height >= 5, got {self.width} x {self.height}")


def shortest_path(blocked: np.ndarray, start: Cell, goal: Cell) -> list[Cell] | None:
    """Breadth-first shortest path on a 4-connected grid.

    Args:
        blocked: (height, width) bool, True where the agent cannot stand.
        start / goal: (x, y) cells.

    Returns:
        the cells from ``start`` to ``goal`` inclusive, or ``None`` when ``goal`` is unreachable.
        Neighbours are expanded in a fixed order (up, down, left, right), so ties break the same way on
        every machine.
    """
    if blocked[goal[1], goal[0]]:
        return None
    parent: dict[Cell, Cell | None] = {start: None}
    queue = deque([start])
    while queue:
        c = queue.popleft()
        if c == goal:
            path = [c]
            while (p := parent[path[-1]]) is not None:
                path.append(p)
            return path[::-1]
        for dx, dy in MOVES.values():
            n = (c[0] + dx, c[1] + dy)
            if n not in parent and not blocked[n[1], n[0]]:
                parent[n] = c
                queue.append(n)
    return None


def move_towards(path: list[Cell]) -> int:
    """The move action taking the first step of ``path`` (which has at least 2 cells)."""
    (x0, y0), (x1, y1) = path[0], path[1]
    for a, d in MOVES.items():
        if d == (x1 - x0, y1 - y0):
            return a
    raise ValueError(f"cells {path[0]} and {path[1]} are not neighbours")


class KeyDoorEnv(gym.Env):
    """The KeyDoor grid world; see the module docstring for observation and actions.

    Attributes read by the task's skills (layout, fixed per episode): ``walls`` (height, width) bool
    without the door, ``door`` cell, ``wall_x`` (the inner wall's column), and :meth:`blocked`.
    """

    metadata = {"render_modes": ["rgb_array"]}  # noqa: RUF012  (Gymnasium convention)

    def __init__(self, config: KeyDoorConfig | None = None, render_mode: str | None = None) -> None:
        self.config = config or KeyDoorConfig()
        w, h = self.config.width, self.config.height
        self.observation_space = gym.spaces.Dict(
            {STATE_KEY: gym.spaces.Box(0.0, float(N_ROOMS - 1), (STATE_DIM,), np.float32)}
        )
        self.action_space = gym.spaces.Discrete(7)
        self.render_mode = render_mode
        self.walls = np.zeros((h, w), bool)
        self.wall_x = w // 2
        self.door: Cell = (self.wall_x, 1)
        self.agent: Cell = (1, 1)
        self.key: Cell = (1, 1)
        self.goal: Cell = (w - 2, 1)
        self.held = False
        self.door_open = False
        self._t = 0

    # -- layout --------------------------------------------------------------------------------------------
    def room_cells(self, room: int) -> list[Cell]:
        """Free cells of the left (``LEFT_ROOM``) or right (``GOAL_ROOM``) room, row-major."""
        h = self.config.height
        xs = range(1, self.wall_x) if room == LEFT_ROOM else range(self.wall_x + 1, self.config.width - 1)
        return [(x, y) for y in range(1, h - 1) for x in xs if not self.walls[y, x]]

    def room_corners(self, room: int) -> list[Cell]:
        """The four corner cells of a room (obstacles never sit on corners)."""
        h = self.config.height
        x0, x1 = (1, self.wall_x - 1) if room == LEFT_ROOM else (self.wall_x + 1, self.config.width - 2)
        return [(x0, 1), (x1, 1), (x0, h - 2), (x1, h - 2)]

    def approach_cell(self) -> Cell:
        """The left-room cell next to the door, where the key opens it."""
        return (self.wall_x - 1, self.door[1])

    def blocked(self, door_open: bool | None = None) -> np.ndarray:
        """(height, width) bool: walls, plus the door while it is closed."""
        b = self.walls.copy()
        if not (self.door_open if door_open is None else door_open):
            b[self.door[1], self.door[0]] = True
        return b

    def room_of(self, cell: Cell) -> int:
        if cell[0] < self.wall_x:
            return LEFT_ROOM
        return DOORWAY if cell[0] == self.wall_x else GOAL_ROOM

    def _draw_layout(self) -> None:
        rng = self.np_random
        w, h = self.config.width, self.config.height
        while True:  # redraw the rare layout whose obstacles cut a room apart
            self.walls = np.zeros((h, w), bool)
            self.walls[[0, -1], :] = True
            self.walls[:, [0, -1]] = True
            self.wall_x = int(rng.integers(4, w - 4))  # both rooms at least 3 cells wide
            self.walls[:, self.wall_x] = True
            self.door = (self.wall_x, int(rng.integers(1, h - 1)))
            self.walls[self.door[1], self.door[0]] = False  # the door cell is blocked only while closed
            keep_free = {self.approach_cell(), (self.wall_x + 1, self.door[1])}
            for room in (LEFT_ROOM, GOAL_ROOM):
                keep_free |= set(self.room_corners(room))
                cand = [c for c in self.room_cells(room) if c not in keep_free]
                for i in rng.choice(len(cand), self.config.obstacles_per_room, replace=False):
                    self.walls[cand[i][1], cand[i][0]] = True
            left, right = self.room_cells(LEFT_ROOM), self.room_cells(GOAL_ROOM)
            open_grid = self.blocked(door_open=True)
            if all(shortest_path(open_grid, left[0], c) is not None for c in left + right):
                break
        a, k = rng.choice(len(left), 2, replace=False)
        self.agent, self.key = left[a], left[k]
        self.goal = right[int(rng.integers(len(right)))]

    # -- Gymnasium API -------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._draw_layout()
        self.held = False
        self.door_open = False
        self._t = 0
        return self._obs(), {"success": False}

    def step(self, action: Any):
        a = int(action)
        if not self.action_space.contains(a):
            raise ValueError(f"KeyDoorEnv: action must be an integer in 0..6, got {action!r}")
        if a in MOVES:
            dx, dy = MOVES[a]
            n = (self.agent[0] + dx, self.agent[1] + dy)
            if not self.blocked()[n[1], n[0]]:
                self.agent = n
        elif a == PICK and not self.held and not self.door_open and self.agent == self.key:
            self.held = True
        elif a == DROP and self.held:
            self.held = False
            self.key = self.agent
        elif a == OPEN_DOOR and self.held and not self.door_open and self.agent == self.approach_cell():
            self.door_open = True
            self.held = False  # the key stays in the lock
            self.key = self.door
        if self.held:
            self.key = self.agent
        self._t += 1
        success = self.agent == self.goal
        truncated = not success and self._t >= self.config.max_episode_steps
        return self._obs(), float(success), success, truncated, {"success": success}

    def _obs(self) -> dict[str, np.ndarray]:
        s = np.zeros(STATE_DIM, np.float32)
        scale = np.array([self.config.width - 1, self.config.height - 1], np.float32)
        for sl, cell in ((AGENT, self.agent), (KEY, self.key), (DOOR, self.door), (GOAL, self.goal)):
            s[sl] = np.asarray(cell, np.float32) / scale
        s[HELD] = float(self.held)
        s[DOOR_OPEN_DIM] = float(self.door_open)
        s[ROOM] = float(self.room_of(self.agent))
        return {STATE_KEY: s}

    def cell_of(self, state: np.ndarray, dims: slice = AGENT) -> Cell:
        """The grid cell encoded in a state vector's (x, y) pair ``dims``."""
        xy = np.asarray(state, np.float64)[dims] * [self.config.width - 1, self.config.height - 1]
        return (round(float(xy[0])), round(float(xy[1])))

    def render(self) -> np.ndarray:
        """(height, width, 3) uint8: walls dark, door brown (green when open), key gold, goal green, agent blue."""
        img = np.full((*self.walls.shape, 3), 240, np.uint8)
        img[self.walls] = (60, 60, 60)
        img[self.door[1], self.door[0]] = (120, 200, 120) if self.door_open else (140, 90, 40)
        img[self.goal[1], self.goal[0]] = (40, 170, 60)
        if not self.held and not self.door_open:
            img[self.key[1], self.key[0]] = (230, 190, 30)
        img[self.agent[1], self.agent[0]] = (40, 90, 220)
        return img
