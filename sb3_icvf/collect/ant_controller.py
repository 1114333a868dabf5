"""The AntMaze locomotion controller: export a trained SB3 SAC actor, load it, and steer the ant with it.

The controller was trained in :mod:`envs.maze.ant_direction`: its input is the ant's 29-d AntMaze
observation without x, y plus the unit commanded direction in the torso's heading frame (built from a
world-frame direction by :func:`envs.maze.ant_direction.controller_observation`). The shipped file holds
only what inference needs (the deterministic actor's weights and its observation/action spec) as a ``torch.save``
dict of plain data, readable with ``weights_only=True``. Inference runs in numpy: one small MLP per
step is faster there than through torch, which matters when driving a million steps.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from envs.maze.ant_direction import ANT_OBS_DIM, CONTROLLER_OBS_DIM, controller_observation
from sb3_icvf.checkpoint import atomic_save
from sb3_icvf.errors import CorruptFileError

FORMAT = "sb3-icvf-ant-controller"
VERSION = 1
#: What the controller's observation is, stored in the file and checked on load.
OBSERVATION_LAYOUT = "antmaze29-minus-xy+heading-frame-unit-direction"
#: The shipped controller's weights (trained by scripts/train_ant_controller.py --config full).
DEFAULT_CONTROLLER_PATH = (
    Path(__file__).resolve().parents[2] / "envs" / "maze" / "assets" / "ant_controller.pt"
)
_REQUIRED_KEYS = ("format", "version", "observation_layout", "obs_dim", "action_low", "action_high", "layers")
_ACTIVATIONS = {
    "ReLU": lambda x: np.maximum(x, 0.0),
    "Tanh": np.tanh,
    "ELU": lambda x: np.where(x > 0, x, np.expm1(x)),
}


def export_actor(model: Any, path: str | os.PathLike, *, info: Mapping[str, Any] | None = None) -> Path:
    """Atomically write the deterministic actor of an SB3 SAC ``model`` (MLP -> mu -> tanh) to ``path``.

    Stores the linear layers in order (``latent_pi`` then ``mu``), the hidden activation, the action
    bounds and the observation layout; ``info`` (e.g. training steps, env settings) is kept as given.
    """
    actor = model.actor
    obs_shape = tuple(model.observation_space.shape)
    if obs_shape != (CONTROLLER_OBS_DIM,):
        raise ValueError(
            f"the model's observation space is {obs_shape}, not the controller's ({CONTROLLER_OBS_DIM},)"
        )
    linears = [m for m in actor.latent_pi if isinstance(m, th.nn.Linear)] + [actor.mu]
    activations = {type(m).__name__ for m in actor.latent_pi if not isinstance(m, th.nn.Linear)}
    if len(activations) > 1 or not activations <= set(_ACTIVATIONS):
        raise ValueError(
            f"unsupported actor activations {sorted(activations)}; supported: {sorted(_ACTIVATIONS)}"
        )
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "observation_layout": OBSERVATION_LAYOUT,
        "obs_dim": CONTROLLER_OBS_DIM,
        "action_low": th.as_tensor(np.asarray(model.action_space.low, dtype=np.float32)),
        "action_high": th.as_tensor(np.asarray(model.action_space.high, dtype=np.float32)),
        "activation": activations.pop() if activations else "ReLU",
        "layers": [
            {"weight": m.weight.detach().cpu().float().clone(), "bias": m.bias.detach().cpu().float().clone()}
            for m in linears
        ],
        "info": dict(info or {}),
    }
    return atomic_save(payload, path)


class AntController:
    """The trained ant controller: ``act(ant_obs, direction)`` -> an Ant action in the action box.

    Load with :meth:`load`. ``act_towards(ant_obs, waypoint)`` steers to a point: the direction is the
    unit vector from the ant's (x, y) (the first two numbers of its observation) to the waypoint.
    """

    def __init__(self, payload: Mapping[str, Any], source: str = "<memory>") -> None:
        missing = [k for k in _REQUIRED_KEYS if k not in payload]
        if payload.get("format") != FORMAT or missing:
            raise ValueError(
                f"{source} is not an ant controller file (format {payload.get('format')!r}, missing {missing})"
            )
        if payload["version"] > VERSION:
            raise ValueError(
                f"{source} has format version {payload['version']}; this library reads <= {VERSION}"
            )
        if (
            payload["observation_layout"] != OBSERVATION_LAYOUT
            or int(payload["obs_dim"]) != CONTROLLER_OBS_DIM
        ):
            raise ValueError(
                f"{source} is a controller for another observation space ({payload['observation_layout']!r}, "
                f"{payload['obs_dim']}-d); this one needs {OBSERVATION_LAYOUT!r}, {CONTROLLER_OBS_DIM}-d"
            )
        self.weights = [np.asarray(layer["weight"], dtype=np.float32).T.copy() for layer in payload["layers"]]
        self.biases = [np.asarray(layer["bias"], dtype=np.float32).copy() for layer in payload["layers"]]
        if not self.weights or self.weights[0].shape[0] != CONTROLLER_OBS_DIM:
            raise ValueError(f"{source}: the first layer does not take a {CONTROLLER_OBS_DIM}-d input")
        for i in range(1, len(self.weights)):
            if self.weights[i].shape[0] != self.weights[i - 1].shape[1]:
                raise ValueError(f"{source}: layer {i} does not fit layer {i - 1}")
        self.action_low = np.asarray(payload["action_low"], dtype=np.float32)
        self.action_high = np.asarray(payload["action_high"], dtype=np.float32)
        if self.weights[-1].shape[1] != self.action_low.shape[0]:
            raise ValueError(
                f"{source}: the last layer gives {self.weights[-1].shape[1]} actions, the bounds have {self.action_low.shape[0]}"
            )
        self.activation = str(payload.get("activation", "ReLU"))
        if self.activation not in _ACTIVATIONS:
            raise ValueError(
                f"{source}: unknown activation {self.activation!r}; valid: {', '.join(_ACTIVATIONS)}"
            )
        self._act_fn = _ACTIVATIONS[self.activation]
        self.info = dict(payload.get("info", {}))
        self.source = source

    @classmethod
    def load(cls, path: str | os.PathLike = DEFAULT_CONTROLLER_PATH) -> AntController:
        """Read a controller file written by :func:`export_actor` (default: the shipped weights)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"ant controller checkpoint not found: {path}")
        try:
            payload = th.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises many types for truncated or foreign files
            raise CorruptFileError.from_exception(path, "ant controller file", exc) from exc
        if not isinstance(payload, dict):
            raise ValueError(f"{path} is not an ant controller file (holds a {type(payload).__name__})")
        return cls(payload, source=str(path))

    @property
    def action_dim(self) -> int:
        """Number of action components (8 for the ant)."""
        return int(self.action_low.shape[0])

    def act(self, ant_obs: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """Deterministic action(s) moving the ant along ``direction`` (world frame, any length > 0).

        ``ant_obs`` is the 29-d AntMaze observation (x, y first) or a batch (n, 29); ``direction`` (2,) or (n, 2).
        """
        x = controller_observation(ant_obs, direction).astype(np.float32)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = x @ w + b
            if i < len(self.weights) - 1:
                x = self._act_fn(x)
        squashed = np.tanh(x)
        return self.action_low + 0.5 * (squashed + 1.0) * (self.action_high - self.action_low)

    def act_towards(self, ant_obs: np.ndarray, waypoint: np.ndarray) -> np.ndarray:
        """Action(s) moving the ant straight to ``waypoint`` (x, y), from its (x, y) in ``ant_obs``."""
        ant_obs = np.asarray(ant_obs, dtype=np.float64)
        waypoint = np.asarray(waypoint, dtype=np.float64)
        if ant_obs.shape[-1:] != (ANT_OBS_DIM,):
            raise ValueError(
                f"the ant observation must end in {ANT_OBS_DIM} numbers, got shape {ant_obs.shape}"
            )
        if waypoint.shape != ant_obs.shape[:-1] + (2,):
            raise ValueError(
                f"the waypoint must have shape {ant_obs.shape[:-1] + (2,)}, got {waypoint.shape}"
            )
        return self.act(ant_obs, waypoint - ant_obs[..., :2])


__all__ = [
    "DEFAULT_CONTROLLER_PATH",
    "FORMAT",
    "OBSERVATION_LAYOUT",
    "VERSION",
    "AntController",
    "export_actor",
]
