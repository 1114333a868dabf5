"""The Atari experiment (the paper's "Learning from YouTube videos", Figure 4): pre-train on gameplay videos
that are not the agent's own frames, then learn offline with CQL QR-DQN from 100k actionful transitions.

Stages per game, each cached by the settings that make it and the stage's :data:`CACHE_VERSION` (see
:mod:`sb3_icvf.experiments.cache`; an interrupted run resumes):

1. **data**:
   - *passive*: by default ``videos.videos`` corrupted gameplay videos made here (colour shift, offset and
     scaled window, logo, blur, dropped frames; :func:`envs.atari.write_game_video`), played by the RAM
     controller at ``videos.epsilon`` (not the downstream data's player), ingested with their manifest
     into 84 x 84 frames; ``videos.video_dir`` (and ``videos.manifest``) use a folder of the user's own
     videos instead (e.g. the paper's table, ``zoo_configs/atari_youtube_videos.yaml``);
   - *labelled*: ``labelled.transitions`` transitions of the RAM controller at ``labelled.epsilon`` (or a
     uniform sample of DQN-Replay checkpoints when ``labelled.replay_dir`` is given);
   - *oracle*: the videos' player recorded with its true actions and rewards on clean frames (made here, so
     only with generated videos): the learner's upper bound on what the passive play holds;
   - *probe*: held-out episodes of the controller at epsilon 0 (a strong player) for the action probe;
2. **pretrain**: per game, method and seed the representation on the passive frames (ICVF: Nature CNN on
   (4, 84, 84) stacks, the release's Atari goal sampling, pad-8 shifts with contrast and brightness jitter);
   the ``none`` and ``oracle`` arms start from the same network randomly initialised (no pre-training),
   which is also the probe's ``random`` encoder;
3. **downstream**: per game, arm and seed, :class:`~sb3_icvf.algos.CQLQRDQN` with the representation as its
   features extractor, ``frozen``, ``finetuned`` or ``regularised`` (finetuned with ``alpha`` x the
   pre-training loss on passive batches; the paper's alpha 10); mean return over ``eval_episodes``
   episodes with sticky actions, every ``eval_interval`` gradient steps and at the end;
4. **report**: metrics CSV, table (arms x games, mean +- std over seeds), learning curves, V(s, z, z) along
   a probe episode for a few intentions, the action probe (``probes.json``) and ``summary.json``
   (``{game}/{arm}/mean|std|n_seeds``, game in lower case).

Arms are registry entries (:data:`ARMS`, :func:`register_arm`): comparison methods join by name.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_icvf.data.io import atomic_write, write_json
from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.experiments import cache as caching
from sb3_icvf.experiments.common import PretrainConfig as _PretrainConfig
from sb3_icvf.experiments.common import (
    choice,
    feature_scale,
    map_jobs,
    plot_learning_curves,
    sections_from_dict,
    summary_entries,
    train_offline_unit,
    write_metrics_csv,
    write_summary,
)
from sb3_icvf.probes import feature_spread

MODES = ("frozen", "finetuned", "regularised")
LABELS = ("labelled", "oracle", "rlv")
LEARNERS = ("cql", "bc")
#: CQLQRDQN keywords that make it behaviour cloning (the CQL term is the cross-entropy under softmax(Q))
BC_KWARGS: dict[str, float] = {"td_weight": 0.0, "cql_alpha": 1.0}
#: Each stage's cache version: bump one on purpose when a change alters what that stage computes (its
#: cached results are then recomputed); settings are in the keys already.
CACHE_VERSION: dict[str, int] = {"data": 1, "pretrain": 1, "downstream": 1}
#: Pre-training settings every method shares here (the release's Atari encoder and augmentation).
SHARED_PRETRAIN: dict[str, Any] = {"encoder": "nature", "augmentation": {"pad": 8, "contrast": 0.1, "brightness": 0.1}}
#: ICVF-only settings: the release's video goal sampling (goal = i + 1 + U{0..99}, intent = goal + U{0..99}).
ICVF_PRETRAIN: dict[str, Any] = {"goal_mode": "atari"}


@dataclass(frozen=True)
class ArmSpec:
    """One arm: the method it pre-trains (None: a randomly initialised network), its mode and its data."""

    method: str | None = "icvf"  # sb3_icvf.methods.METHODS, or None for no pre-training
    mode: str | None = None  # frozen / finetuned / regularised; None: downstream.mode
    #: "labelled" (the downstream transitions), "oracle" (the videos' play, labelled) or "rlv" (the labelled
    #: transitions plus the videos' frames with actions and rewards from RLV's models fitted on them)
    data: str = "labelled"
    description: str = ""
    #: "cql" (CQL QR-DQN) or "bc" (the same network trained by cross-entropy on the data's actions alone:
    #: CQLQRDQN with td_weight 0 and cql_alpha 1; what the labelled actions allow without any value learning)
    learner: str = "cql"


ARMS: dict[str, ArmSpec] = {
    "none": ArmSpec(None, mode="finetuned", description="CQL QR-DQN from a randomly initialised network"),
    "icvf": ArmSpec("icvf", description="ICVF pre-trained on the videos (mode: downstream.mode)"),
    "icvf_frozen": ArmSpec("icvf", mode="frozen", description="ICVF, representation frozen"),
    "icvf_finetuned": ArmSpec("icvf", mode="finetuned", description="ICVF, finetuned without the regulariser"),
    "icvf_regularised": ArmSpec("icvf", mode="regularised", description="ICVF, finetuned with alpha x ICVF loss"),
    "random_frozen": ArmSpec(None, mode="frozen", description="the same head on the randomly initialised network, "
                             "frozen: the control that says whether a frozen representation adds anything"),
    "bc": ArmSpec(None, mode="finetuned", learner="bc",
                  description="behaviour cloning on the labelled transitions (the same network, randomly initialised)"),
    "oracle": ArmSpec(None, mode="finetuned", data="oracle",
                      description="CQL QR-DQN on the videos' play with its true actions and rewards"),
    **{m: ArmSpec(m, description=f"{m} representation") for m in ("vip", "cpc", "curl", "apv")},
    "rlv": ArmSpec(None, mode="finetuned", data="rlv",
                   description="CQL QR-DQN on the labelled transitions plus the videos relabelled by RLV's models"),
}


def register_arm(name: str, spec: ArmSpec) -> None:
    """Add an arm that configs can then name in ``arms``."""
    if name in ARMS:
        raise ValueError(f"arm {name!r} is already registered")
    if spec.data not in LABELS or (spec.mode is not None and spec.mode not in MODES) or spec.learner not in LEARNERS:
        raise ValueError(f"bad arm spec {spec}: data must be one of {LABELS}, mode one of {MODES} or None, "
                         f"learner one of {LEARNERS}")
    ARMS[name] = spec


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

    steps: int = 100_000
    eval_interval: int = 25_000
    eval_episodes: int = 10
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
        for arm, over in self.arm_settings.items():
            bad = sorted(set(over) - {"mode", "alpha", "steps"})
            if bad:
                raise ValueError(f"unknown arm_settings keys {bad} for {arm!r}; valid: alpha, mode, steps")
            if "mode" in over:
                choice(over["mode"], MODES, f"mode of {arm}")
        if not isinstance(self.standardize_features, bool):
            raise ValueError(f"downstream.standardize_features must be true or false, got {self.standardize_features!r}")
        for key in ("steps", "eval_interval", "eval_episodes", "max_episode_steps", "n_quantiles", "standardize_frames"):
            if int(getattr(self, key)) <= 0:
                raise ValueError(f"downstream.{key} must be positive, got {getattr(self, key)}")
        taken = sorted({"policy_kwargs", "dataset", "passive_dataset", "representation_alpha"} & set(self.cql))
        if taken:
            raise ValueError(f"downstream.cql may not set {taken}: the experiment sets them")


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
class AtariConfig:
    """The whole experiment; read from YAML with :meth:`from_yaml` (unknown keys are errors)."""

    name: str = "atari"
    games: list = field(default_factory=lambda: ["Pong", "Breakout"])
    seeds: list = field(default_factory=lambda: [0, 1])
    arms: list = field(default_factory=lambda: ["none", "icvf"])
    videos: VideoConfig = field(default_factory=VideoConfig)
    labelled: LabelledConfig = field(default_factory=LabelledConfig)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    downstream: DownstreamConfig = field(default_factory=DownstreamConfig)
    probe: ProbeConfig = field(default_factory=ProbeConfig)
    cache_dir: str = "results/cache/atari"
    workers: int = 1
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

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> AtariConfig:
        """Build from nested dicts, naming unknown keys at every level."""
        return sections_from_dict(cls, values, {"videos": VideoConfig, "labelled": LabelledConfig,
                                                "pretrain": PretrainConfig, "downstream": DownstreamConfig,
                                                "probe": ProbeConfig})

    @classmethod
    def from_yaml(cls, path: str | Path) -> AtariConfig:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"experiment config {path} does not exist")
        return cls.from_dict(yaml.safe_load(path.read_text()) or {})

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def freeze_code(cfg: AtariConfig) -> AtariConfig:
    """Record in ``cfg.code`` the code the run starts with (its provenance; kept where already set)."""
    cfg.code = cfg.code or dict(caching.provenance())
    return cfg


# ----------------------------------------------------------------------------------- data
def _data_dir(cfg: AtariConfig) -> Path:
    return Path(cfg.cache_dir) / "data"


def _data_path(cfg: AtariConfig, game: str, kind: str, spec: dict[str, Any]) -> Path:
    key = caching.cache_key(f"data/{kind}", CACHE_VERSION["data"], spec)
    return _data_dir(cfg) / f"{game.lower()}-{kind}-{key}.npz"


def passive_spec(cfg: AtariConfig, game: str) -> dict[str, Any]:
    v = caching.meaningful(cfg.videos)
    if cfg.videos.video_dir is not None:  # the user's files: name them, and their sizes, in the key
        folder = Path(cfg.videos.video_dir)
        if not folder.is_dir():
            raise FileNotFoundError(f"videos.video_dir {folder} is not a folder")
        files = sorted(p for p in folder.iterdir() if p.is_file())
        v["files"] = [(p.name, p.stat().st_size) for p in files]
    return {"game": game, "videos": v}


def passive_path(cfg: AtariConfig, game: str) -> Path:
    return _data_path(cfg, game, "passive", passive_spec(cfg, game))


def labelled_spec(cfg: AtariConfig, game: str) -> dict[str, Any]:
    spec = {"game": game, **caching.meaningful(cfg.labelled)}
    spec.pop("oracle_transitions", None)
    return spec


def labelled_path(cfg: AtariConfig, game: str) -> Path:
    return _data_path(cfg, game, "labelled", labelled_spec(cfg, game))


def oracle_spec(cfg: AtariConfig, game: str) -> dict[str, Any]:
    return {"game": game, "videos": caching.meaningful(cfg.videos), "transitions": cfg.labelled.oracle_transitions}


def oracle_path(cfg: AtariConfig, game: str) -> Path:
    return _data_path(cfg, game, "oracle", oracle_spec(cfg, game))


def probe_path(cfg: AtariConfig, game: str) -> Path:
    return _data_path(cfg, game, "probe", {"game": game, **caching.meaningful(cfg.probe)})


def _user_manifest(cfg: AtariConfig, game: str) -> list[Any]:
    """The user's manifest rows of ``game`` whose files are in the video folder; clear errors otherwise."""
    from sb3_icvf.data.videos import find_video, read_manifest

    folder = Path(cfg.videos.video_dir)  # type: ignore[arg-type]
    if not folder.is_dir():
        raise FileNotFoundError(f"videos.video_dir {folder} is not a folder")
    manifest = Path(cfg.videos.manifest) if cfg.videos.manifest else folder / "manifest.yaml"
    if not manifest.is_file():
        raise FileNotFoundError(f"video manifest {manifest} does not exist (set videos.manifest)")
    rows = [s for s in read_manifest(manifest) if s.game == game]
    if not rows:
        raise ValueError(f"the manifest {manifest} has no {game} videos")
    present = [s for s in rows if find_video(folder, s.video_id) is not None]
    if not present:
        raise FileNotFoundError(
            f"{folder} holds none of the manifest's {len(rows)} {game} videos "
            f"(e.g. {rows[0].video_id}.mp4); download them or point videos.video_dir elsewhere")
    return present


