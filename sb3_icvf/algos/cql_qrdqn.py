"""CQL on top of sb3-contrib's QR-DQN, trained offline.

Loss = ``td_weight`` x quantile Huber loss + ``cql_alpha * mean(logsumexp_a Q(s, a) - Q(s, a_data))`` with Q
the mean over quantiles (Kumar et al. 2020, the Atari QR-DQN variant). The CQL term is the cross-entropy of the
data's action under softmax(Q), so ``td_weight=0, cql_alpha=1`` is behaviour cloning with the same network.
``n_step > 1`` bootstraps from n-step returns within an episode (SB3's ``NStepReplayBuffer`` convention). Target updates happen inside
``train()``: QRDQN only syncs its target from ``collect_rollouts``, which offline training never calls.
"""

from __future__ import annotations

from typing import Any

import torch as th
from sb3_contrib import QRDQN
from sb3_contrib.common.utils import quantile_huber_loss
from stable_baselines3.common.utils import polyak_update

from sb3_icvf.algos.offline import OfflineAlgorithmMixin, as_augmentation
from sb3_icvf.data.augment import ImageAugmentation


def fused_adam_kwargs(policy_kwargs: dict[str, Any] | None, batch_size: int) -> dict[str, Any]:
    """``policy_kwargs`` with QRDQN's own default optimiser (Adam, eps = 0.01 / batch_size) made fused when the
    caller chose no optimiser: one kernel per step instead of one per tensor and operation."""
    out = dict(policy_kwargs or {})
    if "optimizer_class" not in out:  # QRDQN would set Adam with eps 0.01 / batch_size, overwriting our kwargs
        out["optimizer_class"] = th.optim.Adam
        out["optimizer_kwargs"] = {"eps": 0.01 / batch_size, "fused": True, **(out.get("optimizer_kwargs") or {})}
    return out


