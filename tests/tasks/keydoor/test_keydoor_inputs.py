"""KeyDoor's grid helpers and config name their bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from skillweave.tasks.keydoor.env import MOVES, KeyDoorConfig, move_towards, shortest_path


def test_config_needs_room_for_the_wall_and_door():
    with pytest.raises(ValueError, match="width >= 9 and height >= 5, got 8 x 5"):
        KeyDoorConfig(width=8, height=5)


def test_shortest_path_to_a_blocked_or_walled_off_cell_is_none():
    blocked = np.ones((7, 11), bool)  # the env's grids are walled all round
    blocked[1:-1, 1:-1] = False
    blocked[:, 5] = True  # the middle wall without its door
    assert shortest_path(blocked, (1, 1), (5, 3)) is None  # the goal is in the wall
    assert shortest_path(blocked, (1, 1), (8, 3)) is None  # the goal is behind it
    path = shortest_path(blocked, (1, 1), (4, 5))
    assert path is not None and len(path) == 8 and path[0] == (1, 1) and path[-1] == (4, 5)


def test_move_towards_needs_neighbouring_cells():
    a = move_towards([(2, 2), (3, 2)])
    assert MOVES[a] == (1, 0)
    with pytest.raises(ValueError, match=r"not neighbours"):
        move_towards([(2, 2), (4, 2)])
