"""Conservative Q-Learning on SB3's SAC for continuous actions, trained offline (Kumar et al. 2020).

Critic loss = twin TD loss towards ``r + gamma (1 - done) min_i Q_target_i(s', a' ~ pi)`` plus the CQL(H)
term ``alpha * (logsumexp_a Q(s, a) - Q(s, a_data))`` for each critic. The logsumexp over actions is
estimated by importance sampling (CORL's reference form) from ``cql_n_actions`` uniform actions
(density ``0.5 ** action_dim`` on [-1, 1]) and as many policy actions at s and at s' (their densities
from the policy); ``cql_temp`` scales it. ``alpha`` is fixed (``cql_alpha``) or, with a target action gap,
``cql_alpha * alpha'`` with alpha' tuned by dual gradient descent (Lagrange). The actor and SAC's
entropy coefficient update as in SB3's SAC.

With ``policy_kwargs=dict(share_features_extractor=True)`` one encoder serves the critic and the actor
(the paper's XMagical setting, as in DrQ): the critic's loss trains it, the actor reads its features
detached, so the actor's loss never moves it. (SB3's own SAC does the opposite when sharing: there the
actor trains the encoder.) The target critic keeps its own encoder copy, updated by Polyak averaging.

Paired arms: the policy initialises each extractor and each head (the actor's MLP, mean and log-std
layers, every Q head) on its own seeded RNG (:class:`~sb3_icvf.algos.iql.policies.ComponentRNG`), so
within a seed the heads start from the same parameters whichever extractor the arm uses, as long as
their shapes match.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.policies import BasePolicy, ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, NatureCNN
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.sac.policies import Actor, SACPolicy

from sb3_icvf.algos.iql.policies import ComponentRNG
from sb3_icvf.algos.offline import OfflineAlgorithmMixin, as_augmentation
from sb3_icvf.data.augment import ImageAugmentation


def _require_box(action_space: Any, what: str) -> None:
    """Raise a clear error for a non-Box action space (CQLSAC's actor is a squashed Gaussian)."""
    if not isinstance(action_space, spaces.Box):
        raise ValueError(
            f"CQLSAC needs a continuous (Box) action space, but {what} has {action_space}; "
            "use CQLQRDQN for discrete actions"
        )


class DetachableActor(Actor):
    """SB3's SAC actor that can read its features extractor's output detached (a shared encoder)."""

    def __init__(self, *args: Any, detach_features: bool = False, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.detach_features = detach_features

    def extract_features(self, obs: PyTorchObs, features_extractor: BaseFeaturesExtractor) -> th.Tensor:
        """Features as in SB3, cut from the encoder's graph when it is shared with the critic."""
        features = super().extract_features(obs, features_extractor)
        return features.detach() if self.detach_features else features


class CQLSACPolicy(SACPolicy):
    """SAC's policy (squashed Gaussian actor, twin critic) with a DrQ-style shared encoder option.

    :param share_features_extractor: one features extractor for the critic and the actor; the critic's
        loss trains it and the actor reads it detached (not SB3's SAC semantics, where the actor trains it).

    Each extractor and head is initialised on its own seeded RNG (see :class:`ComponentRNG`), so the heads'
    initial parameters do not depend on the extractor built before them.
    """

    #: the actor's heads, each re-initialised on its own RNG (``log_std`` is a plain parameter with gSDE)
    ACTOR_HEADS: ClassVar[tuple[str, ...]] = ("latent_pi", "mu", "log_std")

    actor: DetachableActor

    def _build(self, lr_schedule: Schedule) -> None:
        # the critic always runs its extractor with gradients: it owns the encoder, shared or not
        self.critic_kwargs["share_features_extractor"] = False
        # SB3's actor and critic build their heads in one constructor; each is built on a forked RNG and its
        # heads are then re-initialised on their own, so no head depends on the extractor's size or draws
        rng = ComponentRNG()
        with rng("actor.features_extractor"):
            actor_extractor = self.make_features_extractor()
        with rng("actor"):
            self.actor = self.make_actor(actor_extractor)
        for name in self.ACTOR_HEADS:
            head = getattr(self.actor, name)
            if isinstance(head, th.nn.Module):
                rng.reset_parameters(head, f"actor.{name}")
        if self.share_features_extractor:
            critic_extractor = self.actor.features_extractor
            actor_params = [p for name, p in self.actor.named_parameters() if not name.startswith("features_extractor.")]
        else:
            with rng("critic.features_extractor"):
                critic_extractor = self.make_features_extractor()
            actor_params = list(self.actor.parameters())
        with rng("critic"):
            self.critic = self.make_critic(features_extractor=critic_extractor)
        for i, q_net in enumerate(self.critic.q_networks):
            rng.reset_parameters(q_net, f"critic.qf{i}")
        self.actor.optimizer = self.optimizer_class(actor_params, lr=lr_schedule(1), **self.optimizer_kwargs)
        self.critic.optimizer = self.optimizer_class(self.critic.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)
        with rng("critic_target"):  # its draws are discarded: it starts as a copy of the critic
            self.critic_target = self.make_critic(features_extractor=None)  # its own encoder copy
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic_target.requires_grad_(False)
        self.critic_target.set_training_mode(False)

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> DetachableActor:
        kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return DetachableActor(**kwargs, detach_features=self.share_features_extractor).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(share_features_extractor=self.share_features_extractor)
        return data

    def q_heads(self, features: th.Tensor, actions: th.Tensor, target: bool = False) -> th.Tensor:
        """Every critic head on ``concat(features, actions)``, ``(n_critics, *batch)`` for actions ``(*batch, A)``."""
        critic = self.critic_target if target else self.critic
        if actions.dim() == 3:  # (B, N, A): several actions per state
            features = features.unsqueeze(1).expand(-1, actions.shape[1], -1)
        x = th.cat([features, actions], dim=-1)
        return th.stack([q(x).squeeze(-1) for q in critic.q_networks])


class CnnPolicy(CQLSACPolicy):
    """CQLSAC policy for image observations (Nature CNN by default)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("features_extractor_class", NatureCNN)
        super().__init__(*args, **kwargs)


class MultiInputPolicy(CQLSACPolicy):
    """CQLSAC policy for dict observations (SB3's CombinedExtractor by default)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("features_extractor_class", CombinedExtractor)
        super().__init__(*args, **kwargs)


MlpPolicy = CQLSACPolicy


class CQLSAC(OfflineAlgorithmMixin, SAC):
    """Offline CQL(H) on SAC for continuous (Box) actions.

    :param policy: "MlpPolicy", "CnnPolicy", "MultiInputPolicy" or a ``CQLSACPolicy`` subclass.
    :param env: environment for the spaces and evaluation (never stepped by ``learn``).
    :param dataset: an ``OfflineDataset`` with Box actions (or attach later with ``set_dataset``).
    :param learning_rate: Adam learning rate of the critic (and of the actor, unless ``actor_learning_rate``).
    :param actor_learning_rate: a fixed actor learning rate (CORL uses 3e-5 against the critic's 3e-4).
    :param batch_size: transitions per gradient step.
    :param tau: Polyak rate of the target critic.
    :param gamma: discount.
    :param ent_coef: SAC's entropy coefficient ("auto" = tuned towards ``target_entropy``, or a float).
    :param target_entropy: SAC's target entropy ("auto" = -action_dim).
    :param target_update_interval: gradient steps between target updates.
    :param cql_alpha: weight of the CQL term (fixed; with the Lagrange variant the weight is
        ``cql_alpha * alpha'``, as in CORL).
    :param cql_n_actions: uniform actions, and policy actions at s and at s', per state in the logsumexp.
    :param cql_temp: temperature of the logsumexp.
    :param with_lagrange: tune alpha' so that the CQL gap approaches ``cql_target_action_gap``
        (default: on exactly when a target gap is given).
    :param cql_target_action_gap: the Lagrange target of ``logsumexp Q - Q(data)``.
    :param cql_alpha_lr: Adam learning rate of log alpha'.
    :param cql_importance_sample: importance-sampled logsumexp (else a plain logsumexp over the sampled
        actions plus the data action).
    :param backup_entropy: subtract the entropy bonus in the TD target (CORL's default: no).
    :param bc_steps: gradient steps of behaviour cloning before SAC's actor loss: the actor maximises the
        data actions' log-likelihood (with the entropy bonus) while the critic trains as usual (the CQL
        reference's ``policy_eval_start``, CORL's ``bc_steps``; 0 = off).
    :param augmentation: image augmentation of every batch's observations and next observations (an
        :class:`~sb3_icvf.data.augment.ImageAugmentation` or its keys, e.g. ``{"pad": 4}``: DrQ's random shift).
    :param passive_dataset: passive data for the representation regulariser.
    :param representation_alpha: weight of the ICVF loss added to the critic's loss each step (0 = off).
    :param policy_kwargs: e.g. ``features_extractor_class=PretrainedFeaturesExtractor``,
        ``share_features_extractor=True`` (critic-trained encoder, actor detached), ``net_arch``.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: CQLSACPolicy
    actor: DetachableActor
    critic: ContinuousCritic
    critic_target: ContinuousCritic

    def __init__(
        self,
        policy: str | type[CQLSACPolicy],
        env: Any,
        dataset: Any = None,
        learning_rate: float = 3e-4,
        actor_learning_rate: float | None = None,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        ent_coef: str | float = "auto",
        target_entropy: str | float = "auto",
        target_update_interval: int = 1,
        cql_alpha: float = 5.0,
        cql_n_actions: int = 10,
        cql_temp: float = 1.0,
        with_lagrange: bool | None = None,
        cql_target_action_gap: float | None = None,
        cql_alpha_lr: float = 3e-4,
        cql_importance_sample: bool = True,
        backup_entropy: bool = False,
        bc_steps: int = 0,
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
        if cql_alpha < 0:
            raise ValueError(f"cql_alpha must be >= 0, got {cql_alpha}")
        if isinstance(cql_n_actions, bool) or int(cql_n_actions) != cql_n_actions or cql_n_actions < 1:
            raise ValueError(f"cql_n_actions must be a positive integer, got {cql_n_actions!r}")
        if cql_temp <= 0:
            raise ValueError(f"cql_temp must be positive, got {cql_temp}")
        if with_lagrange is None:
            with_lagrange = cql_target_action_gap is not None
        if with_lagrange and cql_target_action_gap is None:
            raise ValueError("with_lagrange=True needs cql_target_action_gap (the gap alpha' is tuned towards)")
        if not with_lagrange and cql_target_action_gap is not None:
            raise ValueError("cql_target_action_gap applies only with with_lagrange=True")
        if isinstance(bc_steps, bool) or int(bc_steps) != bc_steps or bc_steps < 0:
            raise ValueError(f"bc_steps must be a non-negative integer, got {bc_steps!r}")
        if actor_learning_rate is not None and actor_learning_rate <= 0:
            raise ValueError(f"actor_learning_rate must be positive, got {actor_learning_rate}")
        self.cql_alpha = float(cql_alpha)
        self.cql_n_actions = int(cql_n_actions)
        self.cql_temp = float(cql_temp)
        self.with_lagrange = bool(with_lagrange)
        self.cql_target_action_gap = None if cql_target_action_gap is None else float(cql_target_action_gap)
        self.cql_alpha_lr = cql_alpha_lr
        self.cql_importance_sample = cql_importance_sample
        self.backup_entropy = backup_entropy
        self.bc_steps = int(bc_steps)
        self.augmentation = as_augmentation(augmentation)
        self.actor_learning_rate = actor_learning_rate
        self.representation_alpha = representation_alpha
        self.log_cql_alpha: th.Tensor | None = None
        self.cql_alpha_optimizer: th.optim.Adam | None = None
        super().__init__(
            policy,
            env,
            learning_rate,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            **self.OFFLINE_KWARGS,  # the dataset is the buffer
            ent_coef=ent_coef,
            target_update_interval=target_update_interval,
            target_entropy=target_entropy,
            policy_kwargs=policy_kwargs,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=_init_setup_model,
        )
        if dataset is not None:
            self.set_dataset(dataset)
        if _init_setup_model and (passive_dataset is not None or representation_alpha > 0):
            self.set_passive_dataset(passive_dataset)

    @staticmethod
    def _wrap_env(env: Any, verbose: int = 0, monitor_wrapper: bool = True) -> VecEnv:
        """SB3's env wrapping, refusing a non-Box action space with a clear error first."""
        _require_box(env.action_space, "the env")
        return SAC._wrap_env(env, verbose, monitor_wrapper)

    def _check_dataset(self, dataset: Any) -> None:
        if dataset is not None and hasattr(dataset, "action_space"):
            _require_box(dataset.action_space, "the offline dataset")
        super()._check_dataset(dataset)

    def _representation_extractor(self) -> Any:
        return self.policy.critic.features_extractor

    def _setup_model(self) -> None:
        super()._setup_model()
        self._critic_params = list(self.critic.parameters())
        self._critic_target_params = list(self.critic_target.parameters())
        if self.with_lagrange:
            self.log_cql_alpha = th.zeros(1, device=self.device, requires_grad=True)
            self.cql_alpha_optimizer = th.optim.Adam([self.log_cql_alpha], lr=self.cql_alpha_lr)

    # ------------------------------------------------------------------ the CQL term
    def current_cql_alpha(self) -> th.Tensor:
        """The CQL weight now: ``cql_alpha``, or ``cql_alpha * alpha'`` with the Lagrange multiplier."""
        if self.log_cql_alpha is None:
            return th.tensor(self.cql_alpha, device=self.device)
        return self.cql_alpha * self.log_cql_alpha.detach().exp().clamp(0.0, 1e6)

    def _sample_policy(self, mean: th.Tensor, log_std: th.Tensor, n: int) -> tuple[th.Tensor, th.Tensor]:
        """``n`` squashed-Gaussian actions per state and their log-densities, ``(B, n, A)`` and ``(B, n)``."""
        b, a = mean.shape
        actions, log_prob = self.actor.action_dist.log_prob_from_params(
            mean.repeat_interleave(n, dim=0), log_std.repeat_interleave(n, dim=0)
        )
        return actions.reshape(b, n, a), log_prob.reshape(b, n)

    def cql_gap(
        self,
        q_features: th.Tensor,
        q_data: th.Tensor,
        pi_params: tuple[th.Tensor, th.Tensor],
        next_pi_params: tuple[th.Tensor, th.Tensor],
    ) -> th.Tensor:
        """Per critic, ``mean_s [temp * logsumexp_a(Q(s, a) / temp) - Q(s, a_data)]``, ``(n_critics,)``."""
        b, n = q_features.shape[0], self.cql_n_actions
        action_dim = int(np.prod(self.action_space.shape))
        with th.no_grad():
            random_actions = th.empty(b, n, action_dim, device=self.device).uniform_(-1.0, 1.0)
            pi_actions, pi_log_prob = self._sample_policy(*pi_params, n)
            next_actions, next_log_prob = self._sample_policy(*next_pi_params, n)
        actions = th.cat([random_actions, next_actions, pi_actions], dim=1)  # (B, 3n, A)
        q = self.policy.q_heads(q_features, actions)  # (n_critics, B, 3n)
        if self.cql_importance_sample:
            log_density = th.cat(
                [th.full((b, n), action_dim * math.log(0.5), device=self.device), next_log_prob, pi_log_prob], dim=1
            )
            q = q - log_density
        else:
            q = th.cat([q, q_data.unsqueeze(-1)], dim=-1)
        ood = th.logsumexp(q / self.cql_temp, dim=-1) * self.cql_temp  # (n_critics, B)
        return (ood - q_data).mean(dim=1)

    # ------------------------------------------------------------------ the update
    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        self.policy.set_training_mode(True)
        optimizers = [self.critic.optimizer]
        if self.actor_learning_rate is None:
            optimizers.append(self.actor.optimizer)
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        self._update_learning_rate(optimizers)
        if self.actor_learning_rate is not None:
            for group in self.actor.optimizer.param_groups:
                group["lr"] = self.actor_learning_rate
        p = self.policy
        for _ in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            mean, log_std, _ = self.actor.get_action_dist_params(data.observations)
            actions_pi, log_prob = self.actor.action_dist.log_prob_from_params(mean, log_std)
            log_prob = log_prob.reshape(-1, 1)

            # SAC's entropy coefficient
            ent_coef_loss = None
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = th.exp(self.log_ent_coef.detach())
                ent_coef_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()
            else:
                ent_coef = self.ent_coef_tensor

            # critic: TD towards the target's min over heads, plus the CQL term
            with th.no_grad():
                next_mean, next_log_std, _ = self.actor.get_action_dist_params(data.next_observations)
                next_actions, next_log_prob = self.actor.action_dist.log_prob_from_params(next_mean, next_log_std)
                next_features = self.critic_target.extract_features(data.next_observations, self.critic_target.features_extractor)
                next_q = p.q_heads(next_features, next_actions, target=True).min(dim=0).values.unsqueeze(1)
                if self.backup_entropy:
                    next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
                target_q = data.rewards + (1 - data.dones) * self.gamma * next_q
            q_features = self.critic.extract_features(data.observations, self.critic.features_extractor)
            q_data = p.q_heads(q_features, data.actions)  # (n_critics, B)
            td_loss = (q_data - target_q.squeeze(1)).square().mean(dim=1).sum()
            gap = self.cql_gap(q_features, q_data, (mean.detach(), log_std.detach()), (next_mean, next_log_std))
            cql_weight = self.current_cql_alpha()
            if self.with_lagrange:
                assert self.log_cql_alpha is not None and self.cql_alpha_optimizer is not None
                cql_loss = (cql_weight * (gap - self.cql_target_action_gap)).sum()
                # dual ascent: alpha' grows while the gap exceeds its target
                alpha_loss = -0.5 * (
                    self.cql_alpha * self.log_cql_alpha.exp().clamp(0.0, 1e6) * (gap.detach() - self.cql_target_action_gap)
                ).sum()
                self.cql_alpha_optimizer.zero_grad()
                alpha_loss.backward()
                self.cql_alpha_optimizer.step()
            else:
                cql_loss = (cql_weight * gap).sum()
            critic_loss = td_loss + cql_loss
            extra = None if self.regularizer is None else self.regularizer.loss()
            if extra is not None:
                critic_loss = critic_loss + extra
            self.critic.optimizer.zero_grad(set_to_none=True)
            critic_loss.backward()
            self.critic.optimizer.step()
            if self.regularizer is not None:
                self.regularizer.step()

            # actor: SAC's loss on the updated critic, whose features it reads detached (behaviour cloning first)
            if self._n_updates < self.bc_steps:
                actor_loss = self.bc_actor_loss(mean, log_std, data.actions, log_prob, ent_coef)
            else:
                actor_loss = self.actor_loss(data.observations, actions_pi, log_prob, ent_coef)
            self.actor.optimizer.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor.optimizer.step()

            self._n_updates += 1
            if self._n_updates % self.target_update_interval == 0:
                with th.no_grad():
                    th._foreach_lerp_(self._critic_target_params, self._critic_params, self.tau)
                    polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)  # as SB3's SAC
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", float(ent_coef))
        self.logger.record("train/actor_loss", float(actor_loss.detach()))
        # the spread of the actor's mean (pre-squash) over the batch: near 0 means it ignores the frames
        self.logger.record("train/actor_action_std", float(mean.detach().std(0).mean()))
        self.logger.record("train/critic_loss", float(td_loss.detach()))
        self.logger.record("train/cql_gap", float(gap.detach().mean()))
        self.logger.record("train/cql_alpha", float(cql_weight))
        if ent_coef_loss is not None:
            self.logger.record("train/ent_coef_loss", float(ent_coef_loss.detach()))
        if extra is not None:
            self.logger.record("train/representation_loss", float(extra.detach()))

    def actor_loss(self, obs: th.Tensor, actions_pi: th.Tensor, log_prob: th.Tensor, ent_coef: th.Tensor) -> th.Tensor:
        """SAC's ``ent_coef * log pi(a|s) - min_i Q_i(s, a)``, the critic's features detached (no encoder grads)."""
        with th.no_grad():
            features = self.critic.extract_features(obs, self.critic.features_extractor)
        q_pi = self.policy.q_heads(features, actions_pi).min(dim=0).values.unsqueeze(1)
        return (ent_coef * log_prob - q_pi).mean()

    def bc_actor_loss(self, mean: th.Tensor, log_std: th.Tensor, actions: th.Tensor, log_prob: th.Tensor,
                      ent_coef: th.Tensor) -> th.Tensor:
        """``ent_coef * log pi(a|s) - log pi(a_data|s)`` under the actor's distribution ``(mean, log_std)`` at the
        batch (the CQL reference's behaviour-cloning warm-up; SB3's tanh inverse clips actions at the bounds)."""
        dist = self.actor.action_dist.proba_distribution(mean, log_std)  # the CQL term re-used it for its samples
        log_data = dist.log_prob(actions).reshape(-1, 1)
        return (ent_coef * log_prob - log_data).mean()

    def _excluded_save_params(self) -> list[str]:
        """The cached parameter lists are rebuilt by ``_setup_model`` (kept out of the zip's pickled data)."""
        return [*super()._excluded_save_params(), "_critic_params", "_critic_target_params"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()
        if self.cql_alpha_optimizer is not None:
            state_dicts.append("cql_alpha_optimizer")
            variables.append("log_cql_alpha")
        return state_dicts, variables


__all__ = ["CQLSAC", "CQLSACPolicy", "CnnPolicy", "DetachableActor", "MlpPolicy", "MultiInputPolicy"]
