"""The embodiment-swap experiment (the paper's XMagical setting): pre-train on other bodies' passive
frames, learn the Gripper offline from a little actionful data, and compare arms in one table.

Stages, each cached by the settings that make it and the stage's :data:`CACHE_VERSION` (see
:mod:`sb3_icvf.experiments.cache`), so a rerun recomputes only what changed and an interrupted run resumes
where it stopped:

1. **collect**: per embodiment, ``frames`` SweepToTop transitions on TestLayout, ``expert_fraction`` of
   them from an expert and the rest from a suboptimal (noisy) version of it, in one shared State layout;
2. **pretrain**: one ICVF per pre-training arm and seed on its passive frames (actions and rewards
   dropped); ``fit`` checkpoints, so a stopped pre-training continues;
3. **downstream**: per seed and arm, the offline learner ``downstream.algo`` (IQL, or CQLSAC: the paper's
   XMagical learner) or behaviour cloning on the arm's labelled Gripper data, with the representation plugged
   in by the arm's mode, evaluated every ``eval_interval`` gradient steps on ``eval_episodes`` TestLayout
   episodes whose seeds no dataset uses;
4. **report**: metrics CSV, markdown table, learning curves, V(s, z, z) along an expert episode,
   linear probes of the Gripper's returns, and ``summary.json`` (``{task}/{arm}/mean|std|n_seeds``).

Arms are registry entries (:data:`ARMS`, :func:`register_arm`), so further methods join by name.

``downstream.algo: cqlsac`` trains :class:`~sb3_icvf.algos.CQLSAC` (keywords in ``downstream.cqlsac``) in
place of IQL, with one encoder shared by critic and actor, the actor reading it detached (so only the critic's
loss, and the regulariser, move it), initialised from phi in the representation arms: ``placement: shared`` is
the only placement it has (CQLSAC has no V for ``v_only``). Under it the ``rlv`` arms train CQLSAC on the
labelled plus relabelled data; the ``bc`` arms stay IQL's actor at temperature 0 (behaviour cloning does not
depend on the RL learner), so they are the same reference under either algo and keep their keys.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_icvf.data.io import atomic_write, write_json
from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.experiments import cache as caching
from sb3_icvf.experiments.common import (
    PretrainConfig,
    final_model_path,
    map_jobs,
    plot_final_bars,
    plot_learning_curves,
    read_metrics,
    ridge_r2,
    sections_from_dict,
    summary_entries,
    train_offline_unit,
    write_metrics_csv,
    write_summary,
)
from sb3_icvf.experiments.common import choice as _choice

TASK = "gripper"
TARGET = "Gripper"
EMBODIMENTS = ("Gripper", "Shortstick", "Mediumstick", "Longstick")
MODES = ("frozen", "finetuned", "regularised")
PLACEMENTS = ("v_only", "shared")
#: what ``downstream.arm_settings`` may set per arm; ``raw_state: true`` gives the heads [s, phi(s)] (State only)
ARM_SETTING_KEYS = ("mode", "placement", "alpha", "steps", "raw_state")
LEARNERS = ("iql", "bc", "rlv")
#: the offline learners ``downstream.algo`` names, each with the placements of phi it supports (CQLSAC has no V)
ALGOS: dict[str, tuple[str, ...]] = {"iql": PLACEMENTS, "cqlsac": ("shared",)}
#: CQLSAC keywords the experiment sets itself, so ``downstream.cqlsac`` may not
CQLSAC_SET_BY_EXPERIMENT = ("policy", "env", "dataset", "passive_dataset", "representation_alpha", "policy_kwargs",
                            "seed", "device", "_init_setup_model")
#: Episode seeds of collected data: embodiment k, policy j start at DATA_SEED + 100_000 * (2 k + j).
DATA_SEED_STRIDE = 100_000


@dataclass(frozen=True)
class ArmSpec:
    """One arm: what it pre-trains on (None: nothing), which labelled data it learns from, and how."""

    passive: tuple[str, ...] | None  # embodiments whose passive frames pre-train the representation
    labelled: str  # "subsample" (the few labelled Gripper transitions), "all" (all of them), "expert"
    learner: str = "iql"  # "iql", "bc", or "rlv" (IQL on the labelled data plus the passive frames, relabelled)
    description: str = ""
    pretrain_from: str | None = None  # reuse this arm's pre-training (variants of one representation)
    method: str = "icvf"  # the pretrainer (sb3_icvf.baselines.METHODS): icvf, vip, cpc, curl, apv


_STICKS = ("Shortstick", "Mediumstick", "Longstick")

ARMS: dict[str, ArmSpec] = {
    "none": ArmSpec(None, "subsample", description="IQL from scratch on the labelled subsample"),
    "icvf_same": ArmSpec(("Gripper",), "subsample", description="ICVF on the Gripper's passive frames"),
    "icvf_cross": ArmSpec(
        ("Shortstick", "Mediumstick", "Longstick"), "subsample", description="ICVF on the sticks' frames only"
    ),
    "oracle": ArmSpec(None, "all", description="IQL on all Gripper frames with their true labels"),
    "bc_expert": ArmSpec(None, "expert", learner="bc", description="behaviour cloning on the expert's data"),
    "bc_subsample": ArmSpec(None, "subsample", learner="bc",
                            description="behaviour cloning on the labelled subsample (what IQL's actor gets)"),
    # the same representations under another name, so a config can give them other settings side by side
    "icvf_cross_frozen": ArmSpec(
        ("Shortstick", "Mediumstick", "Longstick"), "subsample", pretrain_from="icvf_cross",
        description="icvf_cross's checkpoint, meant for arm_settings such as {mode: frozen}",
    ),
    "icvf_cross_ft": ArmSpec(
        _STICKS, "subsample", pretrain_from="icvf_cross",
        description="icvf_cross's checkpoint, meant for arm_settings such as {mode: finetuned}",
    ),
    "icvf_cross_reg": ArmSpec(
        _STICKS, "subsample", pretrain_from="icvf_cross",
        description="icvf_cross's checkpoint, meant for arm_settings such as {mode: regularised, alpha: 10}",
    ),
    # [s, phi(s)] variants: the raw state beside the representation, meant for {raw_state: true, placement: shared}
    "icvf_cross_raw": ArmSpec(_STICKS, "subsample", pretrain_from="icvf_cross",
                              description="icvf_cross's checkpoint, meant for arm_settings {raw_state: true}"),
    "icvf_same_raw": ArmSpec(("Gripper",), "subsample", pretrain_from="icvf_same",
                             description="icvf_same's checkpoint, meant for arm_settings {raw_state: true}"),
    # the paper's comparison methods on the same passive frames: other bodies (_cross) or the Gripper (_same)
    **{f"{m}_cross": ArmSpec(_STICKS, "subsample", method=m, description=f"{m} on the sticks' frames")
       for m in ("vip", "cpc", "curl", "apv")},
    **{f"{m}_same": ArmSpec(("Gripper",), "subsample", method=m, description=f"{m} on the Gripper's frames")
       for m in ("vip", "cpc", "curl", "apv")},
    # RLV: no representation; an inverse model and a reward model fitted on the labelled subsample label
    # the passive frames, and IQL learns from both (the sticks' frames get Gripper actions: the paper's
    # argument for why RLV fails across embodiments)
    "rlv_cross": ArmSpec(_STICKS, "subsample", learner="rlv",
                         description="IQL on the subsample plus the sticks' frames labelled by RLV's models"),
    "rlv_same": ArmSpec(("Gripper",), "subsample", learner="rlv",
                        description="IQL on the subsample plus the Gripper's frames labelled by RLV's models"),
}


def pretrains(arm: str) -> bool:
    """Whether the arm learns a representation from its passive frames (RLV uses them as data instead)."""
    return bool(ARMS[arm].passive) and ARMS[arm].learner != "rlv"


def register_arm(name: str, spec: ArmSpec) -> None:
    """Add an arm (e.g. a comparison method) that configs can then name in ``arms``."""
    if name in ARMS:
        raise ValueError(f"arm {name!r} is already registered")
    if spec.labelled not in ("subsample", "all", "expert") or spec.learner not in LEARNERS:
        raise ValueError(f"bad arm spec {spec}")
    if spec.learner == "rlv" and not spec.passive:
        raise ValueError(f"arm {name!r}: RLV needs passive frames to relabel (passive=None)")
    ARMS[name] = spec


@dataclass
class DataConfig:
    """Per embodiment: ``frames`` transitions, ``expert_fraction`` from the expert, the rest suboptimal."""

    obs: str = "State"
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
        from envs.sweep.ids import OBS_TYPES, STATE_LAYOUTS, VARIANTS

        _choice(self.obs, OBS_TYPES, "obs")
        _choice(self.variant, VARIANTS, "variant")
        _choice(self.state_layout, STATE_LAYOUTS, "state_layout")
        if not 0.0 < float(self.expert_fraction) <= 1.0:
            raise ValueError(f"expert_fraction must lie in (0, 1], got {self.expert_fraction}")
        if int(self.frames) <= 0:
            raise ValueError(f"frames must be positive, got {self.frames}")
        for body, name in self.experts.items():
            _choice(body, EMBODIMENTS, "embodiment in data.experts")
            _choice(name, ("expert", "reactive"), f"expert for {body}")


@dataclass
class DownstreamConfig:
    """The offline learner's data, settings and evaluation."""

    transitions: int = 10_000
    steps: int = 20_000
    eval_interval: int = 5_000
    eval_episodes: int = 50
    eval_seed: int = 10_000_000
    mode: str = "regularised"
    placement: str = "shared"
    alpha: float = 10.0
    net_arch: Any = field(default_factory=lambda: [256, 256])  # a list, or a dict with keys pi, qf, vf
    iql: dict = field(default_factory=dict)  # IQL keyword arguments (expectile, temperature, ...)
    #: per-arm overrides of mode / placement / alpha / steps, e.g. {icvf_cross: {mode: frozen}}
    arm_settings: dict = field(default_factory=dict)
    #: the offline learner of the iql and rlv arms: "iql" or "cqlsac" (the bc arms are IQL's actor either way)
    algo: str = "iql"
    cqlsac: dict = field(default_factory=dict)  # CQLSAC keyword arguments (cql_alpha, ...) with algo cqlsac

    def __post_init__(self) -> None:
        _choice(self.mode, MODES, "mode")
        _choice(self.algo, list(ALGOS), "downstream.algo")
        _choice(self.placement, PLACEMENTS, "placement")
        _check_placement(self.algo, self.placement, "downstream.placement")
        for arm, over in self.arm_settings.items():
            bad = sorted(set(over) - set(ARM_SETTING_KEYS))
            if bad:
                raise ValueError(f"unknown arm_settings keys {bad} for {arm!r}; valid: {sorted(ARM_SETTING_KEYS)}")
            if not isinstance(over.get("raw_state", False), bool):
                raise ValueError(f"raw_state of {arm} must be true or false, got {over['raw_state']!r}")
            if "mode" in over:
                _choice(over["mode"], MODES, f"mode of {arm}")
            if "placement" in over:
                _choice(over["placement"], PLACEMENTS, f"placement of {arm}")
                _check_placement(self.algo, over["placement"], f"the placement of arm {arm}")
        if self.eval_interval <= 0 or self.steps <= 0:
            raise ValueError("steps and eval_interval must be positive")
        if not isinstance(self.iql, dict) or not isinstance(self.cqlsac, dict):
            raise ValueError("downstream.iql and downstream.cqlsac must be mappings of keyword arguments")
        if self.algo == "cqlsac" or self.cqlsac:  # (with algo iql the section is unused, and out of the keys)
            _check_cqlsac(self)