def make_passive(cfg_dict: dict[str, Any], game: str) -> str:
    """Write (or reuse) the game's passive frames: generated corrupted videos, or the user's, ingested."""
    from sb3_icvf.data.videos import ingest_videos

    cfg = AtariConfig.from_dict(cfg_dict)
    path = passive_path(cfg, game)
    if caching.reuse_file(path):
        return str(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    v = cfg.videos
    if v.video_dir is None:
        from envs.atari import CORRUPTIONS, manifest_row, write_game_video

        folder = path.with_suffix("")  # the videos beside the npz (they are data: never in git)
        rows = []
        for i in range(int(v.videos)):
            video = folder / f"{game.lower()}_{i}.mp4"
            meta = write_game_video(video, game, num_frames=int(v.frames), size=tuple(int(s) for s in v.size),
                                    fps=float(v.fps), corruptions=list(CORRUPTIONS if v.corruptions is None else v.corruptions),
                                    policy="controller", seed=int(v.seed) + i, epsilon=float(v.epsilon))
            rows.append(manifest_row(meta))
        with atomic_write(folder / "manifest.yaml") as f:
            f.write(yaml.safe_dump({"videos": rows}, sort_keys=False).encode())
        result = ingest_videos(folder / "manifest.yaml", folder, frame_stack=4, strict=True)
    else:
        result = ingest_videos(_user_manifest(cfg, game), v.video_dir, frame_stack=4)
    result.dataset.save_npz(path)
    caching.record_provenance(path)
    return str(path)


def make_labelled(cfg_dict: dict[str, Any], game: str) -> str:
    """Write (or reuse) the downstream data: the controller's epsilon-greedy play, or DQN-Replay files."""
    from sb3_icvf.collect.atari import AtariCollectConfig, collect_atari

    cfg = AtariConfig.from_dict(cfg_dict)
    path = labelled_path(cfg, game)
    if caching.reuse_file(path):
        return str(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lab = cfg.labelled
    if lab.replay_dir is not None:
        from sb3_icvf.data.dqn_replay import list_replay_checkpoints, load_dqn_replay

        folder = Path(lab.replay_dir.replace("{game}", game))
        if not folder.is_dir():
            raise FileNotFoundError(f"labelled.replay_dir {folder} is not a folder")
        have = list_replay_checkpoints(folder)
        want = [int(c) for c in lab.replay_checkpoints] if lab.replay_checkpoints is not None else have
        missing = sorted(set(want) - set(have))
        if not want or missing:
            raise FileNotFoundError(f"{folder} lacks the replay checkpoints {missing or want} asked for; it has {have}")
        data = load_dqn_replay(folder, want, n_transitions=int(lab.transitions), seed=int(lab.seed))
        data.save_npz(path)
    else:
        collect_atari(AtariCollectConfig(game=game, epsilon=float(lab.epsilon), steps=int(lab.transitions),
                                         seed=int(lab.seed)), path, "npz", compress=False)
    caching.record_provenance(path)
    return str(path)


def make_oracle(cfg_dict: dict[str, Any], game: str) -> str:
    """Write (or reuse) the videos' player's play with its labels, on clean frames."""
    from sb3_icvf.collect.atari import AtariCollectConfig, collect_atari

    cfg = AtariConfig.from_dict(cfg_dict)
    path = oracle_path(cfg, game)
    if caching.reuse_file(path):
        return str(path)
    n = cfg.labelled.oracle_transitions or len(PassiveDataset.from_npz(passive_path(cfg, game)).transition_indices)
    collect_atari(AtariCollectConfig(game=game, epsilon=float(cfg.videos.epsilon), steps=int(n),
                                     seed=int(cfg.videos.seed)), path, "npz", compress=False)
    caching.record_provenance(path)
    return str(path)


def make_probe(cfg_dict: dict[str, Any], game: str) -> str:
    """Write (or reuse) held-out episodes of the controller at epsilon 0 (the probe's strong player)."""
    from sb3_icvf.collect.atari import AtariCollectConfig, collect_atari

    cfg = AtariConfig.from_dict(cfg_dict)
    path = probe_path(cfg, game)
    if not caching.reuse_file(path):
        collect_atari(AtariCollectConfig(game=game, epsilon=0.0, steps=int(cfg.probe.frames),
                                         seed=int(cfg.probe.seed), max_episode_steps=max(10, int(cfg.probe.frames) // 4)),
                      path, "npz", compress=False)
        caching.record_provenance(path)
    return str(path)


def make_data(cfg_dict: dict[str, Any], game: str) -> None:
    """Every dataset of ``game`` (passive first: the oracle's size follows it)."""
    cfg = AtariConfig.from_dict(cfg_dict)
    make_passive(cfg_dict, game)
    make_labelled(cfg_dict, game)
    if any(ARMS[a].data == "oracle" for a in cfg.arms):
        make_oracle(cfg_dict, game)
    make_probe(cfg_dict, game)


# ----------------------------------------------------------------------------------- pretraining
def method_of(arm: str) -> str:
    """The arm's pretrainer method (the randomly initialised arms use the ICVF's network)."""
    return ARMS[arm].method or "icvf"


def pretrain_overrides(cfg: AtariConfig, method: str) -> dict[str, Any]:
    """The method's config: the experiment's shared settings, then ``pretrain.shared``, then the method's own
    (``pretrain.icvf`` for the ICVF, ``pretrain.methods[method]`` for the others)."""
    over = {**SHARED_PRETRAIN, **cfg.pretrain.shared}
    if method == "icvf":
        over = {**over, **ICVF_PRETRAIN}
    return {**over, **cfg.pretrain.method_settings(method)}


def pretrain_path(cfg: AtariConfig, game: str, method: str, seed: int, steps: int | None = None) -> Path:
    """The checkpoint of ``method`` on ``game`` after ``steps`` (default ``pretrain.steps``; 0: random init)."""
    steps = cfg.pretrain.steps if steps is None else steps
    seed = cfg.pretrain.run_seed(seed, cfg.seeds)
    key = caching.cache_key("pretrain", CACHE_VERSION["pretrain"], {
        "data": passive_path(cfg, game).name, "preset": cfg.pretrain.preset, "steps": steps, "method": method,
        "config": pretrain_overrides(cfg, method), "seed": seed})
    tag = "init" if steps == 0 else method
    return Path(cfg.cache_dir) / "pretrain" / f"{game.lower()}-{tag}-s{seed}-{key}.pt"


def arm_checkpoint(cfg: AtariConfig, game: str, arm: str, seed: int) -> Path:
    """The checkpoint an arm's extractor starts from: its method's, or the random initialisation."""
    if ARMS[arm].method is None:
        return pretrain_path(cfg, game, "icvf", seed, steps=0)
    return pretrain_path(cfg, game, method_of(arm), seed)


def pretrain_one(cfg_dict: dict[str, Any], game: str, method: str, seed: int, steps: int) -> str:
    """Pre-train (or resume, or reuse) ``method`` on the game's passive frames; ``steps=0`` saves the init."""
    import torch as th

    from sb3_icvf.methods import make_pretrainer

    th.set_num_threads(1)
    cfg = AtariConfig.from_dict(cfg_dict)
    path = pretrain_path(cfg, game, method, seed, steps)
    done = path.with_suffix(".done")
    if done.exists():
        caching.note_reuse(path, json.loads(done.read_text()).get("provenance"))
        return str(path)
    passive = PassiveDataset.from_npz(passive_path(cfg, game))
    model = make_pretrainer(method, passive, pretrain_overrides(cfg, method), preset=cfg.pretrain.preset,
                            seed=cfg.pretrain.run_seed(seed, cfg.seeds), device="cpu")
    if steps == 0:
        model.save(path)
    else:
        model.fit(steps, checkpoint_path=path, checkpoint_interval=max(1, steps // 10), log_interval=0)
    write_json(done, {"steps": steps, "provenance": caching.provenance()})
    return str(path)


# ----------------------------------------------------------------------------------- downstream
def arm_setting(cfg: DownstreamConfig, arm: str) -> dict[str, Any]:
    """The arm's mode, alpha and steps: its ``arm_settings`` over its spec and the section's defaults."""
    from sb3_icvf.methods import PAPER_ALPHA

    spec, over = ARMS[arm], cfg.arm_settings.get(arm, {})
    method = spec.method
    alpha = cfg.alpha if method in (None, "icvf") else PAPER_ALPHA[method]["atari"]
    mode = over.get("mode", spec.mode or cfg.mode)
    if method is None and mode == "regularised":
        raise ValueError(f"arm {arm!r} has no pre-training to regularise towards: use mode frozen or finetuned")
    return {"mode": mode, "alpha": float(over.get("alpha", alpha)), "steps": int(over.get("steps", cfg.steps))}


def make_eval_env(cfg: AtariConfig, game: str) -> Any:
    """The evaluation env: sticky actions (by default), episodes capped at ``max_episode_steps`` agent steps."""
    from gymnasium.wrappers import TimeLimit

    from envs.atari import make_atari_env

    env = make_atari_env(game, sticky_actions=bool(cfg.downstream.sticky_actions))
    return TimeLimit(env, max_episode_steps=int(cfg.downstream.max_episode_steps))


def evaluate(model: Any, cfg: AtariConfig, game: str, episodes: int | None = None) -> dict[str, float]:
    """Mean return and length over the evaluation episodes, stepped in lockstep (one batched forward)."""
    n = int(episodes or cfg.downstream.eval_episodes)
    envs_ = [make_eval_env(cfg, game) for _ in range(n)]
    obs = np.stack([e.reset(seed=cfg.downstream.eval_seed + i)[0] for i, e in enumerate(envs_)])
    returns, length = np.zeros(n), np.zeros(n)
    alive = np.ones(n, dtype=bool)
    while alive.any():
        idx = np.flatnonzero(alive)
        actions, _ = model.predict(obs[idx], deterministic=False)  # epsilon = the learner's eval_epsilon
        for j, i in enumerate(idx):
            o, r, term, trunc, _ = envs_[i].step(int(actions[j]))
            obs[i] = o
            returns[i] += float(r)
            length[i] += 1
            alive[i] = not (term or trunc)
    for e in envs_:
        e.close()
    return {"return": float(returns.mean()), "episode_steps": float(length.mean())}


def unit_path(out: Path, game: str, arm: str, seed: int) -> Path:
    return out / "runs" / f"{game.lower()}-{arm}-s{seed}.json"


def final_model_path(cfg: AtariConfig, game: str, arm: str, seed: int, key: str) -> Path:
    return Path(cfg.cache_dir) / "models" / f"{game.lower()}-{arm}-s{seed}-{key}.zip"


def unit_key(cfg: AtariConfig, game: str, arm: str, seed: int) -> str:
    data = oracle_path(cfg, game) if ARMS[arm].data == "oracle" else labelled_path(cfg, game)
    return caching.cache_key("downstream", CACHE_VERSION["downstream"], {
        "downstream": caching.meaningful(cfg.downstream, arm_settings=arm_setting(cfg.downstream, arm)), "data": data.name,
        "ckpt": arm_checkpoint(cfg, game, arm, seed).name, "arm": caching.meaningful(ARMS[arm]), "seed": seed})


def downstream_one(cfg_dict: dict[str, Any], out: str, game: str, arm: str, seed: int) -> dict[str, Any]:
    """Train and evaluate one (game, arm, seed); reuses a finished unit of the same key."""
    import torch as th

    from sb3_icvf.algos import CQLQRDQN
    from sb3_icvf.extractor import feature_statistics, pretrained_policy_kwargs

    th.set_num_threads(1)
    cfg = AtariConfig.from_dict(cfg_dict)
    path = unit_path(Path(out), game, arm, seed)
    key = unit_key(cfg, game, arm, seed)
    if path.exists():
        done = json.loads(path.read_text())
        if done.get("key") == key:
            caching.note_reuse(path, done.get("provenance"))
            return done
        print(caching.stale_unit_line(path, done, key))
    env = make_eval_env(cfg, game)
    data = OfflineDataset.from_npz(oracle_path(cfg, game) if ARMS[arm].data == "oracle" else labelled_path(cfg, game))
    data.check_spaces(env)
    labelled = len(data)
    if ARMS[arm].data == "rlv":  # models fitted on the labelled transitions label the videos' frames
        from sb3_icvf.rlv import rlv_dataset

        fit = {**cfg.downstream.rlv, "seed": seed, "device": "cpu"}
        data = rlv_dataset(data, PassiveDataset.from_npz(passive_path(cfg, game)), reward="model",
                           inverse_kwargs=fit, reward_kwargs=fit, names=("labelled", "relabelled"))
    setting = arm_setting(cfg.downstream, arm)
    ckpt = arm_checkpoint(cfg, game, arm, seed)
    standardize = None
    if cfg.downstream.standardize_features:
        frames = np.random.default_rng(seed).choice(len(data), min(len(data), int(cfg.downstream.standardize_frames)),
                                                    replace=False)
        standardize = feature_statistics(ckpt, data.get(np.sort(frames))["observations"], env.observation_space)
    policy_kwargs = pretrained_policy_kwargs(ckpt, freeze=setting["mode"] == "frozen",
                                       net_arch=[int(h) for h in cfg.downstream.net_arch],
                                       n_quantiles=int(cfg.downstream.n_quantiles), standardize=standardize)
    extra: dict[str, Any] = {}
    if setting["mode"] == "regularised":
        extra = {"passive_dataset": PassiveDataset.from_npz(passive_path(cfg, game)),
                 "representation_alpha": setting["alpha"]}

    learner_kwargs = {**cfg.downstream.cql, **(BC_KWARGS if ARMS[arm].learner == "bc" else {})}

    def build() -> Any:
        return CQLQRDQN("CnnPolicy", env, dataset=data, seed=seed, device="cpu", policy_kwargs=policy_kwargs,
                        **learner_kwargs, **extra)

    def resume(partial: Path) -> Any:
        model = CQLQRDQN.load(partial, env=env, device="cpu")
        model.set_dataset(data)
        if extra:
            model.set_passive_dataset(extra["passive_dataset"], extra["representation_alpha"])
        return model

    final = final_model_path(cfg, game, arm, seed, key)
    holder: dict[str, Any] = {}

    def evaluate_and_keep(model: Any) -> dict[str, float]:
        holder["model"] = model
        return evaluate(model, cfg, game)

    rows = train_offline_unit(
        key=key, partial=Path(cfg.cache_dir) / "cql" / f"{game.lower()}-{arm}-s{seed}-{key}.zip",
        steps=setting["steps"], eval_interval=int(cfg.downstream.eval_interval), build=build, resume=resume,
        evaluate=evaluate_and_keep, row={"task": game.lower(), "seed": seed, "arm": arm},
    )
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(final.stem + ".tmp.zip")
    holder["model"].save(tmp)  # the trained network, for the action probe of the none arm
    tmp.replace(final)
    env.close()
    result = {"key": key, "task": game.lower(), "game": game, "arm": arm, "seed": seed, "setting": setting,
              "labelled": labelled, "relabelled": len(data) - labelled, "final": rows[-1]["return"],
              "model": str(final), "rows": rows, "provenance": caching.provenance()}
    write_json(path, result)
    return result


# ----------------------------------------------------------------------------------- probes and plots
def probe_split(data: OfflineDataset, test_fraction: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Observations, the controller's actions and a held-out mask (the last ``test_fraction`` of the
    transitions, in recording order: later episodes than the training part)."""
    batch = data.get(np.arange(len(data)))
    test = np.zeros(len(data), dtype=bool)
    test[int(round((1.0 - test_fraction) * len(data))):] = True
    return batch["observations"], batch["actions"].astype(np.int64), test


def linear_probe_accuracy(features: np.ndarray, actions: np.ndarray, test: np.ndarray, n_actions: int,
                          ridge: float = 1.0) -> float:
    """Held-out accuracy of a linear head (ridge regression onto one-hot actions, standardised features)."""
    x = np.asarray(features, dtype=np.float64)
    mu, sd = feature_scale(x[~test])
    design = np.c_[(x - mu) / sd, np.ones(len(x))]
    onehot = np.eye(n_actions)[actions]
    a = design[~test]
    coef = np.linalg.solve(a.T @ a + ridge * np.eye(a.shape[1]), a.T @ onehot[~test])
    return float(np.mean((design[test] @ coef).argmax(1) == actions[test]))


def _learner_features(model_path: str, obs: np.ndarray, env: Any) -> np.ndarray:
    """phi(s) of a trained CQL QR-DQN's own features extractor (the none arm's encoder after training)."""
    import torch as th

    from sb3_icvf.algos import CQLQRDQN

    model = CQLQRDQN.load(model_path, env=env, device="cpu")
    net = model.policy.quantile_net
    out = []
    with th.no_grad():
        for chunk in np.array_split(obs, max(1, len(obs) // 256)):
            out.append(net.extract_features(th.as_tensor(chunk), net.features_extractor).numpy())
    return np.concatenate(out)


def action_probes(cfg: AtariConfig, results: list[dict[str, Any]]) -> dict[str, Any]:
    """The action probe per game: ICVF features, the random initialisation, and the none arm's trained encoder."""
    from sb3_icvf.methods import load_pretrainer

    probes: dict[str, Any] = {}
    per_arm: dict[str, list[float]] = {}
    for game in cfg.games:
        data = OfflineDataset.from_npz(probe_path(cfg, game))
        obs, actions, test = probe_split(data, float(cfg.probe.test_fraction))
        n_actions = int(data.action_space.n)
        feats: dict[str, np.ndarray] = {}
        seed = cfg.seeds[0]
        feats["random"] = load_pretrainer(pretrain_path(cfg, game, "icvf", seed, 0), device="cpu").representation(obs)
        for arm in cfg.arms:
            method = ARMS[arm].method
            if method is not None and method not in feats:
                feats[method] = load_pretrainer(pretrain_path(cfg, game, method, seed), device="cpu").representation(obs)
        none = [r for r in results if r["game"] == game and r["arm"] == "none" and r["seed"] == seed]
        if none:
            env = make_eval_env(cfg, game)
            feats["none"] = _learner_features(none[0]["model"], obs, env)
            env.close()
        majority = float(np.mean(actions[test] == np.bincount(actions[~test], minlength=n_actions).argmax()))
        probes[f"{game.lower()}/majority_class_accuracy"] = majority
        for name, x in feats.items():
            acc = linear_probe_accuracy(x, actions, test, n_actions, float(cfg.probe.ridge))
            probes[f"{game.lower()}/{name}_action_probe_accuracy"] = acc
            probes[f"{game.lower()}/{name}_feature_spread"] = feature_spread(x)
            per_arm.setdefault(name, []).append(acc)
        probes[f"{game.lower()}/probe_frames"] = {"train": int((~test).sum()), "test": int(test.sum())}
    for name, accs in per_arm.items():  # the mean over games: the keys the issue names
        probes[f"{name}_action_probe_accuracy"] = float(np.mean(accs))
    return probes


def plot_vzz(cfg: AtariConfig, path: Path) -> None:
    """V(s_t, z, z) along the first probe episode for three intentions z, one panel per game."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sb3_icvf.icvf import ICVF

    fig, axes = plt.subplots(1, len(cfg.games), figsize=(5.2 * len(cfg.games), 3.4), squeeze=False)
    for ax, game in zip(axes[0], cfg.games, strict=True):
        data = OfflineDataset.from_npz(probe_path(cfg, game))
        ends = np.flatnonzero(data.terminations | data.truncations)
        stop = int(ends[0]) + 1 if len(ends) else len(data)
        traj = data.get(np.arange(min(stop, 600)))["observations"]
        model = ICVF.load(pretrain_path(cfg, game, "icvf", cfg.seeds[0]), device="cpu")
        for t in sorted({len(traj) // 4, len(traj) // 2, 3 * len(traj) // 4}):
            z = np.repeat(traj[t : t + 1], len(traj), axis=0)
            ax.plot(model.value(traj, z, z), label=f"z = s_{t}")
            ax.axvline(t, color="grey", lw=0.5, ls=":")
        ax.set_title(f"{game}: V(s_t, z, z), ICVF")
        ax.set_xlabel("step t of a held-out episode (controller, epsilon 0)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


# ----------------------------------------------------------------------------------- report
def behaviour_return(path: Path) -> float | None:
    """The mean episode return a collected dataset's metadata records (None for data without it, e.g. replay)."""
    if not path.is_file():
        return None
    with np.load(path) as z:  # reads only the metadata entry, not the frames
        if "metadata" not in z.files:
            return None
        value = json.loads(str(z["metadata"])).get("mean_return")
    return None if value is None else float(value)


def summarise(cfg: AtariConfig, results: list[dict[str, Any]], probes: dict[str, Any]) -> tuple[dict[str, float], str]:
    """``summary.json`` entries and the table: arms as rows, games as columns, then the action probe."""
    summary: dict[str, float] = {}
    games = [g.lower() for g in cfg.games]
    lines = ["| arm | " + " | ".join(cfg.games) + " | " + " | ".join(f"{g} (mean over evaluations)" for g in cfg.games) + " |",
             "|---" * (2 * len(games) + 1) + "|"]
    for arm in cfg.arms:
        cells, curve_cells = [], []
        for game in games:
            units = [r for r in results if r["arm"] == arm and r["task"] == game]
            if not units:
                cells.append("-")
                curve_cells.append("-")
                continue
            entries = summary_entries(game, arm, [r["final"] for r in units])
            summary.update(entries)
            cells.append(f"{entries[f'{game}/{arm}/mean']:.1f} +- {entries[f'{game}/{arm}/std']:.1f}")
            aucs = [float(np.mean([row["return"] for row in r["rows"]])) for r in units]
            summary[f"{game}/{arm}/curve_mean"] = float(np.mean(aucs))
            curve_cells.append(f"{np.mean(aucs):.1f} +- {np.std(aucs):.1f}")
        lines.append(f"| {arm} | " + " | ".join(cells) + " | " + " | ".join(curve_cells) + " |")
    behaviour = {g: behaviour_return(labelled_path(cfg, g)) for g in cfg.games}
    if any(v is not None for v in behaviour.values()):  # what the learner's data scored: the bar to clear
        for g, v in behaviour.items():
            if v is not None:
                summary[f"{g.lower()}/behaviour/mean"] = v
        cells = [("-" if v is None else f"{v:.1f}") for v in behaviour.values()]
        lines.append(f"| labelled data's player (epsilon {cfg.labelled.epsilon}) | " + " | ".join(cells)
                     + " |" + " |" * len(games))
    d = cfg.downstream
    note = (f"\nFinal mean return over {d.eval_episodes} episodes (sticky actions: {d.sticky_actions}, at most "
            f"{d.max_episode_steps} agent steps), mean +- std over seeds {cfg.seeds}; pre-training "
            f"{cfg.pretrain.steps} steps on the videos; CQL QR-DQN {d.steps} steps on "
            f"{cfg.labelled.transitions} labelled transitions."
            + (" The labelled data's player: the mean return of its whole collected episodes (no sticky actions, "
               "no cap)." if any(v is not None for v in behaviour.values()) else "") + "\n")
    names = sorted({k.split("/")[1].removesuffix("_action_probe_accuracy") for k in probes
                    if "/" in k and k.endswith("_action_probe_accuracy")})
    probe_lines = ["", "Action probe (held-out accuracy of a linear head on frozen features predicting the "
                   "controller's action at epsilon 0):", "",
                   "| features | " + " | ".join(cfg.games) + " |", "|---" * (len(games) + 1) + "|"]
    for name in [*names, "majority_class"]:
        key = "majority_class_accuracy" if name == "majority_class" else f"{name}_action_probe_accuracy"
        probe_lines.append(f"| {name} | " + " | ".join(
            f"{probes[f'{g}/{key}']:.3f}" if f"{g}/{key}" in probes else "-" for g in games) + " |")
    if any(k.endswith("_feature_spread") for k in probes):
        probe_lines += ["", "Feature spread (mean over features of their std over the probe states, over the mean "
                        "|phi|; near 0: phi is almost one constant vector):", "",
                        "| features | " + " | ".join(cfg.games) + " |", "|---" * (len(games) + 1) + "|"]
        for name in names:
            key = f"{name}_feature_spread"
            probe_lines.append(f"| {name} | " + " | ".join(
                f"{probes[f'{g}/{key}']:.2e}" if f"{g}/{key}" in probes else "-" for g in games) + " |")
    return summary, "\n".join(lines) + "\n" + note + "\n".join(probe_lines) + "\n"


def finished_units(cfg: AtariConfig, out: Path) -> list[dict[str, Any]]:
    """The finished units of ``out/runs`` for the config's games, arms and seeds, whatever their keys."""
    found, missing = [], []
    for s in cfg.seeds:
        for g in cfg.games:
            for a in cfg.arms:
                path = unit_path(out, g, a, s)
                if path.exists():
                    found.append(json.loads(path.read_text()))
                else:
                    missing.append(path.name)
    if missing:
        raise FileNotFoundError(f"report_only: {len(missing)} units have not run yet in {out / 'runs'}: {missing[:5]}")
    return found


def run_atari(cfg: AtariConfig, out: str | Path, log: Callable[[str], None] = print, *,
              report_only: bool = False) -> dict[str, Any]:
    """Run every stage (reusing cached ones) and write the results folder; returns the summary and probes."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if report_only:  # the run's own code hashes name its checkpoints (the probes read them)
        saved = out / "config.yaml"
        if not cfg.code and saved.is_file():
            cfg.code = dict((yaml.safe_load(saved.read_text()) or {}).get("code") or {})
        return _report(cfg, out, finished_units(cfg, out), t0, log, report_only=True)
    cfg_dict = freeze_code(cfg).to_dict()
    with atomic_write(out / "config.yaml") as f:
        f.write(yaml.safe_dump(cfg_dict, sort_keys=False).encode())
    log(f"[data] {len(cfg.games)} games")
    map_jobs(make_data, [(cfg_dict, g) for g in cfg.games], cfg.workers)
    seeds = sorted({cfg.pretrain.run_seed(s, cfg.seeds) for s in cfg.seeds})
    methods = sorted({ARMS[a].method for a in cfg.arms if ARMS[a].method is not None})
    pre = [(cfg_dict, g, "icvf", s, 0) for g in cfg.games for s in seeds]  # the random init (none, probes)
    pre += [(cfg_dict, g, m, s, int(cfg.pretrain.steps)) for g in cfg.games for m in methods for s in seeds]
    log(f"[pretrain] {len(pre)} runs ({time.perf_counter() - t0:.0f} s)")
    map_jobs(pretrain_one, pre, cfg.workers)
    units = [(cfg_dict, str(out), g, a, s) for s in cfg.seeds for g in cfg.games for a in cfg.arms]
    log(f"[downstream] {len(units)} CQL QR-DQN runs ({time.perf_counter() - t0:.0f} s)")
    results = map_jobs(downstream_one, units, cfg.workers)
    return _report(cfg, out, results, t0, log)


def _report(cfg: AtariConfig, out: Path, results: list[dict[str, Any]], t0: float,
            log: Callable[[str], None], report_only: bool = False) -> dict[str, Any]:
    """metrics.csv, table.md, learning_curves.png, vzz_probe_episode.png, probes.json and summary.json."""
    rows = [r for res in results for r in res["rows"]]
    write_metrics_csv(rows, out / "metrics.csv")
    probes = action_probes(cfg, results)
    write_json(out / "probes.json", probes)
    summary, table = summarise(cfg, results, probes)
    plot_learning_curves(rows, cfg.arms, out / "learning_curves.png", metric="return", ylabel="mean return",
                         panels=[g.lower() for g in cfg.games], ylim=None)
    if any(ARMS[a].method == "icvf" for a in cfg.arms):
        plot_vzz(cfg, out / "vzz_probe_episode.png")
    with atomic_write(out / "table.md") as f:
        f.write(table.encode())
    seconds = write_summary(summary, out, results, t0, report_only=report_only)
    log(f"[report] ({seconds:.0f} s)")
    return {"summary": summary, "table": table, "probes": probes}


__all__ = ["ARMS", "ArmSpec", "AtariConfig", "register_arm", "run_atari"]
