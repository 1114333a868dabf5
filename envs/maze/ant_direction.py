"""The ant rewarded for moving in a commanded direction: the env the AntMaze locomotion controller learns in.

OGBench's recipe for its ant expert, on the ant of gymnasium-robotics' ``AntMaze_*-v5``: the same
``Ant-v5`` model (gymnasium's ``ant.xml``, gear 150, ``frame_skip`` 5, ``dt`` 0.05) in an open arena.
The controller sees the ant's 29-d AntMaze observation (``qpos`` then ``qvel``, x and y first) *minus*
x and y, so it never depends on where it is, plus the unit commanded direction in the torso's heading
frame (the world direction rotated by minus the torso's yaw, so "ahead" means the same for every
heading and the policy need not learn the rotation): 29 numbers.
Reward: torso velocity . direction (world frame) + a healthy bonus - control and contact costs, Ant-v5's
terms with configurable weights (its defaults, 1.0 and 0.5, make standing still about as good as walking
slowly), the velocity term optionally capped at ``max_speed_reward``, optionally minus ``upright_weight * (1 - u)`` where ``u`` is the z component of the torso's up axis
(1 upright, -1 on its back); a new random direction every ``resample_interval`` steps. The episode ends at
``max_episode_steps``, when the torso's z leaves Ant-v5's healthy range, or when ``u < flip_threshold``: an
ant on its back can never get up, and in the maze such an episode is lost, so the controller must learn
that tipping over ends everything (Ant-v5's own height test misses it: an ant on its back rests inside
the range, while a hop above 1.0 is no fall, so the range's top is lifted by default).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

#: Length of the ant's AntMaze observation in D4RL's layout: qpos (15, x and y first) then qvel (14).
ANT_OBS_DIM = 29
#: Length of the controller's observation: the ant's observation without x, y (27) + a unit direction (2).
CONTROLLER_OBS_DIM = ANT_OBS_DIM - 2 + 2
#: Ant-v5 keyword arguments that give the 29-d (x, y first) observation of AntMaze's ant.
ANT_KWARGS: dict[str, Any] = {
    "exclude_current_positions_from_observation": False,
    "include_cfrc_ext_in_observation": False,
}


def unit_direction(vector: np.ndarray, *, eps: float = 1e-8) -> np.ndarray:
    """``vector`` scaled to length 1 (a zero vector stays zero: "no preferred direction")."""
    vector = np.asarray(vector, dtype=np.float64)
    if vector.shape != (2,):
        raise ValueError(f"a direction must have shape (2,), got {vector.shape}")
    if not np.all(np.isfinite(vector)):
        raise ValueError(f"a direction must be finite, got {vector}")
    norm = float(np.linalg.norm(vector))
    return vector / norm if norm > eps else np.zeros(2)


def torso_yaw(quaternion: np.ndarray) -> np.ndarray:
    """Yaw (rotation about world z) of MuJoCo quaternion(s) ``(w, x, y, z)``, shape (..., 4) -> (...)."""
    w, x, y, z = np.moveaxis(np.asarray(quaternion, dtype=np.float64), -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def torso_up_z(quaternion: np.ndarray) -> np.ndarray:
    """z component of the torso's up axis for MuJoCo quaternion(s) ``(w, x, y, z)``: 1 upright, < 0 upside down."""
    _, x, y, _ = np.moveaxis(np.asarray(quaternion, dtype=np.float64), -1, 0)
    return 1.0 - 2.0 * (x * x + y * y)


