"""Goal-reaching rooms-and-doors gridworld as a Gymnasium environment."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.gridworld.layout import FOUR_ROOMS, GridLayout

OBS_TYPES = ("onehot", "rowcol")

_WALL_RGB = np.array([40, 40, 48], dtype=np.uint8)
_FLOOR_RGB = np.array([235, 235, 235], dtype=np.uint8)
_GOAL_RGB = np.array([60, 170, 75], dtype=np.uint8)
_AGENT_RGB = np.array([210, 50, 50], dtype=np.uint8)


class RoomsGridEnv(gym.Env):
    """Navigate a rooms-and-doors grid to a fixed goal cell.

    ## Action Space
    `Discrete(4)`: 0 up, 1 right, 2 down, 3 left. Moving into a wall (or off the grid) leaves the agent in place.

    ## Observation Space
    - `obs_type="onehot"`: `Box(0, 1, (n_states,), float32)`, a one-hot vector over the free cells
      (indexed row-major, as in `GridLayout.cells`).
    - `obs_type="rowcol"`: `Box(0, 1, (2,), float32)`, the agent's (row, col) normalised to [0, 1] by
      dividing by (height - 1, width - 1) of the full map (walls included).

    ## Rewards
    0 on the step that reaches the goal, -1 on every other step. (An optimal agent `d` steps away therefore
    earns `-(1 - gamma**(d - 1)) / (1 - gamma)`; the ICVF/hitting-value convention, which charges -1 for every
    step taken from a non-goal state, gives `-(1 - gamma**d) / (1 - gamma)` instead.)

    ## Starting State
    A free cell other than the goal, drawn uniformly from `self.np_random` (or `options={"start": (row, col)}`).

    ## Episode End
    Terminated when the agent reaches the goal. Truncated by `max_episode_steps` at registration (200).

    ## Arguments
    `layout` (ASCII map or `GridLayout`, default four rooms), `obs_type`, `goal` as (row, col) (default the
    bottom-right free cell, (11, 11) in four rooms), `render_mode` (`"rgb_array"` or None), `cell_pixels`.
    `info` carries the integer `state` and `goal` cell indices.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(
        self,
        layout: GridLayout | str = FOUR_ROOMS,
        obs_type: str = "onehot",
        goal: tuple[int, int] | None = None,
        render_mode: str | None = None,
        cell_pixels: int = 8,
    ) -> None:
        self.layout = layout if isinstance(layout, GridLayout) else GridLayout(layout)
        if self.layout.n_states < 2:
            raise ValueError("the gridworld needs at least two free cells (a start and a goal)")
        if obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type must be one of {OBS_TYPES}, got {obs_type!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        if cell_pixels < 1:
            raise ValueError(f"cell_pixels must be >= 1, got {cell_pixels}")
        self.obs_type = obs_type
        self.render_mode = render_mode
        self.cell_pixels = int(cell_pixels)
        n = self.layout.n_states
        self.goal = self.layout.index_of(*goal) if goal is not None else n - 1
        self.action_space = spaces.Discrete(self.layout.n_actions)
        shape = (n,) if obs_type == "onehot" else (2,)
        self.observation_space = spaces.Box(0.0, 1.0, shape=shape, dtype=np.float32)
        self._scale = np.array(
            [max(self.layout.height - 1, 1), max(self.layout.width - 1, 1)], dtype=np.float32
        )
        self.state = 0 if self.goal != 0 else 1

    def _obs(self) -> np.ndarray:
        """Observation for the current cell in the configured encoding."""
        if self.obs_type == "onehot":
            obs = np.zeros(self.layout.n_states, dtype=np.float32)
            obs[self.state] = 1.0
            return obs
        return self.layout.cells[self.state].astype(np.float32) / self._scale

    def _info(self) -> dict[str, Any]:
        return {"state": int(self.state), "goal": int(self.goal)}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        start = (options or {}).get("start")
        if start is not None:
            self.state = self.layout.index_of(*start)
        else:
            n = self.layout.n_states
            self.state = int((self.goal + self.np_random.integers(1, n)) % n)
        return self._obs(), self._info()

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}; expected an int in [0, {self.layout.n_actions})")
        self.state = int(self.layout.transition_table[self.state, int(action)])
        terminated = self.state == self.goal
        reward = 0.0 if terminated else -1.0
        return self._obs(), reward, terminated, False, self._info()

    def render(self) -> np.ndarray | None:
        """Return an (H*cell_pixels, W*cell_pixels, 3) uint8 image: dark walls, green goal, red agent."""
        if self.render_mode != "rgb_array":
            return None
        img = np.where(self.layout.walls[..., None], _WALL_RGB, _FLOOR_RGB).astype(np.uint8)
        gr, gc = self.layout.cells[self.goal]
        img[gr, gc] = _GOAL_RGB
        ar, ac = self.layout.cells[self.state]
        img[ar, ac] = _AGENT_RGB
        k = self.cell_pixels
        return np.repeat(np.repeat(img, k, axis=0), k, axis=1)
