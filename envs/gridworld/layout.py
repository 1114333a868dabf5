"""Grid layouts parsed from ASCII maps: free-cell indexing, transition tables and BFS distances."""

from __future__ import annotations

import numpy as np

WALL = "#"
FREE = "."

#: Action deltas as (d_row, d_col): 0 up, 1 right, 2 down, 3 left.
ACTION_DELTAS = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]], dtype=np.int64)
N_ACTIONS = len(ACTION_DELTAS)

#: Sutton, Precup & Singh (1999) four-rooms: 13x13 with outer walls, 104 free cells, four one-cell doors.
FOUR_ROOMS = """
#############
#.....#.....#
#.....#.....#
#...........#
#.....#.....#
#.....#.....#
##.####.....#
#.....###.###
#.....#.....#
#.....#.....#
#...........#
#.....#.....#
#############
"""


def _parse(ascii_map: str) -> np.ndarray:
    """Turn an ASCII map into a boolean wall array, rejecting malformed maps with a clear message."""
    lines = [line.strip() for line in ascii_map.strip().splitlines()]
    lines = [line for line in lines if line]
    if not lines:
        raise ValueError("grid map is empty")
    widths = {len(line) for line in lines}
    if len(widths) != 1:
        raise ValueError(f"grid map is not rectangular: row widths {sorted(widths)}")
    bad = sorted({ch for line in lines for ch in line} - {WALL, FREE})
    if bad:
        raise ValueError(
            f"grid map has unknown characters {bad}; use {WALL!r} for walls and {FREE!r} for free cells"
        )
    return np.array([[ch == WALL for ch in line] for line in lines], dtype=bool)


class GridLayout:
    """A rectangular grid of walls and free cells; free cells are the states, indexed in row-major order.

    Moving off the grid or into a wall leaves the agent where it is. The map must have at least one free
    cell and every free cell must be reachable from every other one (so BFS distances are finite).
    """

    n_actions: int = N_ACTIONS

    def __init__(self, ascii_map: str) -> None:
        walls = _parse(ascii_map)
        self.walls: np.ndarray = walls
        self.height, self.width = walls.shape
        self.cells: np.ndarray = np.argwhere(~walls).astype(np.int64)
        self.n_states: int = len(self.cells)
        if self.n_states == 0:
            raise ValueError("grid map has no free cells")
        index = np.full(walls.shape, -1, dtype=np.int64)
        index[self.cells[:, 0], self.cells[:, 1]] = np.arange(self.n_states)
        self._index = index
        self.transition_table: np.ndarray = self._build_transitions()
        self.distances: np.ndarray = self._build_distances()
        unreachable = np.flatnonzero(self.distances[0] < 0)
        if unreachable.size:
            shown = ", ".join(str(tuple(int(v) for v in self.cells[i])) for i in unreachable[:5])
            more = f" and {unreachable.size - 5} more" if unreachable.size > 5 else ""
            raise ValueError(
                f"grid map is disconnected: free cells {shown}{more} are unreachable from "
                f"{tuple(int(v) for v in self.cells[0])}"
            )
        for arr in (self.walls, self.cells, self._index, self.transition_table, self.distances):
            arr.setflags(write=False)

    def _build_transitions(self) -> np.ndarray:
        """Next-state index for every (state, action); blocked moves stay put."""
        target = self.cells[:, None, :] + ACTION_DELTAS[None, :, :]  # (n, A, 2)
        rows, cols = target[..., 0], target[..., 1]
        inside = (rows >= 0) & (rows < self.height) & (cols >= 0) & (cols < self.width)
        nxt = np.full(rows.shape, -1, dtype=np.int64)
        nxt[inside] = self._index[rows[inside], cols[inside]]
        stay = np.broadcast_to(np.arange(self.n_states)[:, None], nxt.shape)
        return np.where(nxt >= 0, nxt, stay)

    def _build_distances(self) -> np.ndarray:
        """All-pairs BFS distances (-1 where unreachable), expanding every source's frontier at once."""
        n = self.n_states
        adj = np.zeros((n, n), dtype=np.float32)
        adj[np.arange(n)[:, None], self.transition_table] = 1.0
        np.fill_diagonal(adj, 0.0)
        dist = np.full((n, n), -1, dtype=np.int64)
        np.fill_diagonal(dist, 0)
        reached = np.eye(n, dtype=bool)
        frontier = reached.copy()
        depth = 0
        while frontier.any():
            depth += 1
            frontier = ((frontier.astype(np.float32) @ adj) > 0) & ~reached
            dist[frontier] = depth
            reached |= frontier
        return dist

    def index_of(self, row: int, col: int) -> int:
        """State index of the free cell at (row, col); ValueError for walls or out-of-bounds cells."""
        if not (0 <= row < self.height and 0 <= col < self.width):
            raise ValueError(f"cell ({row}, {col}) is outside the {self.height}x{self.width} grid")
        idx = int(self._index[row, col])
        if idx < 0:
            raise ValueError(f"cell ({row}, {col}) is a wall")
        return idx

    def __repr__(self) -> str:
        return f"GridLayout(height={self.height}, width={self.width}, n_states={self.n_states})"
