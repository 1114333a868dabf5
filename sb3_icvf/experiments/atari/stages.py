"""The Atari experiment's stages per game, each cached by the settings that make it and the stage's
:data:`CACHE_VERSION`: **data** (the passive video frames, the labelled play, the oracle's labelled play of the
videos' player, the probe's held-out episodes), **pretrain** (per game, method and seed, on the passive frames;
the random initialisation too) and **downstream** (per game, arm and seed, CQL QR-DQN with the representation
as its features extractor, its mean return every ``eval_interval`` steps)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_icvf.data.io import atomic_write
from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.experiments.atari.arms import ARMS, BC_KWARGS, arm_setting, method_of
from sb3_icvf.experiments.atari.config import AtariConfig, pretrain_overrides
from sb3_icvf.experiments.framework import cache as caching
from sb3_icvf.experiments.framework.units import pretrain_unit, run_unit, train_learner_unit, worker_threads

#: Each stage's cache version: bump one on purpose when a change alters what that stage computes (its
#: cached results are then recomputed); settings are in the keys already.
CACHE_VERSION: dict[str, int] = {"data": 1, "pretrain": 1, "downstream": 1}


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
    from sb3_icvf.methods import make_pretrainer

    worker_threads()
    cfg = AtariConfig.from_dict(cfg_dict)
    return pretrain_unit(pretrain_path(cfg, game, method, seed, steps), steps, lambda: make_pretrainer(
        method, PassiveDataset.from_npz(passive_path(cfg, game)), pretrain_overrides(cfg, method),
        preset=cfg.pretrain.preset, seed=cfg.pretrain.run_seed(seed, cfg.seeds), device="cpu"))


# ----------------------------------------------------------------------------------- downstream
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
    from sb3_icvf.algos import CQLQRDQN
    from sb3_icvf.extractor import feature_statistics, pretrained_policy_kwargs

    worker_threads()
    cfg = AtariConfig.from_dict(cfg_dict)
    key = unit_key(cfg, game, arm, seed)

    def compute() -> dict[str, Any]:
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
        final = final_model_path(cfg, game, arm, seed, key)
        holder: dict[str, Any] = {}

        def evaluate_and_keep(model: Any) -> dict[str, float]:
            holder["model"] = model
            return evaluate(model, cfg, game)

        rows = train_learner_unit(
            algo_cls=CQLQRDQN, env=env, data=data, extra=extra,
            make_kwargs=lambda: {"policy": "CnnPolicy", "seed": seed, "policy_kwargs": policy_kwargs, **learner_kwargs},
            key=key, partial=Path(cfg.cache_dir) / "cql" / f"{game.lower()}-{arm}-s{seed}-{key}.zip",
            steps=setting["steps"], eval_interval=int(cfg.downstream.eval_interval), evaluate=evaluate_and_keep,
            row={"task": game.lower(), "seed": seed, "arm": arm},
        )
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(final.stem + ".tmp.zip")
        holder["model"].save(tmp)  # the trained network, for the action probe of the none arm
        tmp.replace(final)
        env.close()
        return {"key": key, "task": game.lower(), "game": game, "arm": arm, "seed": seed, "setting": setting,
                "labelled": labelled, "relabelled": len(data) - labelled, "final": rows[-1]["return"],
                "model": str(final), "rows": rows}

    return run_unit(unit_path(Path(out), game, arm, seed), key, compute)


__all__ = [
    "CACHE_VERSION", "arm_checkpoint", "downstream_one", "evaluate", "final_model_path", "labelled_path",
    "labelled_spec", "make_data", "make_eval_env", "make_labelled", "make_oracle", "make_passive", "make_probe",
    "oracle_path", "oracle_spec", "passive_path", "passive_spec", "pretrain_one", "pretrain_path", "probe_path",
    "unit_key", "unit_path"
]