def _check_placement(algo: str, placement: str, what: str) -> None:
    """A ValueError when ``algo`` has no such placement of phi, naming the ones it has."""
    if placement not in ALGOS[algo]:
        raise ValueError(f"{what} is {placement!r}, which downstream.algo {algo!r} does not support (CQLSAC has no "
                         f"V to hold phi alone); valid placements for {algo}: {', '.join(ALGOS[algo])}")


def _check_cqlsac(cfg: DownstreamConfig) -> None:
    """Errors at config load, not mid-run: CQLSAC keywords it does not take, those the experiment sets, bad
    values (a CQLSAC built on a stand-in env, the global RNG untouched) and a net_arch dict without pi or qf."""
    import inspect

    from sb3_icvf.algos import CQLSAC

    taken = sorted(set(cfg.cqlsac) & set(CQLSAC_SET_BY_EXPERIMENT))
    if taken:
        raise ValueError(f"downstream.cqlsac sets {taken}, which the experiment sets itself")
    valid = [n for n in inspect.signature(CQLSAC.__init__).parameters if n not in ("self", *CQLSAC_SET_BY_EXPERIMENT)]
    unknown = sorted(set(cfg.cqlsac) - set(valid))
    if unknown:
        raise ValueError(f"unknown downstream.cqlsac keys {unknown}: CQLSAC does not take them; valid: {valid}")
    if cfg.algo == "cqlsac" and isinstance(cfg.net_arch, dict) and not {"pi", "qf"} <= set(cfg.net_arch):
        raise ValueError(f"downstream.net_arch for cqlsac needs keys pi and qf (actor, critics), got {sorted(cfg.net_arch)}")
    _stand_in_cqlsac(cfg.cqlsac)


