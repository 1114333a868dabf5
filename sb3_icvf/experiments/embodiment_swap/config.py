"""The embodiment swap's config: the data (per body: expert and suboptimal frames), the downstream learner
and its evaluation, and the whole experiment (:class:`SwapConfig`), checked when it loads."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sb3_icvf.experiments.embodiment_swap.arms import (
    ALGOS,
    ARM_SETTING_KEYS,
    ARMS,
    EMBODIMENTS,
    MODES,
    PLACEMENTS,
    pretrains,
    unit_algo,
)
from sb3_icvf.experiments.framework.config import (
    PretrainConfig,
    Sections,
    check_arm_settings,
    check_learner_keywords,
    choice,
)


@dataclass
class DataConfig:
    """Per embodiment: ``frames`` transitions, ``expert_fraction`` from the expert, the rest suboptimal."""

    obs: str = "State"
    #: the camera of Pixels frames: "Allo" (the whole arena, fixed) or "Ego" (follows and turns with the robot)
    view: str = "Allo"
    variant: str = "TestLayout"
    state_layout: str = "shared"
    render_size: int = 64
    frames: int = 150_000
    expert_fraction: float = 1.0 / 3.0
    #: expert policy per embodiment ("reactive" needs Gripper/Shortstick; the rest use the planner)
    experts: dict = field(default_factory=lambda: {"Gripper": "reactive"})
    noise_std: float = 0.3
    pause_prob: float = 0.1
    seed: int = 0

    def __post_init__(self) -> None:
        from envs.sweep.ids import OBS_TYPES, STATE_LAYOUTS, VARIANTS, VIEW_MODES

        choice(self.obs, OBS_TYPES, "obs")
        choice(self.view, VIEW_MODES, "data.view")
        if self.view != "Allo" and self.obs != "Pixels":
            raise ValueError(f"data.view {self.view!r} is a camera setting of Pixels frames; data.obs is {self.obs!r}")
        choice(self.variant, VARIANTS, "variant")
        choice(self.state_layout, STATE_LAYOUTS, "state_layout")
        if not 0.0 < float(self.expert_fraction) <= 1.0:
            raise ValueError(f"expert_fraction must lie in (0, 1], got {self.expert_fraction}")
        if int(self.frames) <= 0:
            raise ValueError(f"frames must be positive, got {self.frames}")
        for body, name in self.experts.items():
            choice(body, EMBODIMENTS, "embodiment in data.experts")
            choice(name, ("expert", "reactive"), f"expert for {body}")


@dataclass
class DownstreamConfig:
    """The offline learner's data, settings and evaluation."""

    #: labelled Gripper transitions of every arm but the oracle (a subsample of its data, drawn per seed)
    transitions: int = 10_000
    steps: int = 20_000  #: gradient steps per unit (an arm's ``steps`` in ``arm_settings`` overrides it)
    eval_interval: int = 5_000  #: gradient steps between evaluations (each saves the model, to resume from)
    #: TestLayout episodes per evaluation; the score is their mean ``eval_score`` (debris swept, 0 to 1)
    eval_episodes: int = 50
    eval_seed: int = 10_000_000  #: first episode seed of the evaluation (no dataset uses these seeds)
    mode: str = "regularised"
    #: "shared": one encoder for V, Q and the actor in every IQL arm (phi's when pre-trained; the actor reads it
    #: detached; behaviour cloning keeps its own); "v_only": phi in V, Q and the actor with their own encoders;
    #: "each": every network (IQL's V, Q and actor, CQLSAC's critic and actor) has its own encoder, a copy of phi
    #: in the representation arms, trained by that network's own loss, so phi reaches the actor and the actor's
    #: loss shapes its copy (the regulariser acts on V's copy, CQLSAC's critic's). Arms without phi get random
    #: encoders, so for IQL they are v_only's units; "critic" (IQL): V and Q share one encoder (phi's when
    #: pre-trained; an untrained one otherwise), so Q - V compares two heads on the same features, and the actor
    #: has its own (a copy of phi in the representation arms), trained by its loss
    placement: str = "shared"
    alpha: float = 10.0
    net_arch: Any = field(default_factory=lambda: [256, 256])  # a list, or a dict with keys pi, qf, vf
    iql: dict = field(default_factory=dict)  # IQL keyword arguments (expectile, temperature, ...)
    #: per-arm overrides of mode / placement / alpha / steps, e.g. {icvf_cross: {mode: frozen}}
    arm_settings: dict = field(default_factory=dict)
    #: the offline learner of the iql and rlv arms: "iql" or "cqlsac" (the bc arms are IQL's actor either way)
    algo: str = "iql"
    cqlsac: dict = field(default_factory=dict)  # CQLSAC keyword arguments (cql_alpha, ...) with algo cqlsac
    #: the encoder of the arms without a representation (every network's own, untrained), one of
    #: ``sb3_icvf.nets.ENCODERS`` with ``encoder_kwargs``; None: SB3's NatureCNN. Arms with phi use phi's encoder,
    #: so with such arms it must be their pre-training's encoder (checked at load)
    encoder: str | None = None
    encoder_kwargs: dict = field(default_factory=dict)
    #: IQL's actor head (its iql arms' and every bc arm's): "deterministic" (squared-error cloning), "gaussian" or
    #: "mixture" (``n_components`` Gaussians: where the data's actions split, it acts with one mode, not their mean)
    actor: str = "deterministic"
    n_components: int = 5

    def __post_init__(self) -> None:
        choice(self.mode, MODES, "mode")
        choice(self.algo, list(ALGOS), "downstream.algo")
        choice(self.placement, PLACEMENTS, "placement")
        _check_placement(self.algo, self.placement, "downstream.placement")
        check_arm_settings(self.arm_settings, ARM_SETTING_KEYS, {"mode": MODES, "placement": PLACEMENTS})
        for arm, over in self.arm_settings.items():
            if not isinstance(over.get("raw_state", False), bool):
                raise ValueError(f"raw_state of {arm} must be true or false, got {over['raw_state']!r}")
            if "placement" in over:
                _check_placement(self.algo, over["placement"], f"the placement of arm {arm}")
        if self.eval_interval <= 0 or self.steps <= 0:
            raise ValueError("steps and eval_interval must be positive")
        if not isinstance(self.iql, dict) or not isinstance(self.cqlsac, dict):
            raise ValueError("downstream.iql and downstream.cqlsac must be mappings of keyword arguments")
        if self.algo == "cqlsac" or self.cqlsac:  # (with algo iql the section is unused, and out of the keys)
            _check_cqlsac(self)
        if self.encoder is not None:
            from sb3_icvf.nets import ENCODERS

            choice(self.encoder, ENCODERS, "downstream.encoder")
        if not isinstance(self.encoder_kwargs, dict) or (self.encoder_kwargs and self.encoder is None):
            raise ValueError(f"downstream.encoder_kwargs must be a mapping and needs downstream.encoder, got "
                             f"{self.encoder_kwargs!r} with encoder {self.encoder!r}")
        from sb3_icvf.algos.iql.policies import ACTORS

        choice(self.actor, ACTORS, "downstream.actor")
        if isinstance(self.n_components, bool) or not isinstance(self.n_components, int) or self.n_components < 1:
            raise ValueError(f"downstream.n_components must be a positive int, got {self.n_components!r}")
        if self.actor != "deterministic" and self.algo == "cqlsac":
            raise ValueError(f"downstream.actor {self.actor!r} is IQL's actor head; with downstream.algo cqlsac the "
                             "learner is SAC's Gaussian actor (only the bc arms would read it)")
        if self.iql:  # IQL trains the iql arms and every bc arm, whatever algo is
            from sb3_icvf.algos import IQL

            _check_learner_section("downstream.iql", IQL, self.iql)


