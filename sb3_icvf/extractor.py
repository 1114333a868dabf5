"""``PretrainedFeaturesExtractor``: a pretrained phi(s) as a drop-in SB3 ``features_extractor_class``, for a
checkpoint of any method (the ICVF or one of :mod:`sb3_icvf.baselines`; see :mod:`sb3_icvf.methods`).

    model = PPO("MlpPolicy", env, policy_kwargs=pretrained_policy_kwargs("icvf.pt", freeze=True))

SB3 preprocesses observations (images / 255) before the extractor, exactly as the pretrainer
does, so phi sees the same input in both places. :func:`pretrained_policy_kwargs` reads the checkpoint's
architecture spec up front and puts it in ``features_extractor_kwargs``, so ``model.save()`` stores
it and ``Algo.load()`` rebuilds the extractor (weights from the zip) even after the checkpoint file
is gone. The hand-written form ``dict(features_extractor_class=PretrainedFeaturesExtractor,
features_extractor_kwargs=dict(checkpoint="icvf.pt"))`` works too, but its zip names only the file,
so loading it needs the checkpoint.

The old names (``ICVFFeaturesExtractor``, ``icvf_policy_kwargs``, ``icvf_extractor_kwargs``) still work, with a
``DeprecationWarning``; models saved under ``ICVFFeaturesExtractor`` load.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sb3_icvf._deprecation import deprecated_names
from sb3_icvf.checkpoint import check_space_compatible, dict_to_space, load_checkpoint
from sb3_icvf.icvf import ICVFConfig, build_network
from sb3_icvf.methods import METHODS

# method name in a checkpoint -> (config class, network builder); every registered pretrainer is here
NETWORK_BUILDERS: dict[str, tuple[type, Any]] = {"icvf": (ICVFConfig, build_network)}
NETWORK_BUILDERS.update({name: (cls.CONFIG_CLASS, cls.BUILDER) for name, cls in METHODS.items() if name != "icvf"})


def _spec_from_checkpoint(ckpt: dict[str, Any]) -> dict[str, Any]:
    """The architecture part of a checkpoint: what rebuilding its network needs, without the weights."""
    return {
        "method": ckpt["method"],
        "config": ckpt["config"],
        "observation_space": ckpt["observation_space"],
        "features_dim": int(ckpt["features_dim"]),
    }


class PretrainedFeaturesExtractor(BaseFeaturesExtractor):
    """phi(s) of a pretrained checkpoint of any method (the encoder and phi MLP of one ensemble member).

    :param observation_space: the policy's observation space; must match the checkpoint's.
    :param checkpoint: path of a checkpoint written by ``ICVF.save`` or a baseline method's ``save``.
    :param freeze: keep the representation fixed (no gradients) or finetune it with the policy.
    :param member: which ensemble member's phi to use.
    :param spec: the checkpoint's architecture, recorded by :func:`pretrained_policy_kwargs`; lets
        ``Algo.load`` rebuild the extractor when the checkpoint file no longer exists (the zip holds
        the weights). Without it the checkpoint file must exist.
    :param standardize: ``{"mean": [...], "std": [...]}`` per feature (from :func:`feature_statistics`):
        phi(s) is returned as ``(phi(s) - mean) / std``, a fixed affine map (kept with the model). A phi
        whose values barely move between the states of a task (a Nature CNN on Pong frames varies by
        about 1e-4 around 0.1) otherwise hands the policy head an almost constant input.
    :param include_state: return ``[flatten(s), phi(s)]`` (flat ``Box`` observations only): heads that read
        phi alone can lose what the raw state carries exactly (a heading to a hundredth of a radian, say);
        with the state beside it they keep it and gain the representation. ``phi_dim`` is phi's own size.
    """

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        checkpoint: str | os.PathLike,
        freeze: bool = True,
        member: int = 0,
        spec: dict[str, Any] | None = None,
        standardize: dict[str, Any] | None = None,
        include_state: bool = False,
    ) -> None:
        if include_state and (not isinstance(observation_space, gym.spaces.Box) or len(observation_space.shape) != 1):
            raise ValueError(
                "include_state=True needs a flat Box observation space (a State observation), got "
                f"{observation_space}; images have no compact raw form to put beside phi"
            )
        path = Path(checkpoint)
        ckpt = None
        if path.exists() or spec is None:
            try:
                ckpt = load_checkpoint(path)
            except FileNotFoundError as exc:
                raise FileNotFoundError(
                    f"{exc}; the policy's features_extractor_kwargs record no architecture 'spec' to rebuild it "
                    "from (a model built with policy_kwargs=pretrained_policy_kwargs(checkpoint) loads without the file)"
                ) from exc
            spec = _spec_from_checkpoint(ckpt)
        method = spec["method"]
        if method not in NETWORK_BUILDERS:
            raise ValueError(f"checkpoint method {method!r} has no network builder; known: {sorted(NETWORK_BUILDERS)}")
        trained_space = dict_to_space(spec["observation_space"])
        check_space_compatible(trained_space, observation_space, f"checkpoint {path}")
        config_cls, builder = NETWORK_BUILDERS[method]
        network = builder(config_cls.from_dict(spec["config"]), trained_space)
        if not 0 <= member < network.ensemble_size:
            raise ValueError(f"member must lie in [0, {network.ensemble_size}), got {member}")
        if ckpt is not None:
            network.load_state_dict(ckpt["network"])
        self.phi_dim = int(network.features_dim)
        state_dim = int(observation_space.shape[0]) if include_state else 0
        super().__init__(observation_space, features_dim=state_dim + self.phi_dim)
        self.include_state = bool(include_state)
        self.encoder = network.encoder
        self.phi = getattr(network, "phi", None)  # None: a method whose representation is its encoder
        self.member = member
        self.freeze = freeze
        self.checkpoint_path = str(checkpoint)
        self.spec = spec
        mean = std = None
        if standardize is not None:
            mean, std = _check_standardize(standardize, self.phi_dim)
        self.register_buffer("feature_mean", mean)  # None (no standardising) registers nothing to save
        self.register_buffer("feature_inv_std", None if std is None else 1.0 / std)
        if freeze:
            self.requires_grad_(False)

    def apply(self, fn: Any) -> PretrainedFeaturesExtractor:
        """``nn.Module.apply``, except SB3's orthogonal re-initialisation (``init_weights``).

        PPO/A2C policies (``ortho_init=True``, the default) call
        ``features_extractor.apply(partial(init_weights, gain))``, which re-initialises every
        ``nn.Linear``/``nn.Conv2d`` and would silently erase a pretrained CNN encoder.
        """
        if getattr(getattr(fn, "func", fn), "__name__", None) == "init_weights":
            return self
        return super().apply(fn)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        x = self.encoder(observations)
        x = x if self.phi is None else self.phi.forward_member(x, self.member)
        if self.feature_mean is not None:
            x = (x - self.feature_mean) * self.feature_inv_std
        if self.include_state:
            x = th.cat([observations.flatten(1).float(), x], dim=1)
        return x


def _check_standardize(standardize: dict[str, Any], dim: int) -> tuple[th.Tensor, th.Tensor]:
    """The ``standardize`` entry as float32 tensors, else a ValueError naming what is wrong."""
    if not isinstance(standardize, dict) or set(standardize) != {"mean", "std"}:
        got = sorted(standardize) if isinstance(standardize, dict) else type(standardize).__name__
        raise ValueError(f"standardize must be a dict with the keys 'mean' and 'std', got {got}")
    mean = th.as_tensor(standardize["mean"], dtype=th.float32).flatten()
    std = th.as_tensor(standardize["std"], dtype=th.float32).flatten()
    for name, t in (("mean", mean), ("std", std)):
        if t.numel() != dim:
            raise ValueError(f"standardize['{name}'] has {t.numel()} entries; the representation has {dim} features")
        if not th.isfinite(t).all():
            raise ValueError(f"standardize['{name}'] holds NaN or infinite values")
    if (std <= 0).any():
        raise ValueError(f"standardize['std'] must be positive, got a minimum of {float(std.min()):.3g}")
    return mean, std


def feature_statistics(checkpoint: str | os.PathLike, observations: Any, observation_space: gym.spaces.Space, *,
                       member: int = 0, batch_size: int = 256, eps: float = 1e-6) -> dict[str, list[float]]:
    """Per-feature mean and std (+ ``eps``) of the checkpoint's phi over ``observations`` (raw, e.g. uint8
    frames, preprocessed as SB3 does): the ``standardize`` entry of :func:`pretrained_policy_kwargs`."""
    from stable_baselines3.common.preprocessing import preprocess_obs

    obs = th.as_tensor(observations)
    if len(obs) < 2:
        raise ValueError(f"feature_statistics needs at least 2 observations, got {len(obs)}")
    extractor = PretrainedFeaturesExtractor(observation_space, checkpoint, freeze=True, member=member)
    extractor.eval()
    with th.no_grad():
        feats = th.cat([extractor(preprocess_obs(chunk, observation_space, normalize_images=True).float())
                        for chunk in th.split(obs, batch_size)]).double()
    if not th.isfinite(feats).all():
        raise ValueError(f"phi of {checkpoint} is NaN or infinite on some of the observations")
    return {"mean": feats.mean(0).tolist(), "std": (feats.std(0) + eps).tolist()}


def pretrained_extractor_kwargs(checkpoint: str | os.PathLike, *, freeze: bool = True, member: int = 0,
                                standardize: dict[str, Any] | None = None,
                                include_state: bool = False) -> dict[str, Any]:
    """``features_extractor_kwargs`` for :class:`PretrainedFeaturesExtractor` with the checkpoint's architecture
    recorded now, so a saved model rebuilds the extractor from its zip alone."""
    kwargs = {
        "checkpoint": str(checkpoint),
        "freeze": bool(freeze),
        "member": int(member),
        "spec": _spec_from_checkpoint(load_checkpoint(checkpoint)),
    }
    if standardize is not None:
        kwargs["standardize"] = standardize
    if include_state:
        kwargs["include_state"] = True
    return kwargs


def pretrained_policy_kwargs(
    checkpoint: str | os.PathLike, *, freeze: bool = True, member: int = 0,
    standardize: dict[str, Any] | None = None, include_state: bool = False, **policy_kwargs: Any
) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` using phi(s) of ``checkpoint`` (any method's; ``[s, phi(s)]`` with ``include_state``;
    plus any other ``policy_kwargs``), its spec recorded up front so ``Algo.load`` works after the checkpoint is
    deleted."""
    taken = sorted({"features_extractor_class", "features_extractor_kwargs"} & set(policy_kwargs))
    if taken:
        raise TypeError(f"pretrained_policy_kwargs sets {taken} itself; pass freeze= / member= instead")
    return {
        **policy_kwargs,
        "features_extractor_class": PretrainedFeaturesExtractor,
        "features_extractor_kwargs": pretrained_extractor_kwargs(checkpoint, freeze=freeze, member=member,
                                                                 standardize=standardize,
                                                                 include_state=include_state),
    }


# the names from when only ICVF checkpoints loaded -> (the object, its new spelling); models saved with
# ICVFFeaturesExtractor name it in their zip, and unpickling finds it here
_DEPRECATED: dict[str, tuple[Any, str]] = {
    "ICVFFeaturesExtractor": (PretrainedFeaturesExtractor, "sb3_icvf.PretrainedFeaturesExtractor"),
    "icvf_policy_kwargs": (pretrained_policy_kwargs, "sb3_icvf.pretrained_policy_kwargs"),
    "icvf_extractor_kwargs": (pretrained_extractor_kwargs, "sb3_icvf.extractor.pretrained_extractor_kwargs"),
}


__getattr__ = deprecated_names("sb3_icvf.extractor", _DEPRECATED)


__all__ = [
    "NETWORK_BUILDERS",
    "PretrainedFeaturesExtractor",
    "feature_statistics",
    "pretrained_extractor_kwargs",
    "pretrained_policy_kwargs",
]