def _stand_in_cqlsac(kwargs: dict[str, Any]) -> None:
    """Build a tiny CQLSAC with ``kwargs`` on a stand-in Box env (never stepped): its own checks of their values
    then fail here, as a ValueError naming the section, with torch's global RNG as it was."""
    import gymnasium as gym
    import torch as th

    from sb3_icvf.algos import CQLSAC

    class _BoxEnv(gym.Env):
        observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    with th.random.fork_rng(devices=[]):
        try:
            CQLSAC("MlpPolicy", _BoxEnv(), policy_kwargs={"net_arch": [2]}, device="cpu", **kwargs)
        except (TypeError, ValueError, AssertionError) as err:
            raise ValueError(f"downstream.cqlsac {kwargs}: {err}") from None


@dataclass
class SwapConfig:
    """The whole experiment; read from YAML with :meth:`from_yaml` (unknown keys are errors)."""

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
            _choice(arm, list(ARMS), "arm")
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
        if self.data.obs == "Pixels":
            self._check_frame_size()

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
        if scratch:
            encoders[f"the downstream Nature CNN of arms {scratch}"] = lambda: NatureCNN(space)
        for what, build in encoders.items():
            with th.random.fork_rng(devices=[]):
                try:
                    build()
                except (RuntimeError, ValueError) as err:
                    raise ValueError(f"data.render_size {size}: {what} does not fit {size}x{size} frames ({err}); "
                                     "use larger frames or another encoder") from None

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SwapConfig:
        """Build from nested dicts, naming unknown keys at every level."""
        return sections_from_dict(cls, values, {"data": DataConfig, "pretrain": PretrainConfig,
                                                "downstream": DownstreamConfig})

    @classmethod
    def from_yaml(cls, path: str | Path) -> SwapConfig:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"experiment config {path} does not exist")
        return cls.from_dict(yaml.safe_load(path.read_text()) or {})

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# ----------------------------------------------------------------------------------- caching
#: Each stage's cache version: bump one on purpose when a change alters what that stage computes (its
#: cached results are then recomputed); settings are in the keys already.
CACHE_VERSION: dict[str, int] = {"data": 1, "pretrain": 1, "downstream": 1}


def episode_steps(embodiment: str) -> int:
    from envs.sweep.embodiments import EMBODIMENTS as BODIES

    return int(BODIES[embodiment].EPISODE_STEPS)


def collect_specs(cfg: DataConfig, embodiment: str) -> list[dict[str, Any]]:
    """The two collection configs (expert, suboptimal) of one embodiment, as SweepCollectConfig kwargs."""
    k = EMBODIMENTS.index(embodiment)
    episodes = max(1, math.ceil(cfg.frames / episode_steps(embodiment)))
    n_expert = max(1, round(cfg.expert_fraction * episodes))
    expert = cfg.experts.get(embodiment, "expert")
    noisy = "reactive_noisy" if expert == "reactive" else "noisy"
    common = dict(
        embodiment=embodiment, obs=cfg.obs, variant=cfg.variant, view="Allo",
        render_size=cfg.render_size, state_layout=cfg.state_layout,
        noise_std=cfg.noise_std, pause_prob=cfg.pause_prob,
    )
    specs = [dict(common, policy=expert, episodes=n_expert, seed=cfg.seed + DATA_SEED_STRIDE * 2 * k)]
    if episodes - n_expert > 0:
        specs.append(dict(common, policy=noisy, episodes=episodes - n_expert, seed=cfg.seed + DATA_SEED_STRIDE * (2 * k + 1)))
    return specs


def data_path(cache: Path, spec: dict[str, Any]) -> Path:
    key = caching.cache_key("data", CACHE_VERSION["data"], spec)
    return cache / "data" / f"{spec['embodiment'].lower()}-{spec['policy']}-{key}.npz"


def collect_one(cache: Path, spec: dict[str, Any]) -> Path:
    """Collect (or reuse) one dataset; written atomically, so a partial file never counts as cached."""
    from sb3_icvf.collect import SweepCollectConfig, collect_sweep_episodes, episodes_to_offline

    path = data_path(cache, spec)
    if caching.reuse_file(path):
        return path
    cfg = SweepCollectConfig(**spec)
    episodes, meta, env = collect_sweep_episodes(cfg)
    data = episodes_to_offline(episodes, env.action_space, meta)
    env.close()
    data.save_npz(path)
    caching.record_provenance(path)
    return path


def load_embodiment(cache: Path, cfg: DataConfig, embodiment: str) -> tuple[OfflineDataset, OfflineDataset]:
    """(expert data, expert + suboptimal data) of one embodiment, from the cache."""
    specs = collect_specs(cfg, embodiment)
    parts = [OfflineDataset.from_npz(data_path(cache, s)) for s in specs]
    mixed = parts[0] if len(parts) == 1 else OfflineDataset.concatenate(parts, names=[s["policy"] for s in specs])
    return parts[0], mixed


def check_layout(data: OfflineDataset, env: Any, what: str) -> None:
    """A clear error when a dataset's observations do not fit the env (e.g. another state layout)."""
    try:
        data.check_spaces(env)
    except ValueError as err:
        raise ValueError(f"{what} do not fit the env (another obs type or state layout?): {err}") from None


# ----------------------------------------------------------------------------------- pretraining
def pretrain_key(cfg: SwapConfig, arm: str, seed: int) -> str:
    spec = ARMS[arm]
    specs = [s for body in spec.passive or () for s in collect_specs(cfg.data, body)]
    return caching.cache_key("pretrain", CACHE_VERSION["pretrain"], {
        "data": [data_path(Path("."), s).name for s in specs],
        # per_seed and seed only pick which runs exist (a run's own seed is below); only this method's settings
        "preset": cfg.pretrain.preset, "steps": cfg.pretrain.steps, "method": spec.method,
        "config": cfg.pretrain.method_settings(spec.method), "seed": seed,
    })


