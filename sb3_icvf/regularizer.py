"""The paper's finetuning regulariser: ``alpha * pretraining loss`` on passive batches, through the learner's encoder.

The pretrainer of the checkpoint's method (the ICVF or any of :mod:`sb3_icvf.baselines`) is rebuilt from
the checkpoint (heads and their target copy restored), with its encoder and phi replaced by the very
modules of the learner's ``PretrainedFeaturesExtractor``: the regulariser's gradient reaches the
representation the downstream loss trains, keeping it close to what the method learned. The heads (the
ICVF's psi, T, A, B; CPC's psi; CURL's W; APV's latent model) keep learning with their own Adam; a target
(the ICVF's, CURL's key encoder) follows by Polyak averaging, as in pretraining.
"""

from __future__ import annotations

from typing import Any

import torch as th
from torch import nn

from sb3_icvf._deprecation import deprecated_names
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.extractor import PretrainedFeaturesExtractor
from sb3_icvf.methods import load_pretrainer
from sb3_icvf.nets.icvf_heads import MultilinearICVF
from sb3_icvf.pretrainer import Pretrainer


class PretrainRegularizer:
    """``alpha * L_method`` for a learner whose features extractor is a ``PretrainedFeaturesExtractor``.

    Call :meth:`loss` before the learner's backward (it zeroes the heads' gradients), add the
    result to the learner's loss, then call :meth:`step` after the learner's optimiser step.
    The paper's alpha per method and domain is :func:`sb3_icvf.methods.paper_alpha`.
    """

    def __init__(
        self, extractor: nn.Module, passive_dataset: PassiveDataset, alpha: float, device: th.device | str = "cpu"
    ) -> None:
        if not isinstance(extractor, PretrainedFeaturesExtractor):
            raise TypeError(
                "representation_alpha > 0 needs features_extractor_class=PretrainedFeaturesExtractor, "
                f"got {type(extractor).__name__}"
            )
        if alpha <= 0:
            raise ValueError(f"representation_alpha must be positive, got {alpha}")
        if not isinstance(passive_dataset, PassiveDataset):
            raise TypeError(f"passive_dataset must be a PassiveDataset, got {type(passive_dataset).__name__}")
        # the pretrainer gives sampling, preprocessing, the loss and the heads restored from the checkpoint
        self.pretrainer = load_pretrainer(extractor.checkpoint_path, passive_dataset, device=device)
        network = self.pretrainer.network
        if extractor.phi is None and isinstance(network, MultilinearICVF):
            raise ValueError("the extractor has no phi network but the checkpoint is multilinear")
        self.pretrainer.share_representation(extractor.encoder, extractor.phi)
        own = {id(p) for p in extractor.parameters()}
        heads = [p for p in network.parameters() if id(p) not in own]
        config = self.pretrainer.config
        # a method whose network is its representation (VIP) has no heads of its own
        self.heads_optimizer = th.optim.Adam(heads, lr=config.learning_rate, eps=config.adam_eps) if heads else None
        self.alpha = alpha
        self.steps = 0

    @property
    def method(self) -> str:
        """The checkpoint's method."""
        return self.pretrainer.METHOD

    @property
    def icvf(self) -> Pretrainer:
        """The rebuilt pretrainer (the name from when it was always an ICVF)."""
        return self.pretrainer

    def loss(self) -> th.Tensor:
        """``alpha`` times the method's loss on a fresh (augmented, as in pre-training) passive batch, with the graph
        through the shared encoder."""
        if self.heads_optimizer is not None:
            self.heads_optimizer.zero_grad(set_to_none=True)
        obs, floats = self.pretrainer.sample_batch(self.steps)
        obs = self.pretrainer.augment_batch(obs, self.steps)  # the pretraining augmentation, if the config has one
        loss, _ = self.pretrainer.loss((obs, floats))
        return self.alpha * loss

    def step(self) -> None:
        """Update the target copy (if the method has one) and the heads after the learner's optimiser step."""
        self.pretrainer.update_target()
        if self.heads_optimizer is not None:
            self.heads_optimizer.step()
        self.steps += 1


# the name from when the regulariser took ICVF checkpoints only -> (the object, its new spelling)
_DEPRECATED: dict[str, tuple[Any, str]] = {
    "ICVFRegularizer": (PretrainRegularizer, "sb3_icvf.regularizer.PretrainRegularizer"),
}


__getattr__ = deprecated_names("sb3_icvf.regularizer", _DEPRECATED)


__all__ = ["PretrainRegularizer"]