class CQLQRDQN(OfflineAlgorithmMixin, QRDQN):
    """Offline QR-DQN with the CQL regulariser.

    :param policy: "MlpPolicy", "CnnPolicy" or "MultiInputPolicy" (QRDQN's policies).
    :param env: environment for the spaces and evaluation (never stepped by ``learn``).
    :param dataset: an ``OfflineDataset`` with Discrete actions (or attach later with ``set_dataset``).
    :param cql_alpha: weight of the CQL term (4.0 as in published Atari CQL reproductions).
    :param eval_epsilon: epsilon of the epsilon-greedy policy used by ``predict(deterministic=False)``.
    :param learning_rate: Adam learning rate (5e-5, as in offline Atari QR-DQN).
    :param batch_size: transitions per gradient step.
    :param tau: Polyak rate of the target update (1.0 = hard copy).
    :param gamma: discount.
    :param target_update_interval: gradient steps between target updates.
    :param max_grad_norm: gradient clipping (QRDQN's default is none).
    :param td_weight: weight of the quantile TD loss (0 with ``cql_alpha=1``: behaviour cloning; the target
        network is then never evaluated).
    :param n_step: rewards summed before bootstrapping (1: one-step TD; sparse-reward games learn faster with 3).
    :param augmentation: image augmentation of every batch's observations and next observations (an
        :class:`~sb3_icvf.data.augment.ImageAugmentation` or its keys, e.g. ``{"pad": 4}``).
    :param passive_dataset: passive data for the representation regulariser.
    :param representation_alpha: weight of the ICVF loss added each step (0 = off; 10 in the paper's Atari runs).
    :param kwargs: passed to ``QRDQN`` (policy_kwargs, tensorboard_log, verbose, seed, device, ...).
    """

    def __init__(
        self,
        policy: str | type,
        env: Any,
        dataset: Any = None,
        cql_alpha: float = 4.0,
        eval_epsilon: float = 0.001,
        learning_rate: float = 5e-5,
        batch_size: int = 32,
        tau: float = 1.0,
        gamma: float = 0.99,
        target_update_interval: int = 2000,
        max_grad_norm: float | None = None,
        td_weight: float = 1.0,
        n_step: int = 1,
        augmentation: dict[str, Any] | ImageAugmentation | None = None,
        passive_dataset: Any = None,
        representation_alpha: float = 0.0,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        if cql_alpha < 0:
            raise ValueError(f"cql_alpha must be >= 0, got {cql_alpha}")
        if not 0.0 <= eval_epsilon <= 1.0:
            raise ValueError(f"eval_epsilon must lie in [0, 1], got {eval_epsilon}")
        if td_weight < 0:
            raise ValueError(f"td_weight must be >= 0, got {td_weight}")
        if td_weight == 0 and cql_alpha == 0:
            raise ValueError("td_weight and cql_alpha are both 0: the loss would be empty")
        if isinstance(n_step, bool) or int(n_step) != n_step or n_step < 1:
            raise ValueError(f"n_step must be a positive integer, got {n_step!r}")
        self.cql_alpha = cql_alpha
        self.td_weight = float(td_weight)
        self.n_step = int(n_step)
        self.augmentation = as_augmentation(augmentation)
        self.eval_epsilon = eval_epsilon
        self.representation_alpha = representation_alpha
        kwargs["policy_kwargs"] = fused_adam_kwargs(kwargs.get("policy_kwargs"), batch_size)
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            **self.OFFLINE_KWARGS,  # the dataset is the buffer
            target_update_interval=target_update_interval,
            exploration_initial_eps=eval_epsilon,
            exploration_final_eps=eval_epsilon,
            max_grad_norm=max_grad_norm,
            _init_setup_model=_init_setup_model,
            **kwargs,
        )
        if _init_setup_model:
            self.exploration_rate = eval_epsilon
        if dataset is not None:
            self.set_dataset(dataset)
        if _init_setup_model and (passive_dataset is not None or representation_alpha > 0):
            self.set_passive_dataset(passive_dataset)

    def _representation_extractor(self) -> Any:
        return self.quantile_net.features_extractor

    def train(self, gradient_steps: int, batch_size: int = 32) -> None:
        """QRDQN's update plus the CQL term, with the target update counted in gradient steps."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        losses, cql_terms = [], []
        for _ in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            all_quantiles = self.quantile_net(data.observations)  # (B, n_quantiles, n_actions)
            actions = data.actions.long()  # (B, 1)
            if self.td_weight > 0:
                with th.no_grad():
                    next_quantiles = self.quantile_net_target(data.next_observations)
                    next_actions = next_quantiles.mean(dim=1, keepdim=True).argmax(dim=2, keepdim=True)
                    next_quantiles = next_quantiles.gather(
                        2, next_actions.expand(batch_size, self.n_quantiles, 1)).squeeze(2)
                    discount = self.gamma if data.discounts is None else data.discounts
                    target = data.rewards + (1 - data.dones) * discount * next_quantiles
                current = all_quantiles.gather(2, actions[..., None].expand(batch_size, self.n_quantiles, 1)).squeeze(2)
                loss = quantile_huber_loss(current, target, sum_over_quantiles=True)
            else:
                loss = all_quantiles.new_zeros(())
            q_values = all_quantiles.mean(dim=1)  # (B, n_actions)
            cql = (th.logsumexp(q_values, dim=1) - q_values.gather(1, actions).squeeze(1)).mean()
            total = self.td_weight * loss + self.cql_alpha * cql
            if self.regularizer is not None:
                total = total + self.regularizer.loss()
            self.policy.optimizer.zero_grad()
            total.backward()
            if self.max_grad_norm is not None:
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
            if self.regularizer is not None:
                self.regularizer.step()
            self._n_updates += 1
            if self._n_updates % self.target_update_interval == 0:
                polyak_update(self.quantile_net.parameters(), self.quantile_net_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
            losses.append(loss.detach())
            cql_terms.append(cql.detach())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", float(th.stack(losses).mean()))
        self.logger.record("train/cql_term", float(th.stack(cql_terms).mean()))
        self.logger.record("rollout/exploration_rate", self.exploration_rate)

    def _setup_model(self) -> None:
        super()._setup_model()
        self.exploration_rate = self.eval_epsilon

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = False):
        """Greedy, or epsilon-greedy with ``eval_epsilon`` when ``deterministic=False``."""
        self.exploration_rate = self.eval_epsilon
        return super().predict(observation, state, episode_start, deterministic)


__all__ = ["CQLQRDQN"]