def pretrain_path(cfg: SwapConfig, arm: str, seed: int) -> Path:
    seed = cfg.pretrain.run_seed(seed, cfg.seeds)
    name = ARMS[arm].pretrain_from or arm
    return Path(cfg.cache_dir) / "icvf" / f"{name}-s{seed}-{pretrain_key(cfg, arm, seed)}.pt"


def pretrain_one(cfg_dict: dict[str, Any], arm: str, seed: int) -> str:
    """Pre-train (or resume, or reuse) one arm's ICVF; returns the checkpoint path."""
    import torch as th

    from sb3_icvf.baselines import make_pretrainer

    th.set_num_threads(1)
    cfg = SwapConfig.from_dict(cfg_dict)
    seed = cfg.pretrain.run_seed(seed, cfg.seeds)
    path = pretrain_path(cfg, arm, seed)
    done = path.with_suffix(".done")
    if done.exists():
        caching.note_reuse(path, json.loads(done.read_text()).get("provenance"))
        return str(path)
    passive = passive_frames(cfg, ARMS[arm].passive or ())
    method = ARMS[arm].method
    model = make_pretrainer(method, passive, cfg.pretrain.method_settings(method), preset=cfg.pretrain.preset,
                            seed=seed, device="cpu")
    interval = max(1, cfg.pretrain.steps // 10)
    model.fit(cfg.pretrain.steps, checkpoint_path=path, checkpoint_interval=interval, log_interval=0)
    write_json(done, {"steps": cfg.pretrain.steps, "provenance": caching.provenance()})
    return str(path)


# ----------------------------------------------------------------------------------- downstream
def arm_setting(cfg: DownstreamConfig, arm: str) -> dict[str, Any]:
    """The arm's settings over the section's defaults (a comparison method's alpha: the paper's XMagical one)."""
    from sb3_icvf.baselines import PAPER_ALPHA

    over = cfg.arm_settings.get(arm, {})
    method = ARMS[arm].method
    alpha = cfg.alpha if method == "icvf" else PAPER_ALPHA[method]["xmagical"]
    return {
        "mode": over.get("mode", cfg.mode),
        "placement": over.get("placement", cfg.placement),
        "alpha": float(over.get("alpha", alpha)),
        "steps": int(over.get("steps", cfg.steps)),
        # only when set, so the keys of units from before this setting existed stay as they were
        **({"raw_state": True} if over.get("raw_state") else {}),
    }


def make_env(cfg: DataConfig) -> Any:
    """The Gripper's evaluation env, in the data's observation type, variant and layout."""
    from sb3_icvf.collect import SweepCollectConfig, make_sweep_env

    collect = SweepCollectConfig(embodiment=TARGET, obs=cfg.obs, variant=cfg.variant,
                                 render_size=cfg.render_size, state_layout=cfg.state_layout)
    return make_sweep_env(collect.validated())


def evaluate(model: Any, cfg: SwapConfig) -> tuple[float, float]:
    """Mean and std of the final eval_score over the evaluation episodes (all stepped in lockstep)."""
    n = cfg.downstream.eval_episodes
    envs_ = [make_env(cfg.data) for _ in range(n)]
    obs = np.stack([e.reset(seed=cfg.downstream.eval_seed + i)[0] for i, e in enumerate(envs_)])
    scores = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    while alive.any():
        actions, _ = model.predict(obs, deterministic=True)
        for i, e in enumerate(envs_):
            if not alive[i]:
                continue
            o, _, term, trunc, info = e.step(actions[i])
            obs[i] = o
            scores[i] = info["eval_score"]
            alive[i] = not (term or trunc)
    for e in envs_:
        e.close()
    return float(scores.mean()), float(scores.std())


def labelled_data(cfg: SwapConfig, arm: str, seed: int, mixed: OfflineDataset | None = None) -> OfflineDataset:
    """The arm's labelled Gripper data; ``mixed`` (the Gripper's expert + suboptimal data, already loaded)
    saves reading it again."""
    kind = ARMS[arm].labelled
    if kind == "expert" or mixed is None:
        expert, mixed = load_embodiment(Path(cfg.cache_dir), cfg.data, TARGET)
        if kind == "expert":
            return expert
    if kind == "all":
        return mixed
    return mixed.subsample(cfg.downstream.transitions, by="transition", seed=seed)


def unit_path(out: Path, arm: str, seed: int) -> Path:
    return out / "runs" / f"{arm}-s{seed}.json"


def unit_algo(cfg: DownstreamConfig, arm: str) -> str:
    """The algorithm that trains ``arm``'s unit: ``downstream.algo``, except behaviour cloning (IQL's actor)."""
    return "iql" if ARMS[arm].learner == "bc" else cfg.algo


def unit_key(cfg: SwapConfig, arm: str, seed: int) -> str:
    """The unit's cache key: its settings (only its own algorithm's keywords), data, checkpoint, arm and seed."""
    ckpt = pretrain_path(cfg, arm, seed).name if pretrains(arm) else None
    downstream = caching.meaningful(cfg.downstream, arm_settings=arm_setting(cfg.downstream, arm))
    # an IQL unit (a bc arm's too) reads neither algo nor cqlsac, a CQLSAC unit not iql: a key holds what is read,
    # so IQL keys stay as before algo existed, and a bc arm's is the same under either algo
    for unread in (("algo", "cqlsac") if unit_algo(cfg.downstream, arm) == "iql" else ("iql",)):
        downstream.pop(unread, None)
    if unit_algo(cfg.downstream, arm) == "cqlsac" and isinstance(downstream.get("net_arch"), dict):
        downstream["net_arch"] = {k: v for k, v in downstream["net_arch"].items() if k != "vf"}  # SAC has no V
    return caching.cache_key("downstream", CACHE_VERSION["downstream"], {
        "downstream": downstream,
        "data": caching.meaningful(cfg.data), "ckpt": ckpt, "arm": caching.meaningful(ARMS[arm]), "seed": seed,
    })


def unit_partial(cfg: SwapConfig, arm: str, seed: int) -> Path:
    """Where the unit's model is saved while it trains (its finished one: ``final_model_path`` of this)."""
    return Path(cfg.cache_dir) / unit_algo(cfg.downstream, arm) / f"{arm}-s{seed}-{unit_key(cfg, arm, seed)}.zip"


def passive_frames(cfg: SwapConfig, bodies: Sequence[str]) -> Any:
    """The passive frames of ``bodies`` (actions and rewards dropped), one dataset with source names."""
    from sb3_icvf.data.passive import PassiveDataset

    passives = [load_embodiment(Path(cfg.cache_dir), cfg.data, b)[1].passive() for b in bodies]
    return passives[0] if len(passives) == 1 else PassiveDataset.concatenate(passives, names=list(bodies))


def unit_learner(cfg: SwapConfig, arm: str, seed: int) -> tuple[type, str, dict[str, Any], dict[str, Any]]:
    """The unit's algorithm class, policy name, constructor keywords (policy_kwargs and the algorithm's own) and
    regulariser keywords (``passive_dataset``, ``representation_alpha``; empty unless mode is regularised)."""
    from sb3_icvf.algos import CQLSAC, IQL
    from sb3_icvf.extractor import pretrained_policy_kwargs

    spec, dcfg = ARMS[arm], cfg.downstream
    algo = unit_algo(dcfg, arm)
    setting = arm_setting(dcfg, arm)
    net_arch = dict(dcfg.net_arch) if isinstance(dcfg.net_arch, dict) else list(dcfg.net_arch)
    if algo == "cqlsac" and isinstance(net_arch, dict):  # SAC's heads: the actor's and the critics' (no V)
        net_arch = {"pi": net_arch["pi"], "qf": net_arch["qf"]}
    policy_kwargs: dict[str, Any] = {"net_arch": net_arch}
    if algo == "cqlsac":  # the paper's XMagical learner: one encoder, trained by the critic, read detached by the actor
        policy_kwargs["share_features_extractor"] = True
    extra: dict[str, Any] = {}
    kwargs = dict(dcfg.iql) if algo == "iql" else dict(dcfg.cqlsac)
    if spec.learner == "bc":
        kwargs["temperature"] = 0.0  # exp(0 * A) = 1: the actor's loss is plain behaviour cloning
    if pretrains(arm):
        ckpt = pretrain_path(cfg, arm, seed)
        # raw_state: [s, phi(s)] (State only, checked when the config loads)
        policy_kwargs = pretrained_policy_kwargs(ckpt, freeze=setting["mode"] == "frozen",
                                                 include_state=bool(setting.get("raw_state")),
                                                 **{**policy_kwargs,
                                                    "share_features_extractor": setting["placement"] == "shared"})
        if setting["mode"] == "regularised":
            extra = {"passive_dataset": passive_frames(cfg, spec.passive), "representation_alpha": setting["alpha"]}
    policy = "CnnPolicy" if cfg.data.obs == "Pixels" else "MlpPolicy"
    return (IQL if algo == "iql" else CQLSAC), policy, {"policy_kwargs": policy_kwargs, **kwargs}, extra


def build_unit(cfg: SwapConfig, arm: str, seed: int, env: Any, data: OfflineDataset) -> Any:
    """A fresh model of the unit (the learner of :func:`unit_learner`) on ``data``, on the CPU."""
    algo_cls, policy, kwargs, extra = unit_learner(cfg, arm, seed)
    return algo_cls(policy, env, dataset=data, seed=seed, device="cpu", **kwargs, **extra)


def downstream_one(cfg_dict: dict[str, Any], out: str, arm: str, seed: int) -> dict[str, Any]:
    """Train and evaluate one (arm, seed); reuses a finished unit of the same key."""
    import torch as th

    th.set_num_threads(1)
    cfg = SwapConfig.from_dict(cfg_dict)
    path = unit_path(Path(out), arm, seed)
    key = unit_key(cfg, arm, seed)
    if path.exists():
        done = json.loads(path.read_text())
        if done.get("key") == key:
            caching.note_reuse(path, done.get("provenance"))
            return done
        print(caching.stale_unit_line(path, done, key))
    spec, dcfg = ARMS[arm], cfg.downstream
    env = make_env(cfg.data)
    data = labelled_data(cfg, arm, seed)
    check_layout(data, env, f"labelled data of arm {arm!r}")
    labelled = len(data)
    if spec.learner == "rlv":  # models fitted on the labelled subsample label the passive frames
        from sb3_icvf.rlv import rlv_dataset

        fit = {"seed": seed, "device": "cpu"}
        data = rlv_dataset(data, passive_frames(cfg, spec.passive), reward="model", inverse_kwargs=fit,
                           reward_kwargs=fit, names=("labelled", "relabelled"))
    setting = arm_setting(dcfg, arm)
    algo_cls, policy, kwargs, extra = unit_learner(cfg, arm, seed)

    def build() -> Any:
        return algo_cls(policy, env, dataset=data, seed=seed, device="cpu", **kwargs, **extra)

    def resume(partial: Path) -> Any:
        model = algo_cls.load(partial, env=env, device="cpu")
        model.set_dataset(data)
        if extra:
            model.set_passive_dataset(extra["passive_dataset"], extra["representation_alpha"])
        return model

    def score(model: Any) -> dict[str, float]:
        mean, std = evaluate(model, cfg)
        return {"eval_score": mean, "eval_score_std": std}

    # the model is saved (atomically) at every evaluation; a stopped unit resumes from the last one
    rows = train_offline_unit(
        key=key, partial=unit_partial(cfg, arm, seed), steps=setting["steps"],
        eval_interval=dcfg.eval_interval, build=build, resume=resume, evaluate=score,
        row={"seed": seed, "arm": arm},
    )
    env.close()
    result = {"key": key, "arm": arm, "seed": seed, "setting": setting, "labelled": labelled,
              "relabelled": len(data) - labelled, "algo": unit_algo(dcfg, arm),
              "final": rows[-1]["eval_score"], "rows": rows, "provenance": caching.provenance()}
    write_json(path, result)
    return result


# ----------------------------------------------------------------------------------- report
def discounted_returns(data: OfflineDataset, gamma: float) -> np.ndarray:
    """Monte-Carlo discounted return from each transition to its episode's end."""
    rewards, ends = data.rewards, data.terminations | data.truncations
    out = np.zeros(len(rewards))
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + gamma * acc * (0.0 if ends[t] else 1.0)
        out[t] = acc
    return out


def _probe_rows(cfg: SwapConfig) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
    """The probes' Gripper rows: about ``probe_episodes`` whole episodes, evenly spaced, every fifth held out.
    Returns the data set, the kept rows, their held-out mask and their observations."""
    _, mixed = load_embodiment(Path(cfg.cache_dir), cfg.data, TARGET)
    ep = np.cumsum(np.r_[0, (mixed.terminations | mixed.truncations)[:-1]])
    every = max(1, (int(ep[-1]) + 1) // max(1, cfg.probe_episodes))  # about probe_episodes episodes, evenly
    keep = np.flatnonzero(ep % every == 0)
    test = (ep[keep] // every) % 5 == 0  # every fifth kept episode is held out
    return mixed, keep, test, mixed.get(keep)["observations"]


def _random_init_features(ckpts: dict[str, str], space: Any, raw: np.ndarray) -> np.ndarray:
    """phi(s) of an untrained network shaped like the first checkpoint's (icvf_cross's when there is one)."""
    from sb3_icvf.baselines import load_pretrainer

    ref = load_pretrainer(ckpts.get("icvf_cross", next(iter(ckpts.values()))), device="cpu")
    rand = type(ref)(None, ref.config, observation_space=space, seed=12345, device="cpu")
    return rand.representation(raw)


def run_probes(cfg: SwapConfig, ckpts: dict[str, str]) -> dict[str, float]:
    """Held-out R^2 of ridge probes of the Gripper data's returns and debris heights from phi(s)."""

    from sb3_icvf.baselines import load_pretrainer

    mixed, keep, test, raw = _probe_rows(cfg)
    targets = {"return": discounted_returns(mixed, 0.99)[keep]}
    if cfg.data.obs == "State":  # the shared layout's slots (see SweepToTopEnv): what a policy must read
        obs = raw.astype(np.float64)  # (frames are never copied to float: only State rows are)
        targets["debris_to_goal"] = obs[:, 13:16].sum(1)
        targets["robot_xy"] = obs[:, 0:2]
        targets["heading"] = obs[:, 8:10]
        targets["debris_xy"] = obs[:, 2:8]
    feats: dict[str, np.ndarray] = {}
    if cfg.data.obs == "State":
        feats["raw_state"] = obs
    if ckpts:
        feats["random_init"] = _random_init_features(ckpts, mixed.observation_space, raw)
    for arm, path in ckpts.items():
        feats[arm] = load_pretrainer(path, device="cpu").representation(raw)
    out: dict[str, float] = {}
    for fname, x in feats.items():  # R^2 per target column, averaged over columns
        for tname, r2 in ridge_r2(x, targets, test, lam=1.0).items():
            out[f"{fname}_{tname}_r2"] = r2
    return out


def value_head_probe(cfg: SwapConfig, ckpts: dict[str, str], *, steps: int | None = None,
                     end_to_end: bool = False) -> dict[str, float]:
    """Can V's head read the value from a frozen phi in IQL's budget? An MLP shaped like V's head (its
    ``net_arch`` ``vf``), trained with IQL's learning rate for IQL's step count on the Gripper data's discounted
    returns, from each representation at its own scale and standardised; with phi's scale (mean |phi|) and
    per-feature spread (mean std over states). A ridge probe standardises, so it cannot see a phi whose
    small scale slows the head that IQL trains on it. ``end_to_end`` (Pixels) adds ``cnn_end_to_end``: a Nature
    CNN trained with the head, as the from-scratch arm's V is, and ``{arm}_finetuned``: each phi trained with it."""
    from sb3_icvf.baselines import load_pretrainer
    from sb3_icvf.probes import mlp_probe_r2

    if end_to_end and cfg.data.obs != "Pixels":
        raise ValueError(f"end_to_end trains a CNN on frames: it needs data.obs Pixels, got {cfg.data.obs!r}")
    mixed, keep, test, raw = _probe_rows(cfg)
    returns = discounted_returns(mixed, 0.99)[keep]
    feats: dict[str, np.ndarray] = {}
    if cfg.data.obs == "State":
        feats["raw_state"] = raw.astype(np.float32)
    if ckpts:
        feats["random_init"] = _random_init_features(ckpts, mixed.observation_space, raw)
    for arm, path in ckpts.items():
        feats[arm] = load_pretrainer(path, device="cpu").representation(raw)
    arch = cfg.downstream.net_arch
    hidden = tuple(int(h) for h in (arch["vf"] if isinstance(arch, dict) else arch))
    lr = float(cfg.downstream.iql.get("learning_rate", 3e-4))
    n = int(steps if steps is not None else cfg.downstream.steps)
    out: dict[str, float] = {}
    for name, x in feats.items():
        x = np.asarray(x, dtype=np.float32)
        out[f"{name}_abs_mean"] = float(np.abs(x).mean())
        out[f"{name}_feature_std"] = float(x.std(0).mean())
        for std in (False, True):
            key = f"{name}_mlp_return_r2" + ("_standardised" if std else "")
            out[key] = mlp_probe_r2(x, returns, test, hidden=hidden, steps=n, lr=lr, standardize=std)
    if end_to_end:
        import torch as th
        from stable_baselines3.common.torch_layers import NatureCNN

        th.manual_seed(0)
        cnn = NatureCNN(mixed.observation_space, features_dim=512)
        out["cnn_end_to_end_mlp_return_r2"] = mlp_probe_r2(raw, returns, test, hidden=hidden, steps=n, lr=lr,
                                                           encoder=cnn)
        from sb3_icvf.extractor import PretrainedFeaturesExtractor

        for arm, path in ckpts.items():  # the same, from the pre-trained CNN and phi: finetuned with the head
            ext = PretrainedFeaturesExtractor(mixed.observation_space, path, freeze=False)
            out[f"{arm}_finetuned_mlp_return_r2"] = mlp_probe_r2(raw, returns, test, hidden=hidden, steps=n, lr=lr,
                                                                 encoder=ext)
    out["steps"], out["rows"] = float(n), float(len(keep))
    return out


def _finished_iql(cfg: SwapConfig, arm: str, seed: int) -> Any:
    """A finished IQL unit's kept model (``*.final.zip`` in the cache), loaded for inspection."""
    from sb3_icvf.algos import IQL

    if arm not in ARMS or ARMS[arm].learner == "bc":
        raise ValueError(f"trained_unit_probe reads an IQL unit; {arm!r} is not one (arms: {sorted(ARMS)})")
    if unit_algo(cfg.downstream, arm) != "iql":
        raise ValueError(f"trained_unit_probe reads an IQL unit's V and advantage weights; {arm!r} is a "
                         f"{unit_algo(cfg.downstream, arm)} unit here (downstream.algo), which has neither")
    final = final_model_path(unit_partial(cfg, arm, seed))
    if not final.is_file():
        raise FileNotFoundError(f"no finished model of {arm!r} seed {seed} for this config at {final}; "
                                "run the experiment first")
    env = make_env(cfg.data)
    model = IQL.load(final, env=env, device="cpu")
    env.close()
    model.policy.set_training_mode(False)
    return model


def _batched(policy: Any, fn: Callable[..., Any], obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
    """``fn`` of a policy's heads over ``obs`` (and ``actions``) in chunks of 512, without gradients."""
    import torch as th

    out = []
    with th.no_grad():
        for i in range(0, len(obs), 512):
            args = [policy.obs_to_tensor(obs[i : i + 512])[0]]
            if actions is not None:
                args.append(th.as_tensor(actions[i : i + 512]))
            out.append(fn(*args).numpy())
    return np.concatenate(out)


def trained_unit_probe(cfg: SwapConfig, arm: str, seed: int, *, rows: int = 4096,
                       against: str | None = None) -> dict[str, float]:
    """What a finished IQL unit learned: how its V(s) tracks the Gripper data's held-out discounted returns
    (``v_return_r2``: squared correlation, since V is an expectile of Q, not the mean return), and the advantage
    weights its actor trained with on ``rows`` of its own labelled data (`probes.advantage_weight_stats`). With
    ``against`` (another arm), ``actor_gap``: the mean |action difference| of the two arms' actors (same seed)
    on the held-out frames, left out where that arm has no kept model. It reads the units' kept models: the
    experiment must have run them. A CQLSAC unit (``downstream.algo: cqlsac``) has no V: it is refused (ValueError)."""
    from sb3_icvf.probes import advantage_weight_stats

    model = _finished_iql(cfg, arm, seed)
    policy = model.policy
    mixed, keep, test, raw = _probe_rows(cfg)
    returns = discounted_returns(mixed, model.gamma)[keep][test]
    v = _batched(policy, policy.value, raw[test])
    data = labelled_data(cfg, arm, seed, mixed=mixed)
    idx = np.sort(np.random.default_rng(seed).choice(len(data), size=min(rows, len(data)), replace=False))
    batch = data.get(idx)
    obs, act = batch["observations"], batch["actions"].astype(np.float32)
    q = _batched(policy, lambda o, a: policy.q_values(policy.q_features(o), a, target=True).min(0).values, obs, act)
    adv = q - _batched(policy, policy.value, obs)
    frames = data.passive()  # load_embodiment puts the expert's data first: does the weighting prefer it?
    expert = None
    if frames.sources is not None and len(frames.source_names or ()) > 1:
        expert = frames.sources[data.transition_rows[idx]] == 0
    r = float(np.corrcoef(v, returns)[0, 1]) if v.std() > 0 else 0.0
    stats = advantage_weight_stats(adv, model.temperature, model.max_weight, marked=expert)
    if expert is not None:
        stats["expert_share"] = stats.pop("marked_share")
        stats["expert_weight_share"] = stats.pop("marked_weight_share")
    if against is not None and against != arm:
        try:
            other = _finished_iql(cfg, against, seed).policy
        except FileNotFoundError:  # the reference unit has no kept model: the rest still says something
            other = None
        if other is not None:
            gap = _batched(policy, policy.actor_mean, raw[test]) - _batched(other, other.actor_mean, raw[test])
            stats["actor_gap"] = float(np.abs(gap).mean())
    return {"v_return_r2": r * r, "v_mean": float(v.mean()), "return_mean": float(returns.mean()), **stats}


def plot_vzz(cfg: SwapConfig, ckpts: dict[str, str], path: Path) -> None:
    """V(s_t, z, z) along one expert Gripper episode for a few intentions z, one panel per ICVF arm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from envs.sweep.experts import ReactiveExpert, SweepExpert
    from sb3_icvf.icvf import ICVF

    env = make_env(cfg.data)
    obs, _ = env.reset(seed=cfg.downstream.eval_seed - 1)
    expert = ReactiveExpert(env) if cfg.data.experts.get(TARGET) == "reactive" else SweepExpert(env)
    frames, scores, done = [obs], [0.0], False
    while not done:
        obs, _, term, trunc, info = env.step(expert(obs))
        frames.append(obs)
        scores.append(info["eval_score"])
        done = term or trunc
    env.close()
    traj = np.stack(frames)
    if traj.ndim == 4:  # HWC frames from the env; the networks read CHW
        traj = np.ascontiguousarray(traj.transpose(0, 3, 1, 2))
    picks = sorted({len(traj) // 3, 2 * len(traj) // 3, len(traj) - 1})
    fig, axes = plt.subplots(1, len(ckpts) + 1, figsize=(4.2 * (len(ckpts) + 1), 3.2), squeeze=False)
    for ax, (arm, ckpt) in zip(axes[0], ckpts.items(), strict=False):
        model = ICVF.load(ckpt, device="cpu")
        for t in picks:
            z = np.repeat(traj[t : t + 1], len(traj), axis=0)
            ax.plot(model.value(traj, z, z), label=f"z = s_{t}")
            ax.axvline(t, color="grey", lw=0.5, ls=":")
        ax.set_title(f"{arm}: V(s_t, z, z)")
        ax.set_xlabel("t")
        ax.legend(fontsize=7)
    axes[0][-1].plot(scores, color="k")
    axes[0][-1].set_title("episode eval_score")
    axes[0][-1].set_xlabel("t")
    fig.tight_layout()
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


def plot_curves(rows: list[dict[str, Any]], arms: Sequence[str], path: Path) -> None:
    """Mean +- std over seeds of eval_score against gradient steps, one line per arm."""
    plot_learning_curves(rows, arms, path, metric="eval_score", ylabel="eval_score (TestLayout)")


def summarise(results: list[dict[str, Any]], arms: Sequence[str]) -> tuple[dict[str, float], str]:
    """``summary.json`` entries and the markdown table (mean +- std of the final eval_score per arm)."""
    summary: dict[str, float] = {}
    lines = ["| arm | final eval_score (mean +- std over seeds) | seeds | labelled transitions | gradient steps | mode |",
             "|---|---|---|---|---|---|"]
    for arm in arms:
        finals = [r["final"] for r in results if r["arm"] == arm]
        if not finals:
            continue
        summary.update(summary_entries(TASK, arm, finals))
        m, sd = summary[f"{TASK}/{arm}/mean"], summary[f"{TASK}/{arm}/std"]
        first = next(r for r in results if r["arm"] == arm)
        mode = f"{first['setting']['mode']}, {first['setting']['placement']}" if pretrains(arm) else "-"
        mode += ", [s, phi(s)]" if first["setting"].get("raw_state") else ""
        if ARMS[arm].learner == "rlv":
            mode = f"RLV: + {first.get('relabelled', 0)} relabelled passive transitions"
        if first.get("algo") == "cqlsac":  # (units from before algo existed are IQL's)
            mode = f"CQLSAC; {mode}" if mode != "-" else "CQLSAC"
        steps = first["setting"].get("steps", first["rows"][-1]["step"])
        lines.append(f"| {arm} | {m:.3f} +- {sd:.3f} | {len(finals)} | {first['labelled']} | {steps} | {mode} |")
    return summary, "\n".join(lines) + "\n"


def finished_units(cfg: SwapConfig, out: Path, log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """The finished units of ``out/runs`` for the config's arms and seeds, whatever their keys; missing ones
    are named in the log (a stopped run's report then says, per arm, how many seeds it holds)."""
    found, missing = [], []
    for s in cfg.seeds:
        for a in cfg.arms:
            path = unit_path(out, a, s)
            if path.exists():
                found.append(json.loads(path.read_text()))
            else:
                missing.append(path.stem)
    if not found:
        raise FileNotFoundError(f"report_only: no finished units in {out / 'runs'}; run the experiment first")
    if missing:
        log(f"[report] {len(missing)} units have not finished and are left out: {', '.join(missing)}")
    return found


def run_embodiment_swap(cfg: SwapConfig, out: str | Path, log: Callable[[str], None] = print, *,
                        report_only: bool = False) -> dict[str, Any]:
    """Run every stage (reusing cached ones) and write the results folder; returns the summary.

    ``report_only`` rebuilds the report from the units finished in ``out/runs`` (no training, cache keys
    not checked), e.g. for a run stopped before its last seed."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if report_only:
        return _report(cfg, out, finished_units(cfg, out, log), t0, log, report_only=True)
    cfg_dict = cfg.to_dict()
    with atomic_write(out / "config.yaml") as f:
        f.write(yaml.safe_dump(cfg_dict, sort_keys=False).encode())
    bodies = sorted({TARGET, *(b for a in cfg.arms for b in (ARMS[a].passive or ()))}, key=EMBODIMENTS.index)
    specs = [s for b in bodies for s in collect_specs(cfg.data, b)]
    log(f"[collect] {len(specs)} datasets ({', '.join(bodies)})")
    map_jobs(collect_one, [(Path(cfg.cache_dir), s) for s in specs], cfg.workers)
    pre = [(a, s) for a in cfg.arms if pretrains(a) for s in cfg.pretrain.run_seeds(cfg.seeds)]
    pre = list({pretrain_path(cfg, a, s): (a, s) for a, s in pre}.values())  # variants share a pre-training
    log(f"[pretrain] {len(pre)} pre-training runs of {cfg.pretrain.steps} steps ({time.perf_counter() - t0:.0f} s)")
    map_jobs(pretrain_one, [(cfg_dict, a, s) for a, s in pre], cfg.workers)
    units = [(cfg_dict, str(out), a, s) for s in cfg.seeds for a in cfg.arms]
    log(f"[downstream] {len(units)} runs of {cfg.downstream.steps} steps ({time.perf_counter() - t0:.0f} s)")
    results = map_jobs(downstream_one, units, cfg.workers)
    return _report(cfg, out, results, t0, log)


def _report(cfg: SwapConfig, out: Path, results: list[dict[str, Any]], t0: float, log: Callable[[str], None],
            *, report_only: bool = False) -> dict[str, Any]:
    """metrics.csv, table.md, learning curves, V(s, z, z) along an expert episode, probes, summary.json."""
    rows = [r for res in results for r in res["rows"]]
    write_metrics_csv(rows, out / "metrics.csv")
    summary, table = summarise(results, cfg.arms)
    ckpts = {a: str(pretrain_path(cfg, a, cfg.seeds[0])) for a in cfg.arms if pretrains(a) and not ARMS[a].pretrain_from}
    ckpts = {a: c for a, c in ckpts.items() if Path(c).exists()}
    log(f"[report] ({time.perf_counter() - t0:.0f} s)")
    plot_curves(rows, cfg.arms, out / "learning_curves.png")
    finals = {a: [r["final"] for r in results if r["arm"] == a] for a in cfg.arms}
    seeds = sorted({r["seed"] for r in results})
    plot_final_bars(finals, out / "final_scores.png", ylabel="final eval_score (TestLayout)",
                    title=f"{cfg.name}: mean final eval_score, seeds {seeds} (dots: one per seed)")
    probes: dict[str, float] = {}
    if ckpts:
        icvf_ckpts = {a: c for a, c in ckpts.items() if ARMS[a].method == "icvf"}  # the ones with a V(s, z, z)
        if icvf_ckpts:
            plot_vzz(cfg, icvf_ckpts, out / "vzz_expert_episode.png")
        probes = run_probes(cfg, ckpts)
        write_json(out / "probes.json", probes)
        names = [t for t in ("return", "debris_to_goal", "robot_xy", "heading", "debris_xy")
                 if any(k.endswith(f"_{t}_r2") for k in probes)]
        table += "\nLinear probes (held-out R^2, ridge on standardised features; Gripper data; seed-"
        table += f"{cfg.pretrain.run_seed(cfg.seeds[0], cfg.seeds)} representations):\n\n| features | " + " | ".join(f"{t} R^2" for t in names) + " |\n"
        table += "|---" * (len(names) + 1) + "|\n"
        for fname in dict.fromkeys(k[: -len("_return_r2")] for k in probes if k.endswith("_return_r2")):
            vals = [probes.get(f"{fname}_{t}_r2", float("nan")) for t in names]
            table += f"| {fname} | " + " | ".join(f"{v:.3f}" for v in vals) + " |\n"
    with atomic_write(out / "table.md") as f:
        f.write(table.encode())
    write_summary(summary, out, results, t0, report_only=report_only)
    return {"summary": summary, "table": table, "probes": probes}


__all__ = ["ARMS", "ArmSpec", "SwapConfig", "finished_units", "pretrains", "read_metrics", "register_arm",
           "run_embodiment_swap", "value_head_probe"]
