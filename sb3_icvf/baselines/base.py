"""What the comparison methods share: a config base, an encoder + phi network, and row samplers.

Every method trains on the same :class:`PassiveDataset` through the ICVF's trainer loop
(:class:`sb3_icvf.pretrain.Pretrainer`), with the same encoders (MLP, Nature, IMPALA, the release's Nature
convolutions) and a phi MLP on top; phi(encoder(s)) is the representation handed downstream, so the features
extractor and the regulariser treat every method alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch as th
from torch import nn

from sb3_icvf.data.augment import ImageAugmentation
from sb3_icvf.icvf import PRESETS as ICVF_PRESETS
from sb3_icvf.nets import ENCODERS, build_encoder
from sb3_icvf.nets.ensemble import EnsembleMLP
from sb3_icvf.pretrain.base import Pretrainer
from sb3_icvf.pretrain.config import PretrainConfig, check_mixed_precision, coerce_config_numbers


@dataclass
class BaselineConfig(PretrainConfig):
    """Settings every comparison method has (encoder, phi MLP, optimiser, batch, seed, augmentation)."""

    METHOD: ClassVar[str] = ""

    encoder: str = "mlp"  # "mlp" (flatten), "nature" (DQN CNN), "impala" or "nature_release"
    encoder_kwargs: dict = field(default_factory=dict)  # passed to the encoder constructor
    hidden_dims: tuple[int, ...] = (256, 256)  # phi MLP on the encoder output; d = hidden_dims[-1]
    final_activation: bool = False  # ReLU after phi's last layer (the methods' own code: a linear output)
    learning_rate: float = 3e-4  # Adam
    adam_eps: float = 1e-8  # Adam epsilon
    batch_size: int = 256
    seed: int = 0
    # image augmentation of training batches (keys of data.augment.ImageAugmentation), as the ICVF's; {} = none
    augmentation: dict = field(default_factory=dict)
    mixed_precision: str = "no"  # "bf16": the loss's forward under torch.autocast(bfloat16), as the ICVF's

    def __post_init__(self) -> None:
        check_mixed_precision(self.mixed_precision)
        coerce_config_numbers(self)
        self.hidden_dims = tuple(int(h) for h in self.hidden_dims)
        self.encoder_kwargs = dict(self.encoder_kwargs)
        if self.encoder not in ENCODERS:
            raise ValueError(f"unknown encoder {self.encoder!r}; valid encoders: {ENCODERS}")
        if not self.hidden_dims or min(self.hidden_dims) <= 0:
            raise ValueError(f"hidden_dims must be positive layer sizes, got {self.hidden_dims}")
        if self.learning_rate <= 0 or self.adam_eps <= 0:
            raise ValueError("learning_rate and adam_eps must be positive")
        if self.batch_size < 2:
            raise ValueError(f"batch_size must be >= 2 (the losses contrast or average over a batch), got {self.batch_size}")
        if self.augmentation:  # validated and stored in full, so equal settings compare equal on resume
            self.augmentation = ImageAugmentation.from_dict(dict(self.augmentation)).to_dict()
        else:
            self.augmentation = {}
        self.validate()

    def validate(self) -> None:
        """Checks of the method's own settings (subclasses override)."""

    @staticmethod
    def check_range(name: str, value: float, low: float, high: float, closed_high: bool = False) -> None:
        """Raise unless ``low < value < high`` (``<= high`` when ``closed_high``)."""
        if not (low < value < high or (closed_high and value == high)):
            bracket = "]" if closed_high else ")"
            raise ValueError(f"{name} must lie in ({low}, {high}{bracket}, got {value}")


class RepresentationNetwork(nn.Module):
    """An encoder and a phi MLP (one member of an :class:`EnsembleMLP`, so the features extractor reads it
    as it reads the ICVF's phi); methods add their heads as further submodules."""

    ensemble_size = 1

    def __init__(self, config: BaselineConfig, observation_space: gym.spaces.Box) -> None:
        super().__init__()
        self.encoder, self.encoder_dim = build_encoder(config.encoder, observation_space, **config.encoder_kwargs)
        self.phi = EnsembleMLP(self.encoder_dim, config.hidden_dims, 1, config.final_activation)
        self.features_dim = int(config.hidden_dims[-1])

    def embed(self, obs: th.Tensor) -> th.Tensor:
        """phi(encoder(obs)), ``(B, d)``, with gradients."""
        return self.phi.forward_member(self.encoder(obs), 0)

    def representation(self, obs: th.Tensor, member: int = 0) -> th.Tensor:
        """phi(s), ``(B, d)``: what the downstream learner receives (a single member)."""
        if member != 0:
            raise ValueError(f"this method's network has one member, got member={member}")
        return self.embed(obs)


def mlp(in_dim: int, dims: Sequence[int], out_dim: int) -> nn.Sequential:
    """A ReLU MLP ``in_dim -> dims... -> out_dim`` with a linear output (a method's head)."""
    layers: list[nn.Module] = []
    for d in dims:
        layers += [nn.Linear(in_dim, int(d)), nn.ReLU()]
        in_dim = int(d)
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class BaselinePretrainer(Pretrainer):
    """A comparison method on the shared trainer loop: uniform transitions and episode-relative rows."""

    #: the ICVF release's two settings, so each method sees the same encoder, optimiser and batch
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = {name: dict(values) for name, values in ICVF_PRESETS.items()}
    USES_TARGET = False

    def _rng(self, chunk: int) -> np.random.Generator:
        return np.random.default_rng(self._seed_key(chunk))

    def _starts(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` uniform rows that start a transition (``i -> i + 1`` in one episode)."""
        valid = self._require_dataset().transition_indices
        return valid[rng.integers(0, len(valid), size=n)]


__all__ = ["BaselineConfig", "BaselinePretrainer", "RepresentationNetwork", "mlp"]
