"""The embodiment swap's stages, each cached by the settings that make it and the stage's
:data:`CACHE_VERSION`: **collect** (per body, expert and suboptimal SweepToTop episodes), **pretrain** (one
representation per pre-training arm and seed on its passive frames) and **downstream** (per arm and seed, the
offline learner on the arm's labelled Gripper data, evaluated every ``eval_interval`` steps)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.experiments.embodiment_swap.arms import (
    ARMS,
    DATA_SEED_STRIDE,
    EMBODIMENTS,
    TARGET,
    arm_setting,
    pretrains,
    unit_algo,
)
from sb3_icvf.experiments.embodiment_swap.config import DataConfig, SwapConfig
from sb3_icvf.experiments.framework import cache as caching
from sb3_icvf.experiments.framework.units import (
    pretrain_unit,
    run_unit,
    train_learner_unit,
    worker_threads,
)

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
        embodiment=embodiment, obs=cfg.obs, variant=cfg.variant, view=cfg.view,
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
    from sb3_icvf.baselines import make_pretrainer

    worker_threads()
    cfg = SwapConfig.from_dict(cfg_dict)
    seed = cfg.pretrain.run_seed(seed, cfg.seeds)
    method = ARMS[arm].method
    return pretrain_unit(pretrain_path(cfg, arm, seed), cfg.pretrain.steps, lambda: make_pretrainer(
        method, passive_frames(cfg, ARMS[arm].passive or ()), cfg.pretrain.method_settings(method),
        preset=cfg.pretrain.preset, seed=seed, device="cpu"))


# ----------------------------------------------------------------------------------- downstream
def make_env(cfg: DataConfig) -> Any:
    """The Gripper's evaluation env, in the data's observation type, variant and layout."""
    from sb3_icvf.collect import SweepCollectConfig, make_sweep_env

    collect = SweepCollectConfig(embodiment=TARGET, obs=cfg.obs, variant=cfg.variant, view=cfg.view,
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


def shares_untrained_encoder(cfg: SwapConfig, arm: str) -> bool:
    """Whether an IQL arm without phi gets one encoder for V, Q and the actor: placement ``shared`` lays out
    every arm's learner alike, so ``none`` and ``oracle`` differ from the phi arms only in the encoder's start.
    Behaviour cloning keeps its own encoder (its actor is the only loss, so a detached encoder would not learn)."""
    return (unit_algo(cfg.downstream, arm) == "iql" and not pretrains(arm) and ARMS[arm].learner != "bc"
            and arm_setting(cfg.downstream, arm)["placement"] == "shared")


def unit_key(cfg: SwapConfig, arm: str, seed: int) -> str:
    """The unit's cache key: its settings (only its own algorithm's keywords), data, checkpoint, arm and seed."""
    ckpt = pretrain_path(cfg, arm, seed).name if pretrains(arm) else None
    setting = arm_setting(cfg.downstream, arm)
    downstream = caching.meaningful(cfg.downstream, arm_settings=setting)
    if setting["placement"] == "each" and not pretrains(arm) and unit_algo(cfg.downstream, arm) == "iql":
        # without phi, each and v_only give V, Q and the actor random encoders of their own: v_only's units
        setting["placement"] = "v_only"
        downstream = caching.meaningful(cfg.downstream, arm_settings=setting, placement="v_only")
    # an IQL unit (a bc arm's too) reads neither algo nor cqlsac, a CQLSAC unit not iql: a key holds what is read,
    # so IQL keys stay as before algo existed, and a bc arm's is the same under either algo
    for unread in (("algo", "cqlsac") if unit_algo(cfg.downstream, arm) == "iql" else ("iql",)):
        downstream.pop(unread, None)
    if cfg.downstream.actor != "mixture":  # only the mixture head reads its number of components
        downstream.pop("n_components", None)
    if unit_algo(cfg.downstream, arm) == "cqlsac" and isinstance(downstream.get("net_arch"), dict):
        downstream["net_arch"] = {k: v for k, v in downstream["net_arch"].items() if k != "vf"}  # SAC has no V
    if shares_untrained_encoder(cfg, arm):  # such units once had three encoders: a key of their own
        downstream["encoder_layout"] = "shared"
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
    if (algo == "cqlsac" and setting["placement"] == "shared") or shares_untrained_encoder(cfg, arm):
        # the paper's XMagical learner: one encoder, trained by the critic, read detached by the actor
        policy_kwargs["share_features_extractor"] = True
    if algo == "iql" and dcfg.actor != "deterministic":  # IQL's actor head (bc arms are IQL units too)
        policy_kwargs["actor"] = dcfg.actor
        if dcfg.actor == "mixture":
            policy_kwargs["n_components"] = dcfg.n_components
    if algo == "iql" and setting["placement"] == "critic" and spec.learner != "bc":
        # V and Q on one encoder, the actor on its own (behaviour cloning trains the actor alone: nothing to share)
        policy_kwargs["share_critic_features_extractor"] = True
    if dcfg.encoder is not None and not pretrains(arm):  # every network's own encoder of that kind, untrained
        from sb3_icvf.nets.encoders import EncoderFeaturesExtractor

        encoder = {"encoder": dcfg.encoder, **dcfg.encoder_kwargs}
        policy_kwargs.update(features_extractor_class=EncoderFeaturesExtractor, features_extractor_kwargs=encoder)
        if algo == "iql":  # Q's and the actor's too (V's is the one above)
            policy_kwargs.update(default_features_extractor_class=EncoderFeaturesExtractor,
                                 default_features_extractor_kwargs=dict(encoder))
    extra: dict[str, Any] = {}
    kwargs = dict(dcfg.iql) if algo == "iql" else dict(dcfg.cqlsac)
    if spec.learner == "bc":
        kwargs["temperature"] = 0.0  # exp(0 * A) = 1: the actor's loss is plain behaviour cloning
        kwargs["train_critic"] = False  # so V and Q, which it never reads, are not trained (a third of the cost)
    if pretrains(arm):
        ckpt = pretrain_path(cfg, arm, seed)
        # raw_state: [s, phi(s)] (State only, checked when the config loads)
        policy_kwargs = pretrained_policy_kwargs(ckpt, freeze=setting["mode"] == "frozen",
                                                 include_state=bool(setting.get("raw_state")),
                                                 **{**policy_kwargs,
                                                    "share_features_extractor": setting["placement"] == "shared"})
        if algo == "iql" and setting["placement"] in ("each", "critic"):  # Q's (each) and the actor's: copies of phi
            policy_kwargs["default_features_extractor_class"] = policy_kwargs["features_extractor_class"]
            policy_kwargs["default_features_extractor_kwargs"] = policy_kwargs["features_extractor_kwargs"]
        # (CQLSAC without sharing builds the actor's and the critic's encoders from the same class and keywords)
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
    worker_threads()
    cfg = SwapConfig.from_dict(cfg_dict)
    key = unit_key(cfg, arm, seed)

    def compute() -> dict[str, Any]:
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

        def score(model: Any) -> dict[str, float]:
            mean, std = evaluate(model, cfg)
            return {"eval_score": mean, "eval_score_std": std}

        # the model is saved (atomically) at every evaluation; a stopped unit resumes from the last one
        rows = train_learner_unit(
            algo_cls=algo_cls, env=env, data=data, extra=extra,
            make_kwargs=lambda: {"policy": policy, "seed": seed, **kwargs},
            key=key, partial=unit_partial(cfg, arm, seed), steps=setting["steps"],
            eval_interval=dcfg.eval_interval, evaluate=score, row={"seed": seed, "arm": arm},
        )
        env.close()
        return {"key": key, "arm": arm, "seed": seed, "setting": setting, "labelled": labelled,
                "relabelled": len(data) - labelled, "algo": unit_algo(dcfg, arm),
                "final": rows[-1]["eval_score"], "rows": rows}

    return run_unit(unit_path(Path(out), arm, seed), key, compute)


__all__ = [
    "CACHE_VERSION", "build_unit", "check_layout", "collect_one", "collect_specs", "data_path", "downstream_one",
    "episode_steps", "evaluate", "labelled_data", "load_embodiment", "make_env", "passive_frames", "pretrain_key",
    "pretrain_one", "pretrain_path", "shares_untrained_encoder", "unit_key", "unit_learner", "unit_partial",
    "unit_path"
]
