"""The Atari experiment's config: the videos (made here, or the user's), the labelled data, pre-training,
CQL QR-DQN and its evaluation, the action probe, and the whole experiment (:class:`AtariConfig`), checked
when it loads."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sb3_icvf.experiments.atari.arms import ARMS, ICVF_PRETRAIN, MODES, SHARED_PRETRAIN
from sb3_icvf.experiments.framework.config import PretrainConfig as _PretrainConfig
from sb3_icvf.experiments.framework.config import Sections, check_arm_settings, check_learner_keywords, choice


@dataclass
class VideoConfig:
    """The passive data: videos made here (the default) or a folder of the user's own with a manifest."""

    video_dir: str | None = None  # the user's videos; None: generate them
    manifest: str | None = None  # the user's manifest (default <video_dir>/manifest.yaml)
    videos: int = 2  # generated videos per game
    frames: int = 20_000  # video frames per generated video (at 30 fps: one kept frame per 2, an agent step)
    size: list = field(default_factory=lambda: [320, 240])  # generated video (width, height)
    fps: float = 30.0
    corruptions: list | None = None  # None: every corruption of envs.atari.CORRUPTIONS
    epsilon: float = 0.1  # the video player's random-action rate (the labelled data's player differs)
    seed: int = 1000

    def __post_init__(self) -> None:
        if int(self.videos) <= 0 or int(self.frames) <= 0:
            raise ValueError("videos.videos and videos.frames must be positive")
        if not 0.0 <= float(self.epsilon) <= 1.0:
            raise ValueError(f"videos.epsilon must lie in [0, 1], got {self.epsilon}")


@dataclass
class LabelledConfig:
    """The downstream (actionful) data: the RAM controller's epsilon-greedy play, or DQN-Replay files."""

    transitions: int = 100_000
    epsilon: float = 0.3
    seed: int = 0
    replay_dir: str | None = None  # a Dopamine replay_logs folder; "{game}" is replaced by the game name
    replay_checkpoints: list | None = None  # None: every checkpoint in the folder
    oracle_transitions: int | None = None  # None: as many as the passive frames

    def __post_init__(self) -> None:
        if int(self.transitions) < 2:
            raise ValueError(f"labelled.transitions must be >= 2, got {self.transitions}")
        if not 0.0 <= float(self.epsilon) <= 1.0:
            raise ValueError(f"labelled.epsilon must lie in [0, 1], got {self.epsilon}")


@dataclass
class PretrainConfig(_PretrainConfig):
    """Pre-training settings: ``shared`` overrides apply to every method, ``icvf`` to the ICVF only."""

    preset: str = "image"
    steps: int = 50_000
    shared: dict = field(default_factory=dict)
    per_seed: bool = False


@dataclass
class DownstreamConfig:
    """CQL QR-DQN's settings and the evaluation."""

    steps: int = 100_000  #: CQL QR-DQN gradient steps per unit
    #: gradient steps between evaluations (each also saves the unit's model, so a stopped unit resumes there)
    eval_interval: int = 25_000
    eval_episodes: int = 10  #: games played per evaluation, with sticky actions
    #: first episode seed of the evaluation games (one above another per episode; no dataset uses them)
    eval_seed: int = 10_000_000
    max_episode_steps: int = 27_000  # agent steps (108k emulator frames: the ALE's usual cap)
    sticky_actions: bool = True
    mode: str = "regularised"
    alpha: float = 10.0  # the paper's Atari alpha for ICVF (comparison methods: PAPER_ALPHA[m]["atari"])
    net_arch: list = field(default_factory=list)  # layers between phi(s) and the quantile head
    n_quantiles: int = 200
    cql: dict = field(default_factory=dict)  # CQLQRDQN keywords: cql_alpha, learning_rate, batch_size, ...
    # phi(s) standardised per feature by its mean and std over labelled frames (fixed at the start; see
    # sb3_icvf.extractor.feature_statistics): every arm's head then sees inputs of unit scale
    standardize_features: bool = False
    standardize_frames: int = 2000
    arm_settings: dict = field(default_factory=dict)  # per arm: mode / alpha / steps
    #: keywords of RLV's inverse and reward models (sb3_icvf.rlv.fit_inverse_model: steps, batch_size, ...)
    rlv: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        choice(self.mode, MODES, "mode")
        bad = sorted(set(self.rlv) - {"steps", "batch_size", "learning_rate", "weight_decay", "hidden_dims", "encoder"})
        if bad:
            raise ValueError(f"unknown downstream.rlv keys {bad}; valid: batch_size, encoder, hidden_dims, "
                             "learning_rate, steps, weight_decay")
        check_arm_settings(self.arm_settings, ("mode", "alpha", "steps"), {"mode": MODES})
        if not isinstance(self.standardize_features, bool):
            raise ValueError(f"downstream.standardize_features must be true or false, got {self.standardize_features!r}")
        for key in ("steps", "eval_interval", "eval_episodes", "max_episode_steps", "n_quantiles", "standardize_frames"):
            if int(getattr(self, key)) <= 0:
                raise ValueError(f"downstream.{key} must be positive, got {getattr(self, key)}")
        import gymnasium as gym

        from sb3_icvf.algos import CQLQRDQN

        check_learner_keywords("downstream.cql", CQLQRDQN, self.cql, gym.spaces.Discrete(2))


