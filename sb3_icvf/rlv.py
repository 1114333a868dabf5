"""RLV (Schmeckpeper et al. 2020): label passive data with an inverse model fitted on actionful data.

An inverse model p(a | s, s') is fitted on the actionful downstream transitions (regression for Box
actions, classification for Discrete ones); it labels every passive transition with an action, a reward
comes from a reward model fitted on the same actionful data (or from the task's own reward function),
and any offline learner (IQL, CQLSAC, CQLQRDQN) then trains on the actionful data plus the relabelled
passive data:

    data = rlv_dataset(actionful, passive, reward="model")      # or reward=task_reward(s, a, s')
    IQL("MlpPolicy", env, dataset=data).learn(20_000)

Unlike the representation methods, RLV needs actionful data before it can use any passive data. The
passive data carry no terminations: relabelled transitions bootstrap everywhere unless
``terminations`` are given.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space, preprocess_obs
from stable_baselines3.common.utils import get_device
from torch import nn

from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.nets.encoders import build_encoder

RewardFn = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
_CHUNK = 4096  # transitions labelled per forward pass


def _check_actionful(actionful: Any, what: str = "RLV") -> OfflineDataset:
    """The actionful dataset, or a clear error when there is none (RLV cannot start from passive data alone)."""
    if actionful is None:
        raise ValueError(
            f"{what} needs actionful data (an OfflineDataset with actions) to fit its inverse model, got None; "
            "RLV cannot label passive data without some actionful transitions"
        )
    if isinstance(actionful, PassiveDataset):
        raise TypeError(
            f"{what} needs actionful data, got a PassiveDataset (frames without actions); pass an OfflineDataset"
        )
    if not isinstance(actionful, OfflineDataset):
        if hasattr(actionful, "__len__") and len(actionful) == 0:
            raise ValueError(f"{what} needs actionful data, got an empty {type(actionful).__name__}")
        raise TypeError(f"{what} needs an OfflineDataset of actionful data, got {type(actionful).__name__}")
    if len(actionful) < 2:
        raise ValueError(f"{what} needs actionful data, got {len(actionful)} transitions")
    return actionful


def _check_same_observations(space: spaces.Space, frame_stack: int, passive: PassiveDataset, what: str) -> None:
    """Raise ValueError naming the difference when ``passive`` cannot go where ``space`` was fitted."""
    if not isinstance(passive, PassiveDataset):
        raise TypeError(f"passive data must be a PassiveDataset, got {type(passive).__name__}")
    if passive.observation_space != space:
        raise ValueError(
            f"observation space mismatch: the passive data have {passive.observation_space} but {what} has {space}"
        )
    if passive.frame_stack != frame_stack:
        raise ValueError(
            f"frame_stack mismatch: the passive data have frame_stack={passive.frame_stack} but {what} has {frame_stack}"
        )


class TransitionNet(nn.Module):
    """An encoder on s and s' (shared weights) and an MLP on [phi(s), phi(s') - phi(s), extra] -> outputs.

    Vector observations are standardised with the fitting data's statistics (kept as buffers); images are
    SB3-preprocessed (divided by 255) and go through the encoder ("nature", "impala" or "nature_release").
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        extra_dim: int,
        out_dim: int,
        hidden_dims: Sequence[int] = (256, 256),
        encoder: str | None = None,
        encoder_kwargs: dict[str, Any] | None = None,
        obs_mean: np.ndarray | None = None,
        obs_std: np.ndarray | None = None,
        frame_stack: int = 1,
    ) -> None:
        super().__init__()
        self.observation_space = observation_space
        self.frame_stack = frame_stack
        self.is_image = is_image_space(observation_space, check_channels=False)
        if encoder is None:
            encoder = "nature" if self.is_image else "mlp"
        self.encoder, dim = build_encoder(encoder, observation_space, **(encoder_kwargs or {}))
        shape = observation_space.shape
        mean = np.zeros(shape, np.float32) if obs_mean is None else np.asarray(obs_mean, np.float32)
        std = np.ones(shape, np.float32) if obs_std is None else np.asarray(obs_std, np.float32)
        self.register_buffer("obs_mean", th.as_tensor(mean))
        self.register_buffer("obs_std", th.as_tensor(np.maximum(std, 1e-6)))
        layers: list[nn.Module] = []
        width = 2 * dim + extra_dim
        for h in hidden_dims:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, out_dim))
        self.head = nn.Sequential(*layers)

    @property
    def device(self) -> th.device:
        return self.obs_mean.device

    def _features(self, obs: th.Tensor) -> th.Tensor:
        x = preprocess_obs(obs, self.observation_space).float()
        if not self.is_image:
            x = (x - self.obs_mean) / self.obs_std
        return self.encoder(x)

    def forward(self, obs: th.Tensor, next_obs: th.Tensor, extra: th.Tensor | None = None) -> th.Tensor:
        f, g = self._features(obs), self._features(next_obs)
        parts = [f, g - f] if extra is None else [f, g - f, extra]
        return self.head(th.cat(parts, dim=1))

    def tensor(self, x: np.ndarray) -> th.Tensor:
        return th.as_tensor(np.asarray(x), device=self.device)