def _check_placement(algo: str, placement: str, what: str) -> None:
    """A ValueError when ``algo`` has no such placement of phi, naming the ones it has."""
    if placement not in ALGOS[algo]:
        raise ValueError(f"{what} is {placement!r}, which downstream.algo {algo!r} does not support (CQLSAC has no "
                         f"V to hold phi alone, and its critic's one encoder makes 'each' IQL's 'critic'); valid placements for {algo}: {', '.join(ALGOS[algo])}")


def _check_learner_section(section: str, algo_cls: type, kwargs: dict[str, Any]) -> None:
    """The framework's learner-section checks, with the swap's Box actions."""
    import gymnasium as gym

    check_learner_keywords(section, algo_cls, kwargs, gym.spaces.Box(-1.0, 1.0, (1,), np.float32))


def _check_cqlsac(cfg: DownstreamConfig) -> None:
    """The CQLSAC section's checks (see :func:`check_learner_keywords`) and a net_arch dict without pi or qf."""
    from sb3_icvf.algos import CQLSAC

    _check_learner_section("downstream.cqlsac", CQLSAC, cfg.cqlsac)
    if cfg.algo == "cqlsac" and isinstance(cfg.net_arch, dict) and not {"pi", "qf"} <= set(cfg.net_arch):
        raise ValueError(f"downstream.net_arch for cqlsac needs keys pi and qf (actor, critics), got {sorted(cfg.net_arch)}")


