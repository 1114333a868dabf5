"""IQL policies: an actor, twin Q as one batched module, and V(s) carrying the features extractor.

By default the policy's ``features_extractor_class`` (e.g. the pretrained ICVF extractor) goes to
V(s) only, as in the ICVF paper; Q and the actor get the default extractor of their own
(``default_features_extractor_class`` with ``default_features_extractor_kwargs``: pass the pretrained
extractor's class and keywords there too, and each of the three starts from its own copy of phi). With
``share_features_extractor=True`` one extractor serves all three, and the actor reads its
features detached, so the actor's loss never moves the encoder. With ``share_critic_features_extractor=True``
V and Q share one extractor (trained by both losses) and the actor keeps its own: the advantage Q - V is then
a difference of two heads on the same features, so an error both make in the state's value cancels in it.

Paired arms: every network component (each extractor, V, Q, the actor) is initialised on torch's RNG
forked and seeded from one seed drawn at the start of ``_build`` and the component's name
(:class:`ComponentRNG`), so within a seed a head's initial parameters depend only on its own shapes,
never on which or how large an extractor was built before it.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_icvf.nets.ensemble import EnsembleMLP

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
#: the actor heads (see IQLPolicy's ``actor``)
ACTORS = ("deterministic", "gaussian", "mixture")


class ComponentRNG:
    """Torch's CPU RNG, forked and seeded per named network component while a policy is built.

    The constructor draws one base seed from torch's global RNG (its only draw from it); each
    ``with rng(name):`` block then runs on a private RNG seeded from the base seed and ``name`` alone,
    and restores the global RNG afterwards. So a component's initial parameters depend only on the
    seed and its own shapes, not on how many draws the components built before it took (a pretrained
    extractor, a CNN instead of a flatten layer), and the global RNG after the build is the same for
    every choice of extractor. Policies are built on the CPU (SB3 moves them to their device after).
    """

    def __init__(self) -> None:
        self.base_seed = int(th.randint(0, 2**63 - 1, ()).item())

    def seed(self, name: str) -> int:
        """The seed of component ``name`` (a 64-bit hash of the base seed and the name)."""
        digest = hashlib.blake2b(f"{self.base_seed}/{name}".encode(), digest_size=8).digest()
        return int.from_bytes(digest, "little")

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        with th.random.fork_rng(devices=[]):  # the CPU generator only; no CUDA state is touched
            th.random.default_generator.manual_seed(self.seed(name))
            yield

    def reset_parameters(self, module: nn.Module, name: str) -> None:
        """Re-initialise ``module`` as its construction did (each layer's ``reset_parameters``, in order) on
        the RNG of ``name``: for a head built inside a larger module, e.g. SB3's actor or critic."""
        with self(name):
            for layer in module.modules():
                reset = getattr(layer, "reset_parameters", None)
                if callable(reset):
                    reset()


def mixture_mode(log_w: th.Tensor, means: th.Tensor) -> th.Tensor:
    """The mean of each row's most probable component, ``(B, action_dim)``: the mixture actor's action."""
    return means[th.arange(len(means), device=means.device), log_w.argmax(-1)]


def mixture_log_prob(log_w: th.Tensor, means: th.Tensor, log_std: th.Tensor, actions: th.Tensor) -> th.Tensor:
    """log pi(a | s) of a Gaussian mixture with diagonal components, ``(B,)``: log-sum-exp over the components of
    log-weight plus log-density."""
    z = (actions.unsqueeze(1) - means) / log_std.exp()
    comp = -(z.square() / 2 + log_std + 0.5 * math.log(2 * math.pi)).sum(-1)
    return th.logsumexp(log_w + comp, -1)


class IQLPolicy(BasePolicy):
    """Actor, twin critic and value network for :class:`~sb3_icvf.algos.iql.IQL`.

    :param net_arch: hidden sizes, a list for all three or a dict with keys ``pi``, ``qf``, ``vf``.
    :param actor: "deterministic" (tanh MLP, squared-error BC), "gaussian" (tanh mean,
        state-independent log-std, log-likelihood BC) or "mixture" (``n_components`` Gaussians with state-dependent
        weights, tanh means and log-stds, log-likelihood BC; it acts with the mean of its most probable component,
        so where the data's actions split, e.g. forwards or backwards, it picks one instead of averaging to 0).
    :param n_components: the mixture actor's number of Gaussians.
    :param features_extractor_class: the extractor of V(s) (and of everything when shared).
    :param default_features_extractor_class: the extractor of Q and of the actor when not shared.
    :param default_features_extractor_kwargs: its keywords (e.g. a pretrained extractor's, for a copy each).
    :param share_features_extractor: one extractor for V, Q and the actor (actor reads it detached).
    :param share_critic_features_extractor: one extractor for V and Q (V's), the actor its own of the default class.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        actor: str = "deterministic",
        n_components: int = 5,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        default_features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        default_features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        share_features_extractor: bool = False,
        share_critic_features_extractor: bool = False,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            squash_output=True,
            normalize_images=normalize_images,
        )
        if optimizer_class is th.optim.Adam and "fused" not in self.optimizer_kwargs:
            self.optimizer_kwargs["fused"] = True  # one kernel per optimiser step: cheaper on small nets
        if activation_fn is not nn.ReLU:
            raise ValueError(f"IQL's networks are batched ReLU MLPs; activation_fn={activation_fn.__name__} is not supported")
        if actor not in ACTORS:
            raise ValueError(f"unknown actor {actor!r}; valid: {', '.join(repr(a) for a in ACTORS)}")
        if isinstance(n_components, bool) or not isinstance(n_components, int) or n_components < 1:
            raise ValueError(f"n_components must be a positive int, got {n_components!r}")
        if net_arch is None:
            net_arch = [256, 256]
        arch = net_arch if isinstance(net_arch, dict) else {"pi": net_arch, "qf": net_arch, "vf": net_arch}
        unknown = sorted(set(arch) - {"pi", "qf", "vf"})
        if unknown:
            raise ValueError(f"unknown net_arch keys {unknown}; valid keys: ['pi', 'qf', 'vf']")
        self.net_arch = arch
        self.activation_fn = activation_fn
        self.actor_type = actor
        self.n_components = n_components
        if share_features_extractor and share_critic_features_extractor:
            raise ValueError("share_features_extractor=True already gives V and Q one extractor (the actor's too); "
                             "set share_critic_features_extractor=True alone to give the actor its own")
        self.share_features_extractor = share_features_extractor
        self.share_critic_features_extractor = share_critic_features_extractor
        self.default_features_extractor_class = default_features_extractor_class
        self.default_features_extractor_kwargs = dict(default_features_extractor_kwargs or {})
        self._build(lr_schedule)

    def _own_extractor(self) -> BaseFeaturesExtractor:
        """An extractor of the default class for the networks that do not get the shared one."""
        return self.default_features_extractor_class(self.observation_space, **self.default_features_extractor_kwargs)

    def _build(self, lr_schedule: Schedule) -> None:
        action_dim = get_action_dim(self.action_space)
        rng = ComponentRNG()  # each component on its own seeded RNG: heads independent of the extractors
        with rng("vf_features_extractor"):
            self.vf_features_extractor = self.make_features_extractor()
        if self.share_features_extractor:
            self.qf_features_extractor = self.vf_features_extractor
            self.pi_features_extractor = self.vf_features_extractor
        else:
            if self.share_critic_features_extractor:
                self.qf_features_extractor = self.vf_features_extractor
            else:
                with rng("qf_features_extractor"):
                    self.qf_features_extractor = self._own_extractor()
            with rng("pi_features_extractor"):
                self.pi_features_extractor = self._own_extractor()
        vf_dim = self.vf_features_extractor.features_dim
        # single-member EnsembleMLPs: GEMM + in-place bias, cheaper on CPU than nn.Linear's addmm
        with rng("value_net"):
            self.value_net = EnsembleMLP(vf_dim, [*self.net_arch["vf"], 1], 1, final_activation=False)
        qf_dim = self.qf_features_extractor.features_dim
        with rng("q_net"):
            self.q_net = EnsembleMLP(qf_dim + action_dim, [*self.net_arch["qf"], 1], 2, final_activation=False)
        with rng("q_net_target"):  # its draws are discarded: it starts as a copy of q_net
            self.q_net_target = EnsembleMLP(qf_dim + action_dim, [*self.net_arch["qf"], 1], 2, final_activation=False)
        self.q_net_target.load_state_dict(self.q_net.state_dict())
        self.q_net_target.requires_grad_(False)
        pi_dim = self.pi_features_extractor.features_dim
        # the mixture's head: per component a logit, a mean and a log-std per action dimension
        out_dim = self.n_components * (1 + 2 * action_dim) if self.actor_type == "mixture" else action_dim
        with rng("actor_net"):
            self.actor_net = EnsembleMLP(pi_dim, [*self.net_arch["pi"], out_dim], 1, final_activation=False)
        if self.actor_type == "mixture":
            self._spread_mixture_means(action_dim)
        self.log_std = nn.Parameter(th.zeros(action_dim)) if self.actor_type == "gaussian" else None

        # Q, V and their extractors learn together (one backward); the actor has its own optimizer
        critic_modules = [self.value_net, self.q_net, self.vf_features_extractor]
        if not self.shares_critic_features:
            critic_modules.append(self.qf_features_extractor)
        critic_params = [p for m in critic_modules for p in m.parameters()]
        actor_params = list(self.actor_net.parameters())
        if self.log_std is not None:
            actor_params.append(self.log_std)
        if not self.share_features_extractor:
            actor_params += list(self.pi_features_extractor.parameters())
        self.critic_optimizer = self.optimizer_class(critic_params, lr=lr_schedule(1), **self.optimizer_kwargs)
        self.actor_optimizer = self.optimizer_class(actor_params, lr=lr_schedule(1), **self.optimizer_kwargs)

    def _spread_mixture_means(self, action_dim: int) -> None:
        """Start the mixture's component means spread over (-0.8, 0.8) in every action dimension (their output
        biases; no RNG draw): components that all start at 0 stay one wide Gaussian for a long time before they
        split, as mixture density networks do without such a start."""
        k = self.n_components
        bias = self.actor_net.biases[-1] if len(self.actor_net.biases) else self.actor_net.bias0
        spread = th.atanh(th.linspace(-0.8, 0.8, k)) if k > 1 else th.zeros(1)
        with th.no_grad():
            for c in range(k):
                start = k + c * 2 * action_dim  # after the K logits: component c's means, then its log-stds
                bias.view(-1)[start:start + action_dim] = spread[c]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            net_arch=self.net_arch,
            activation_fn=self.activation_fn,
            actor=self.actor_type,
            n_components=self.n_components,
            default_features_extractor_class=self.default_features_extractor_class,
            default_features_extractor_kwargs=self.default_features_extractor_kwargs,
            share_features_extractor=self.share_features_extractor,
            share_critic_features_extractor=self.share_critic_features_extractor,
        )
        return data

    @property
    def shares_critic_features(self) -> bool:
        """Whether V and Q read one extractor (either sharing option), so one pass on a batch serves both."""
        return self.share_features_extractor or self.share_critic_features_extractor

    # ------------------------------------------------------------------ the three heads
    def value(self, obs: PyTorchObs) -> th.Tensor:
        """V(s), ``(B,)``."""
        return self.value_from_features(self.extract_features(obs, self.vf_features_extractor))

    def value_from_features(self, features: th.Tensor) -> th.Tensor:
        """V(s) from V's extractor's output, ``(B,)`` (the shared encoder's, computed once per batch)."""
        return self.value_net(features)[0, :, 0]

    def q_features(self, obs: PyTorchObs) -> th.Tensor:
        return self.extract_features(obs, self.qf_features_extractor)

    def q_values(self, features: th.Tensor, actions: th.Tensor, target: bool = False) -> th.Tensor:
        """Both Q heads on ``concat(features, action)``, ``(2, B)``."""
        net = self.q_net_target if target else self.q_net
        return net(th.cat([features, actions], dim=1)).squeeze(-1)

    def actor_mean(self, obs: PyTorchObs) -> th.Tensor:
        """The actor's action in [-1, 1] (tanh), reading shared features detached."""
        return self.actor_mean_from_features(self.extract_features(obs, self.pi_features_extractor))

    def actor_mean_from_features(self, features: th.Tensor) -> th.Tensor:
        """The actor's action from its extractor's output (detached when the extractor is shared); the mixture's:
        the mean of its most probable component."""
        if self.actor_type == "mixture":
            return mixture_mode(*self.mixture_from_features(features)[:2])
        if self.share_features_extractor:
            features = features.detach()
        return th.tanh(self.actor_net(features)[0])

    def mixture_from_features(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """The mixture actor's log-weights ``(B, K)``, tanh means and clamped log-stds ``(B, K, action_dim)``."""
        if self.share_features_extractor:
            features = features.detach()
        out = self.actor_net(features)[0]
        k = self.n_components
        logits, rest = out[:, :k], out[:, k:].reshape(len(out), k, 2, -1)
        return th.log_softmax(logits, -1), th.tanh(rest[:, :, 0]), rest[:, :, 1].clamp(LOG_STD_MIN, LOG_STD_MAX)

    def actor_log_std(self) -> th.Tensor:
        assert self.log_std is not None
        return self.log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        if self.actor_type == "mixture" and not deterministic:  # a component by its weight, then its Gaussian
            log_w, means, log_std = self.mixture_from_features(
                self.extract_features(observation, self.pi_features_extractor))
            pick = th.distributions.Categorical(logits=log_w).sample()
            rows = th.arange(len(pick), device=pick.device)
            return (means[rows, pick] + th.randn_like(means[rows, pick]) * log_std[rows, pick].exp()).clamp(-1.0, 1.0)
        mean = self.actor_mean(observation)
        if deterministic or self.log_std is None:
            return mean
        return (mean + th.randn_like(mean) * self.actor_log_std().exp()).clamp(-1.0, 1.0)

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._predict(obs, deterministic)


class CnnPolicy(IQLPolicy):
    """IQL policy for image observations (Nature CNN by default)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("features_extractor_class", NatureCNN)
        kwargs.setdefault("default_features_extractor_class", NatureCNN)
        super().__init__(*args, **kwargs)


class MultiInputPolicy(IQLPolicy):
    """IQL policy for dict observations (SB3's CombinedExtractor by default)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("features_extractor_class", CombinedExtractor)
        kwargs.setdefault("default_features_extractor_class", CombinedExtractor)
        super().__init__(*args, **kwargs)


MlpPolicy = IQLPolicy


__all__ = ["ACTORS", "CnnPolicy", "mixture_log_prob", "mixture_mode", "ComponentRNG", "IQLPolicy", "MlpPolicy", "MultiInputPolicy"]