class InverseModel(TransitionNet):
    """p(a | s, s'): class logits for Discrete actions, standardised action values for Box actions."""

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box | spaces.Discrete,
        action_mean: np.ndarray | None = None,
        action_std: np.ndarray | None = None,
        **kwargs: Any,
    ) -> None:
        if isinstance(action_space, spaces.Discrete):
            out = int(action_space.n)
        elif isinstance(action_space, spaces.Box):
            out = int(np.prod(action_space.shape))
        else:
            raise TypeError(f"the inverse model needs a Box or Discrete action space, got {action_space}")
        super().__init__(observation_space, 0, out, **kwargs)
        self.action_space = action_space
        self.discrete = isinstance(action_space, spaces.Discrete)
        a_mean = np.zeros(out, np.float32) if action_mean is None else np.asarray(action_mean, np.float32).reshape(-1)
        a_std = np.ones(out, np.float32) if action_std is None else np.asarray(action_std, np.float32).reshape(-1)
        self.register_buffer("action_mean", th.as_tensor(a_mean))
        self.register_buffer("action_std", th.as_tensor(np.maximum(a_std, 1e-6)))

    def loss(self, obs: th.Tensor, next_obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """Cross-entropy (Discrete) or squared error on standardised actions (Box)."""
        out = self(obs, next_obs)
        if self.discrete:
            return nn.functional.cross_entropy(out, actions.long().reshape(-1) - int(self.action_space.start))
        target = (actions.float().reshape(len(out), -1) - self.action_mean) / self.action_std
        return (out - target).square().sum(dim=1).mean()

    @th.no_grad()
    def predict(self, obs: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """Most likely (Discrete) or mean (Box, clipped to the bounds) action for each (s, s') pair."""
        self.eval()
        out = self(self.tensor(obs), self.tensor(next_obs))
        if self.discrete:
            return out.argmax(dim=1).cpu().numpy().astype(np.int64) + int(self.action_space.start)
        actions = (out * self.action_std + self.action_mean).cpu().numpy()
        actions = actions.reshape(len(actions), *self.action_space.shape)
        return np.clip(actions, self.action_space.low, self.action_space.high).astype(self.action_space.dtype)


class RewardModel(TransitionNet):
    """r(s, a, s') by regression on the actionful data's rewards (standardised)."""

    def __init__(
        self, observation_space: spaces.Box, action_space: spaces.Box | spaces.Discrete, reward_mean: float = 0.0,
        reward_std: float = 1.0, **kwargs: Any,
    ) -> None:
        self.action_dim = int(action_space.n) if isinstance(action_space, spaces.Discrete) else int(np.prod(action_space.shape))
        super().__init__(observation_space, self.action_dim, 1, **kwargs)
        self.action_space = action_space
        self.register_buffer("reward_mean", th.tensor(float(reward_mean)))
        self.register_buffer("reward_std", th.tensor(max(float(reward_std), 1e-6)))

    def _encode_actions(self, actions: th.Tensor) -> th.Tensor:
        space = self.action_space
        if isinstance(space, spaces.Discrete):
            return nn.functional.one_hot(actions.long().reshape(-1) - int(space.start), int(space.n)).float()
        a = actions.float().reshape(len(actions), -1)
        low, high = th.as_tensor(space.low, device=a.device).reshape(-1), th.as_tensor(space.high, device=a.device).reshape(-1)
        finite = th.isfinite(low) & th.isfinite(high)
        scaled = 2 * (a - low) / (high - low) - 1
        return th.where(finite, scaled, a)

    def loss(self, obs: th.Tensor, next_obs: th.Tensor, actions: th.Tensor, rewards: th.Tensor) -> th.Tensor:
        """Squared error on standardised rewards."""
        out = self(obs, next_obs, self._encode_actions(actions)).squeeze(1)
        return (out - (rewards.float() - self.reward_mean) / self.reward_std).square().mean()

    @th.no_grad()
    def predict(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """Predicted reward of each (s, a, s'), float32 ``(B,)``."""
        self.eval()
        out = self(self.tensor(obs), self.tensor(next_obs), self._encode_actions(self.tensor(actions)))
        return (out.squeeze(1) * self.reward_std + self.reward_mean).cpu().numpy().astype(np.float32)


def _observation_stats(dataset: OfflineDataset, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of up to ``n`` sampled observations (vectors; images get 0 / 1, they are only scaled)."""
    if is_image_space(dataset.observation_space, check_channels=False):
        shape = dataset.observation_space.shape
        return np.zeros(shape, np.float32), np.ones(shape, np.float32)
    obs = dataset.get(rng.integers(0, len(dataset), size=min(n, len(dataset))))["observations"]
    return obs.mean(axis=0), obs.std(axis=0)


def _fit(net: nn.Module, loss: Callable[[dict[str, th.Tensor]], th.Tensor], dataset: OfflineDataset, steps: int,
         batch_size: int, learning_rate: float, weight_decay: float, rng: np.random.Generator) -> list[float]:
    """Adam on uniform transition batches; returns the loss of every step."""
    if isinstance(steps, bool) or int(steps) != steps or steps <= 0:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    opt = th.optim.Adam(net.parameters(), lr=learning_rate, weight_decay=weight_decay)
    net.train()
    losses = []
    device = next(net.buffers()).device
    for _ in range(int(steps)):
        batch = dataset.get(rng.integers(0, len(dataset), size=batch_size))
        value = loss({k: th.as_tensor(np.asarray(v), device=device) for k, v in batch.items()})
        opt.zero_grad(set_to_none=True)
        value.backward()
        opt.step()
        losses.append(float(value.detach()))
    net.eval()
    return losses


def fit_inverse_model(
    actionful: OfflineDataset,
    *,
    steps: int = 5_000,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    weight_decay: float = 0.0,
    hidden_dims: Sequence[int] = (256, 256),
    encoder: str | None = None,
    encoder_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    device: th.device | str = "auto",
) -> InverseModel:
    """Fit p(a | s, s') on actionful transitions: classification for Discrete, regression for Box actions.

    ``encoder``: "mlp" (vectors, the default for them), "nature" (the default for images), "impala" or
    "nature_release".
    The returned model's ``losses`` holds the training loss of every step.
    """
    actionful = _check_actionful(actionful, "fit_inverse_model")
    th.manual_seed(seed)
    rng = np.random.default_rng(seed)
    obs_mean, obs_std = _observation_stats(actionful, 10_000, rng)
    space = actionful.action_space
    a_mean = a_std = None
    if isinstance(space, spaces.Box):
        acts = actionful.actions.reshape(len(actionful), -1)
        a_mean, a_std = acts.mean(axis=0), acts.std(axis=0)
    model = InverseModel(
        actionful.observation_space, space, a_mean, a_std, hidden_dims=hidden_dims, encoder=encoder,
        encoder_kwargs=encoder_kwargs, obs_mean=obs_mean, obs_std=obs_std, frame_stack=actionful.frame_stack,
    ).to(get_device(device))
    model.losses = _fit(
        model, lambda b: model.loss(b["observations"], b["next_observations"], b["actions"]), actionful, steps,
        batch_size, learning_rate, weight_decay, rng,
    )
    return model


def fit_reward_model(
    actionful: OfflineDataset,
    *,
    steps: int = 5_000,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    weight_decay: float = 0.0,
    hidden_dims: Sequence[int] = (256, 256),
    encoder: str | None = None,
    encoder_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    device: th.device | str = "auto",
) -> RewardModel:
    """Fit r(s, a, s') on the actionful transitions' rewards (squared error, standardised targets)."""
    actionful = _check_actionful(actionful, "fit_reward_model")
    th.manual_seed(seed)
    rng = np.random.default_rng(seed)
    obs_mean, obs_std = _observation_stats(actionful, 10_000, rng)
    model = RewardModel(
        actionful.observation_space, actionful.action_space, float(actionful.rewards.mean()),
        float(actionful.rewards.std()), hidden_dims=hidden_dims, encoder=encoder, encoder_kwargs=encoder_kwargs,
        obs_mean=obs_mean, obs_std=obs_std, frame_stack=actionful.frame_stack,
    ).to(get_device(device))
    model.losses = _fit(
        model,
        lambda b: model.loss(b["observations"], b["next_observations"], b["actions"], b["rewards"]),
        actionful, steps, batch_size, learning_rate, weight_decay, rng,
    )
    return model


def relabel(
    passive: PassiveDataset,
    inverse_model: InverseModel,
    reward: RewardModel | RewardFn | float,
    *,
    terminations: np.ndarray | None = None,
) -> OfflineDataset:
    """Label every passive transition with the inverse model's action and a reward; the frames are shared.

    ``reward``: a fitted :class:`RewardModel`, the task's reward as a callable ``f(obs, actions, next_obs)
    -> (B,)`` on batches (observations in ``observation_space`` layout, actions in the action space), or a
    constant. ``terminations`` (per passive transition) default to none: every relabelled transition bootstraps.
    """
    if not isinstance(inverse_model, InverseModel):
        raise TypeError(f"inverse_model must be an InverseModel (see fit_inverse_model), got {type(inverse_model).__name__}")
    _check_same_observations(inverse_model.observation_space, inverse_model.frame_stack, passive,
                             "the inverse model (fitted on the actionful data)")
    if isinstance(reward, RewardModel):
        _check_same_observations(reward.observation_space, reward.frame_stack, passive, "the reward model")
        if reward.action_space != inverse_model.action_space:
            raise ValueError(
                f"action space mismatch: the reward model has {reward.action_space}, the inverse model "
                f"{inverse_model.action_space}"
            )
    elif reward is None or not (callable(reward) or isinstance(reward, int | float)) or isinstance(reward, bool):
        raise TypeError(f"reward must be a RewardModel, a callable f(obs, actions, next_obs) or a number, got {reward!r}")
    rows = passive.transition_indices
    if len(rows) < 2:
        raise ValueError(f"the passive data have {len(rows)} transitions; at least 2 are needed")
    actions, rewards = [], []
    for start in range(0, len(rows), _CHUNK):
        r = rows[start : start + _CHUNK]
        obs, nxt = passive.get(r), passive.get(r + 1)
        a = inverse_model.predict(obs, nxt)
        if isinstance(reward, RewardModel):
            rew = reward.predict(obs, a, nxt)
        elif callable(reward):
            rew = np.asarray(reward(obs, a, nxt), dtype=np.float32).reshape(-1)
            if len(rew) != len(r):
                raise ValueError(f"the reward function returned {len(rew)} rewards for a batch of {len(r)} transitions")
        else:
            rew = np.full(len(r), float(reward), np.float32)
        actions.append(a)
        rewards.append(rew)
    term = np.zeros(len(rows), dtype=bool) if terminations is None else terminations
    return OfflineDataset(
        passive, np.concatenate(actions), np.concatenate(rewards), term, action_space=inverse_model.action_space
    )


def rlv_dataset(
    actionful: OfflineDataset | None,
    passive: PassiveDataset,
    *,
    reward: RewardModel | RewardFn | float | str = "model",
    inverse_model: InverseModel | None = None,
    inverse_kwargs: dict[str, Any] | None = None,
    reward_kwargs: dict[str, Any] | None = None,
    names: tuple[str, str] = ("actionful", "passive"),
) -> OfflineDataset:
    """The actionful data followed by the relabelled passive data, for any offline learner.

    ``reward="model"`` fits a :class:`RewardModel` on the actionful data (``reward_kwargs`` go to
    :func:`fit_reward_model`); otherwise ``reward`` is passed to :func:`relabel`. The inverse model is fitted
    here (``inverse_kwargs`` go to :func:`fit_inverse_model`) unless one is given. Source labels ``names``
    tell the two parts apart (``dataset.passive().sources``).
    """
    actionful = _check_actionful(actionful)
    _check_same_observations(actionful.observation_space, actionful.frame_stack, passive, "the actionful data")
    if inverse_model is None:
        inverse_model = fit_inverse_model(actionful, **(inverse_kwargs or {}))
    elif inverse_model.action_space != actionful.action_space:
        raise ValueError(
            f"action space mismatch: the inverse model has {inverse_model.action_space}, the actionful data "
            f"{actionful.action_space}"
        )
    if isinstance(reward, str):
        if reward != "model":
            raise ValueError(f"reward must be 'model', a RewardModel, a callable or a number, got {reward!r}")
        reward = fit_reward_model(actionful, **(reward_kwargs or {}))
    relabelled = relabel(passive, inverse_model, reward)
    return OfflineDataset.concatenate([actionful, relabelled], names=list(names))


__all__ = [
    "InverseModel",
    "RewardModel",
    "TransitionNet",
    "fit_inverse_model",
    "fit_reward_model",
    "relabel",
    "rlv_dataset",
]