@dataclass
class SwapConfig(Sections):
    """The whole experiment; read from YAML with :meth:`from_yaml` (unknown keys are errors)."""

    SECTIONS = {"data": DataConfig, "pretrain": PretrainConfig, "downstream": DownstreamConfig}

    name: str = "embodiment_swap"
    seeds: list = field(default_factory=lambda: [0, 1, 2])
    arms: list = field(default_factory=lambda: ["none", "icvf_same", "icvf_cross", "oracle", "bc_expert"])
    data: DataConfig = field(default_factory=DataConfig)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    downstream: DownstreamConfig = field(default_factory=DownstreamConfig)
    cache_dir: str = "results/cache/embodiment_swap"
    workers: int = 1
    probe_episodes: int = 500  # Gripper episodes (evenly spread) of the linear probes, a fifth held out

    def __post_init__(self) -> None:
        for arm in self.arms:
            choice(arm, list(ARMS), "arm")
        if not self.seeds:
            raise ValueError("seeds must name at least one seed")
        self.pretrain.check_methods({ARMS[a].method for a in self.arms if pretrains(a)})
        raw = sorted(a for a, over in self.downstream.arm_settings.items() if over.get("raw_state"))
        if raw and self.data.obs != "State":  # at load time, not after collection and pre-training
            raise ValueError(f"raw_state of {raw} needs State observations ([s, phi(s)]); data.obs is {self.data.obs!r}")
        iql = sorted(a for a in self.arms if unit_algo(self.downstream, a) == "iql")
        arch = self.downstream.net_arch
        if iql and isinstance(arch, dict) and set(arch) != {"pi", "qf", "vf"}:
            raise ValueError(f"downstream.net_arch of the IQL units (arms {iql}) needs keys pi, qf and vf, "
                             f"got {sorted(arch)}")
        augmented = [f"downstream.{k}" for k in ("iql", "cqlsac") if getattr(self.downstream, k).get("augmentation")]
        if augmented and self.data.obs != "Pixels":  # the learners augment frames only
            raise ValueError(f"{' and '.join(augmented)} set augmentation, which is for Pixels frames; "
                             f"data.obs is {self.data.obs!r}")
        if self.downstream.encoder is not None and self.data.obs != "Pixels":
            raise ValueError(f"downstream.encoder {self.downstream.encoder!r} is for Pixels frames; data.obs is "
                             f"{self.data.obs!r}")
        if self.data.obs == "Pixels":
            self._check_frame_size()
            self._check_downstream_encoder()

    def _check_downstream_encoder(self) -> None:
        """With ``downstream.encoder`` set, the arms with phi must pre-train that encoder (with its keywords), so
        every arm's networks have one architecture and only the initialisation differs."""
        from sb3_icvf.baselines import method_class

        dcfg = self.downstream
        if dcfg.encoder is None:
            return
        for method in sorted({ARMS[a].method for a in self.arms if pretrains(a)}):
            conf = method_class(method).resolve_config(self.pretrain.method_settings(method), preset=self.pretrain.preset)
            if (conf.encoder, dict(conf.encoder_kwargs)) != (dcfg.encoder, dict(dcfg.encoder_kwargs)):
                raise ValueError(f"downstream.encoder {dcfg.encoder!r} ({dcfg.encoder_kwargs}) differs from the "
                                 f"pre-training encoder {conf.encoder!r} ({conf.encoder_kwargs}) of method {method!r}: "
                                 "the arms without phi would not have phi's architecture")

    def _check_frame_size(self) -> None:
        """Each encoder the arms use (each pre-training method's, and the downstream Nature CNN of the arms
        without a representation) built on a zero frame of ``data.render_size``: a frame too small for one is
        an error at load, not after collection. Torch's global RNG is left as it was."""
        import gymnasium as gym
        import torch as th
        from stable_baselines3.common.torch_layers import NatureCNN

        from sb3_icvf.baselines import method_class
        from sb3_icvf.nets.encoders import build_encoder

        size = int(self.data.render_size)
        space = gym.spaces.Box(0, 255, (3, size, size), np.uint8)
        encoders: dict[str, Callable[[], Any]] = {}
        for method in sorted({ARMS[a].method for a in self.arms if pretrains(a)}):
            conf = method_class(method).resolve_config(self.pretrain.method_settings(method), preset=self.pretrain.preset)
            encoders[f"pre-training encoder {conf.encoder!r} of method {method!r}"] = (
                lambda c=conf: build_encoder(c.encoder, space, **c.encoder_kwargs))
        scratch = sorted(a for a in self.arms if not pretrains(a))
        dcfg = self.downstream
        if scratch and dcfg.encoder is None:
            encoders[f"the downstream Nature CNN of arms {scratch}"] = lambda: NatureCNN(space)
        elif scratch:
            encoders[f"the downstream encoder {dcfg.encoder!r} of arms {scratch}"] = (
                lambda: build_encoder(dcfg.encoder, space, **dcfg.encoder_kwargs))
        for what, build in encoders.items():
            with th.random.fork_rng(devices=[]):
                try:
                    build()
                except TypeError as err:  # keywords the encoder does not take
                    raise ValueError(f"{what}: bad encoder keywords ({err})") from None
                except (RuntimeError, ValueError) as err:
                    raise ValueError(f"data.render_size {size}: {what} does not fit {size}x{size} frames ({err}); "
                                     "use larger frames or another encoder") from None


__all__ = [
    "DataConfig", "DownstreamConfig", "SwapConfig"
]
