"""Implicit Q-Learning (Kostrikov et al. 2021) as an offline SB3 ``OffPolicyAlgorithm``.

Three updates per gradient step, each a short method that reads against the paper:
V(s) by expectile regression on min_i Q_target_i(s, a); Q(s, a) by TD towards r + gamma V(s');
the actor by advantage-weighted regression, weights exp(beta (Q - V)) clipped at 100.
Defaults follow d3rlpy / CORL (expectile 0.7, temperature 3.0, lr 3e-4, batch 256, tau 0.005).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import torch as th
from gymnasium import spaces
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy

from sb3_icvf.algos.iql.policies import (
    CnnPolicy,
    IQLPolicy,
    MlpPolicy,
    MultiInputPolicy,
    mixture_log_prob,
    mixture_mode,
)
from sb3_icvf.algos.offline import OfflineAlgorithmMixin, as_augmentation
from sb3_icvf.data.augment import ImageAugmentation


class IQL(OfflineAlgorithmMixin, OffPolicyAlgorithm):
    """Offline IQL for continuous (Box) actions.

    :param policy: "MlpPolicy", "CnnPolicy", "MultiInputPolicy" or an ``IQLPolicy`` subclass.
    :param env: environment for the spaces and evaluation (never stepped by ``learn``).
    :param dataset: an ``OfflineDataset`` with Box actions (or attach later with ``set_dataset``).
    :param learning_rate: Adam learning rate of all three networks.
    :param batch_size: transitions per gradient step.
    :param tau: Polyak rate of the target Q network.
    :param gamma: discount.
    :param expectile: expectile of the value regression (0.7; the maze configs use 0.9).
    :param temperature: inverse temperature beta of the advantage weights (3.0; mazes use 10).
    :param max_weight: clip of exp(beta * advantage).
    :param actor_lr_schedule: "constant" or "cosine" (cosine decay of the actor's lr over learn()).
    :param train_critic: False trains the actor alone, skipping V's and Q's passes; only with temperature 0,
        where the weights are 1 whatever the critic says, so it is behaviour cloning at about a third of the
        cost (the actor learns exactly what it learns beside the critic).
    :param augmentation: image augmentation of every batch's observations and next observations, an
        :class:`~sb3_icvf.data.augment.ImageAugmentation` or its keys (e.g. ``{"pad": 4}``: DrQ's random shift);
        image observations only.
    :param passive_dataset: passive data for the representation regulariser.
    :param representation_alpha: weight of the ICVF loss added to V's loss each step (0 = off;
        the paper used 100 for Antmaze, 10 for XMagical).
    :param policy_kwargs: e.g. ``features_extractor_class=PretrainedFeaturesExtractor``,
        ``actor="gaussian"``, ``share_features_extractor=True`` (or ``share_critic_features_extractor=True``: V and Q
        share one encoder, the actor has its own).
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: IQLPolicy

    def __init__(
        self,
        policy: str | type[IQLPolicy],
        env: Any,
        dataset: Any = None,
        learning_rate: float = 3e-4,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        expectile: float = 0.7,
        temperature: float = 3.0,
        max_weight: float = 100.0,
        actor_lr_schedule: str = "constant",
        train_critic: bool = True,
        augmentation: dict[str, Any] | ImageAugmentation | None = None,
        passive_dataset: Any = None,
        representation_alpha: float = 0.0,
        policy_kwargs: dict[str, Any] | None = None,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if not 0.0 < expectile < 1.0:
            raise ValueError(f"expectile must lie in (0, 1), got {expectile}")
        if temperature < 0 or max_weight <= 0:
            raise ValueError("temperature must be >= 0 and max_weight > 0")
        if actor_lr_schedule not in ("constant", "cosine"):
            raise ValueError(f"unknown actor_lr_schedule {actor_lr_schedule!r}; valid: 'constant', 'cosine'")
        if not train_critic and temperature != 0:
            raise ValueError(f"train_critic=False needs temperature 0 (the actor's weights would come from an "
                             f"untrained critic), got temperature {temperature}")
        if not train_critic and representation_alpha > 0:
            raise ValueError("train_critic=False with representation_alpha > 0: the regulariser is added to V's "
                             "loss, which is not trained")
        self.augmentation = as_augmentation(augmentation)
        super().__init__(
            policy,
            env,
            learning_rate,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            **self.OFFLINE_KWARGS,  # the dataset is the buffer
            policy_kwargs=policy_kwargs,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            supported_action_spaces=(spaces.Box,),
            support_multi_env=False,
            sde_support=False,
        )
        self.expectile = expectile
        self.temperature = temperature
        self.max_weight = max_weight
        self.actor_lr_schedule = actor_lr_schedule
        self.train_critic = train_critic
        self.representation_alpha = representation_alpha
        if _init_setup_model:
            self._setup_model()
        if dataset is not None:
            self.set_dataset(dataset)
        if _init_setup_model and (passive_dataset is not None or representation_alpha > 0):
            self.set_passive_dataset(passive_dataset)

    def _representation_extractor(self) -> Any:
        return self.policy.vf_features_extractor

    def _setup_model(self) -> None:
        super()._setup_model()
        if not self.train_critic and self.policy.share_features_extractor:
            raise ValueError("train_critic=False with share_features_extractor=True: the shared encoder is trained "
                             "only by V's and Q's losses, so the actor would clone on a random encoder")
        self._learn_start, self._learn_total = 0, 1
        self._q_params = list(self.policy.q_net.parameters())
        self._q_target_params = list(self.policy.q_net_target.parameters())

    def _setup_learn(self, total_timesteps: int, *args: Any, **kwargs: Any) -> Any:
        out = super()._setup_learn(total_timesteps, *args, **kwargs)
        self._learn_start, self._learn_total = self.num_timesteps, max(out[0] - self.num_timesteps, 1)
        return out

    # ------------------------------------------------------------------ the three losses
    def value_loss(self, v: th.Tensor, target_q: th.Tensor) -> th.Tensor:
        """Expectile regression of V(s) on min_i Q_target_i(s, a)."""
        diff = target_q - v
        weight = th.where(diff < 0, 1.0 - self.expectile, self.expectile)
        return (weight * diff.square()).mean()

    def critic_loss(self, q: th.Tensor, rewards: th.Tensor, dones: th.Tensor, next_v: th.Tensor) -> th.Tensor:
        """TD regression of both Q heads towards r + gamma (1 - done) V(s')."""
        target = rewards + self.gamma * (1.0 - dones) * next_v
        return (q - target.unsqueeze(0)).square().mean(dim=1).sum()

    def actor_loss(self, obs: th.Tensor, actions: th.Tensor, advantage: th.Tensor,
                   features: th.Tensor | None = None) -> th.Tensor:
        """Advantage-weighted behaviour cloning: exp(beta A) (clipped) times the BC loss. ``features``: the shared
        encoder's output on ``obs`` when the caller has it (the actor reads it detached), so it is not recomputed."""
        weight = th.exp(self.temperature * advantage).clamp(max=self.max_weight)
        if self.policy.actor_type == "mixture":  # the mixture's negative log-likelihood of the data's action
            if features is None:
                features = self.policy.extract_features(obs, self.policy.pi_features_extractor)
            log_w, means, log_std = self.policy.mixture_from_features(features)  # one pass of the head
            self._actor_batch_std = mixture_mode(log_w, means).detach().std(0).mean()
            return (weight * -mixture_log_prob(log_w, means, log_std, actions)).mean()
        mean = self.policy.actor_mean(obs) if features is None else self.policy.actor_mean_from_features(features)
        self._actor_batch_std = mean.detach().std(0).mean()  # logged: 0 when the actor plays one action everywhere
        if self.policy.actor_type == "gaussian":
            log_std = self.policy.actor_log_std()
            bc = (((actions - mean) / log_std.exp()).square() / 2 + log_std + 0.5 * math.log(2 * math.pi)).sum(-1)
        else:
            bc = (mean - actions).square().sum(-1)
        return (weight * bc).mean()

    def extra_critic_loss(self) -> th.Tensor | None:
        """The representation regulariser's term, added to the V/Q loss (None when off)."""
        return None if self.regularizer is None else self.regularizer.loss()

    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.policy.critic_optimizer])
        if self.actor_lr_schedule == "cosine":
            done = (self.num_timesteps - self._learn_start) / self._learn_total
            for group in self.policy.actor_optimizer.param_groups:
                group["lr"] = self.lr_schedule(self._current_progress_remaining) * 0.5 * (1 + math.cos(math.pi * done))
        else:
            self._update_learning_rate([self.policy.actor_optimizer])
        p = self.policy
        if not self.train_critic:
            self._train_actor_only(gradient_steps, batch_size)
            return
        for _ in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            rewards, dones = data.rewards.squeeze(1), data.dones.squeeze(1)
            q_features = p.q_features(data.observations)
            with th.no_grad():
                target_q = p.q_values(q_features, data.actions, target=True).min(0).values
                next_v = p.value(data.next_observations)
            # a shared encoder: its features on the batch serve V and Q (and, detached, the actor when all three
            # share it), one pass instead of two or three
            v = p.value_from_features(q_features) if p.shares_critic_features else p.value(data.observations)
            q = p.q_values(q_features, data.actions)
            v_loss = self.value_loss(v, target_q)
            q_loss = self.critic_loss(q, rewards, dones, next_v)
            advantage = (target_q - v.detach()).detach()
            shared = q_features if p.share_features_extractor else None
            pi_loss = self.actor_loss(data.observations, data.actions, advantage, features=shared)
            extra = self.extra_critic_loss()
            # one backward for all three losses: the actor's parameters are disjoint from V's and Q's
            # (shared features reach the actor detached), so the gradients equal three separate passes
            loss = v_loss + q_loss + pi_loss if extra is None else v_loss + q_loss + pi_loss + extra
            p.critic_optimizer.zero_grad(set_to_none=True)
            p.actor_optimizer.zero_grad(set_to_none=True)
            loss.backward()
            p.critic_optimizer.step()
            p.actor_optimizer.step()
            if self.regularizer is not None:
                self.regularizer.step()
            with th.no_grad():  # the target must stay out of autograd (else each step chains onto the last)
                th._foreach_lerp_(self._q_target_params, self._q_params, self.tau)
            self._n_updates += 1
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/value_loss", float(v_loss.detach()))
        self.logger.record("train/critic_loss", float(q_loss.detach()))
        self.logger.record("train/actor_loss", float(pi_loss.detach()))
        self.logger.record("train/advantage", float(advantage.mean()))
        # the spread of the actor's (tanh) action over the batch: near 0 means it ignores the frames
        self.logger.record("train/actor_action_std", float(self._actor_batch_std))
        if extra is not None:
            self.logger.record("train/representation_loss", float(extra.detach()))

    def _train_actor_only(self, gradient_steps: int, batch_size: int) -> None:
        """Behaviour cloning steps (``train_critic=False``): the actor's loss with unit weights, V and Q untouched."""
        p = self.policy
        for _ in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            zero = th.zeros(data.actions.shape[0], device=self.device)
            pi_loss = self.actor_loss(data.observations, data.actions, zero)
            p.actor_optimizer.zero_grad(set_to_none=True)
            pi_loss.backward()
            p.actor_optimizer.step()
            self._n_updates += 1
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/actor_loss", float(pi_loss.detach()))
        self.logger.record("train/actor_action_std", float(self._actor_batch_std))

    def _excluded_save_params(self) -> list[str]:
        """The cached parameter lists are rebuilt by ``_setup_model``, and the last batch's logged statistic is
        not state (both kept out of the zip's pickled data)."""
        return [*super()._excluded_save_params(), "_q_params", "_q_target_params", "_actor_batch_std"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.actor_optimizer", "policy.critic_optimizer"], []


__all__ = ["IQL"]