@dataclass
class ProbeConfig:
    """The action probe: a linear head on frozen features predicting the controller's action at epsilon 0."""

    frames: int = 5000
    test_fraction: float = 0.3  # the last episodes' share, held out
    seed: int = 20_000_000
    ridge: float = 1.0

    def __post_init__(self) -> None:
        if int(self.frames) < 10 or not 0.0 < float(self.test_fraction) < 1.0:
            raise ValueError("probe.frames must be >= 10 and probe.test_fraction in (0, 1)")


@dataclass
class AtariConfig(Sections):
    """The whole experiment; read from YAML with :meth:`from_yaml` (unknown keys are errors)."""

    SECTIONS = {"videos": VideoConfig, "labelled": LabelledConfig, "pretrain": PretrainConfig,
                "downstream": DownstreamConfig, "probe": ProbeConfig}

    name: str = "atari"  #: the run's name (the default results folder is results/<name>)
    games: list = field(default_factory=lambda: ["Pong", "Breakout"])  #: ALE games (each needs a RAM controller)
    seeds: list = field(default_factory=lambda: [0, 1])  #: downstream seeds (100 and up: selection only)
    arms: list = field(default_factory=lambda: ["none", "icvf"])  #: names in ``ARMS``
    videos: VideoConfig = field(default_factory=VideoConfig)
    labelled: LabelledConfig = field(default_factory=LabelledConfig)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    downstream: DownstreamConfig = field(default_factory=DownstreamConfig)
    probe: ProbeConfig = field(default_factory=ProbeConfig)
    cache_dir: str = "results/cache/atari"  #: data, checkpoints and unit models, keyed by what makes them
    workers: int = 1  #: processes for the units of a stage (one torch thread each)
    code: dict = field(default_factory=dict)  # provenance recorded when a run starts (never part of a key)

    def __post_init__(self) -> None:
        from envs.atari import GAMES, game_name

        if not self.seeds or not self.games or not self.arms:
            raise ValueError("seeds, games and arms must each name at least one entry")
        try:
            self.games = [game_name(g) for g in self.games]
        except ValueError as err:
            raise ValueError(f"unknown game in games {self.games}: {err} (valid: {', '.join(GAMES)})") from None
        if len(set(self.games)) != len(self.games):
            raise ValueError(f"games lists a game twice: {self.games}")
        for arm in self.arms:
            choice(arm, list(ARMS), "arm")
        # the ICVF's network is always built (the random initialisation of the arms without pre-training)
        self.pretrain.check_methods({"icvf"} | {ARMS[a].method for a in self.arms if ARMS[a].method is not None},
                                    lambda method: pretrain_overrides(self, method))
        if self.videos.video_dir is not None and any(ARMS[a].data == "oracle" for a in self.arms):
            raise ValueError("the oracle arm needs videos made here (their true actions): drop it or videos.video_dir")


def pretrain_overrides(cfg: AtariConfig, method: str) -> dict[str, Any]:
    """The method's config: the experiment's shared settings, then ``pretrain.shared``, then the method's own
    (``pretrain.icvf`` for the ICVF, ``pretrain.methods[method]`` for the others)."""
    over = {**SHARED_PRETRAIN, **cfg.pretrain.shared}
    if method == "icvf":
        over = {**over, **ICVF_PRETRAIN}
    return {**over, **cfg.pretrain.method_settings(method)}


__all__ = [
    "AtariConfig", "DownstreamConfig", "LabelledConfig", "PretrainConfig", "ProbeConfig", "VideoConfig",
    "pretrain_overrides"
]