def to_heading_frame(direction: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """World-frame 2-d vector(s) ``direction`` (..., 2) expressed in the frame turned by ``yaw`` (...)."""
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = direction[..., 0], direction[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def controller_observation(ant_obs: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """The controller's input: the ant's 29-d observation(s) without x, y, then the unit direction(s)
    in the torso's heading frame.

    ``ant_obs`` is (29,) or (n, 29); ``direction`` (2,) or (n, 2) in the world frame, normalised here.
    Shared by the training env and the controller at run time, so both always build the same vector.
    """
    ant_obs = np.asarray(ant_obs, dtype=np.float64)
    direction = np.asarray(direction, dtype=np.float64)
    if ant_obs.shape[-1:] != (ANT_OBS_DIM,) or ant_obs.ndim not in (1, 2):
        raise ValueError(
            f"the ant observation must have shape ({ANT_OBS_DIM},) or (n, {ANT_OBS_DIM}) "
            f"(AntMaze's qpos + qvel, x and y first), got {ant_obs.shape}"
        )
    if direction.shape[-1:] != (2,) or direction.ndim != ant_obs.ndim:
        raise ValueError(
            f"the direction must have shape (2,) or (n, 2) to match the observation, got {direction.shape}"
        )
    if not (np.all(np.isfinite(ant_obs)) and np.all(np.isfinite(direction))):
        raise ValueError("the ant observation and the direction must be finite (found NaN or inf)")
    norm = np.linalg.norm(direction, axis=-1, keepdims=True)
    direction = np.where(norm > 1e-8, direction / np.maximum(norm, 1e-8), 0.0)
    local = to_heading_frame(direction, torso_yaw(ant_obs[..., 3:7]))
    return np.concatenate([ant_obs[..., 2:], local], axis=-1)


class AntDirectionEnv(gym.Wrapper):
    """Wraps ``Ant-v5`` (29-d observation): reward = velocity . commanded direction + alive - costs.

    The direction is drawn uniformly on the unit circle at reset and every ``resample_interval``
    steps from the env's own seeded RNG; ``info`` carries ``xy``, ``direction``, ``velocity``,
    ``up_z`` and ``flipped``. ``flip_threshold`` (None: off) ends the episode when the torso's up axis
    has z below it; ``upright_weight`` scales the tilt penalty ``1 - up_z``; ``max_speed_reward`` (None:
    off) caps the velocity term, so running faster than that earns nothing and risky gaits don't pay.
    """

    def __init__(
        self,
        env: gym.Env,
        resample_interval: int = 100,
        *,
        flip_threshold: float | None = None,
        upright_weight: float = 0.0,
        max_speed_reward: float | None = None,
    ) -> None:
        super().__init__(env)
        if env.observation_space.shape != (ANT_OBS_DIM,):
            raise ValueError(
                f"AntDirectionEnv needs the ant's {ANT_OBS_DIM}-d observation (make Ant-v5 with {ANT_KWARGS}), "
                f"got shape {env.observation_space.shape}"
            )
        if resample_interval < 1:
            raise ValueError(f"resample_interval must be >= 1, got {resample_interval}")
        if flip_threshold is not None and not -1.0 <= flip_threshold < 1.0:
            raise ValueError(
                f"flip_threshold must be in [-1, 1) (z of the torso's up axis), got {flip_threshold}"
            )
        if max_speed_reward is not None and not (np.isfinite(max_speed_reward) and max_speed_reward > 0):
            raise ValueError(f"max_speed_reward must be a positive speed or None, got {max_speed_reward}")
        if not (np.isfinite(upright_weight) and upright_weight >= 0):
            raise ValueError(f"upright_weight must be a finite number >= 0, got {upright_weight}")
        self.resample_interval = int(resample_interval)
        self.flip_threshold = None if flip_threshold is None else float(flip_threshold)
        self.upright_weight = float(upright_weight)
        self.max_speed_reward = None if max_speed_reward is None else float(max_speed_reward)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(CONTROLLER_OBS_DIM,), dtype=np.float64)
        self.direction = np.array([1.0, 0.0])
        self._steps = 0
        self._ant_obs = np.zeros(ANT_OBS_DIM)

    def _sample_direction(self) -> np.ndarray:
        angle = self.np_random.uniform(-np.pi, np.pi)
        return np.array([np.cos(angle), np.sin(angle)])

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the ant and draw a new direction."""
        obs, info = self.env.reset(**kwargs)
        self.direction = self._sample_direction()
        self._steps = 0
        self._ant_obs = obs
        return controller_observation(obs, self.direction), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Step the ant; the reward replaces Ant-v5's forward term with the commanded-direction term."""
        obs, _, terminated, truncated, info = self.env.step(action)
        velocity = np.array([info["x_velocity"], info["y_velocity"]])
        up_z = float(torso_up_z(obs[3:7]))
        flipped = self.flip_threshold is not None and up_z < self.flip_threshold
        progress = float(velocity @ self.direction)
        if self.max_speed_reward is not None:
            progress = min(progress, self.max_speed_reward)
        reward = (
            progress
            + (0.0 if flipped else info["reward_survive"])
            + info["reward_ctrl"]
            + info["reward_contact"]
            - self.upright_weight * (1.0 - up_z)
        )
        terminated = bool(terminated or flipped)
        info = {
            **info,
            "xy": obs[:2].copy(),
            "direction": self.direction.copy(),
            "velocity": velocity,
            "up_z": up_z,
            "flipped": flipped,
        }
        self._steps += 1
        if self._steps % self.resample_interval == 0:
            self.direction = self._sample_direction()
        self._ant_obs = obs
        return controller_observation(obs, self.direction), reward, terminated, truncated, info


def make_ant_direction_env(
    *,
    resample_interval: int = 100,
    max_episode_steps: int = 500,
    ctrl_cost_weight: float = 0.5,
    healthy_reward: float = 1.0,
    flip_threshold: float | None = None,
    upright_weight: float = 0.0,
    max_speed_reward: float | None = None,
    healthy_z_max: float | None = 1.0,
    render_mode: str | None = None,
) -> gym.Env:
    """``Ant-v5`` with AntMaze's observation layout, wrapped by :class:`AntDirectionEnv` and a time limit.

    ``ctrl_cost_weight``, ``healthy_reward`` and ``upright_weight`` only shape the reward (with Ant-v5's
    defaults, 0.5 and 1.0, standing still earns about as much as walking slowly, and SAC sits there);
    ``flip_threshold`` and ``healthy_z_max`` (Ant-v5's default 1.0; None: hops never end an episode)
    set when an episode ends. The physics stay AntMaze's.
    """
    healthy_z_max = float("inf") if healthy_z_max is None else float(healthy_z_max)
    if not healthy_z_max > 0.2:
        raise ValueError(f"healthy_z_max must exceed Ant-v5's lower bound 0.2, got {healthy_z_max}")
    ant = gym.make(
        "Ant-v5",
        max_episode_steps=max_episode_steps,
        render_mode=render_mode,
        ctrl_cost_weight=ctrl_cost_weight,
        healthy_reward=healthy_reward,
        healthy_z_range=(0.2, float(healthy_z_max)),
        **ANT_KWARGS,
    )
    return AntDirectionEnv(
        ant,
        resample_interval=resample_interval,
        flip_threshold=flip_threshold,
        upright_weight=upright_weight,
        max_speed_reward=max_speed_reward,
    )
