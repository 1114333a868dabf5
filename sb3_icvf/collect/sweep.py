"""Collect SweepToTop episodes with a scripted, noisy or random policy into an npz or local Minari dataset.

One file serves both uses: :class:`~sb3_icvf.data.PassiveDataset` reads its observations (actions dropped)
and :class:`~sb3_icvf.data.OfflineDataset` reads the full transitions. Episode ``i`` is reset with seed
``seed + i`` (its layout), the policy's own random stream with ``seed``. Frames are stored losslessly.

Output: with ``fmt="npz"`` ``out`` is the file written (compressed, :meth:`OfflineDataset.save_npz`); with
``fmt="minari"`` ``out`` is the Minari dataset id (e.g. ``sweep/shortstick-state-expert-v0``), written under
``MINARI_DATASETS_PATH`` (Minari's default ``~/.minari/datasets`` when unset) and read back by that id.
Collection metadata (env id, embodiment, policy, seed, State layout, ...) lands in the npz's metadata and in
the Minari dataset's metadata (restored into ``dataset.metadata`` by both readers).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sb3_icvf.data import OfflineDataset

#: "expert" / "noisy": the planning expert and its noisy version; "reactive" / "reactive_noisy": the
#: memoryless expert (Gripper, Shortstick), whose actions a network can clone, and its noisy version.
POLICIES: tuple[str, ...] = ("expert", "noisy", "random", "reactive", "reactive_noisy")
FORMATS: tuple[str, ...] = ("minari", "npz")


def _choose(value: str, valid: Sequence[str], what: str) -> str:
    """``value`` matched case-insensitively against ``valid``, else a ValueError listing them."""
    for name in valid:
        if str(value).lower() == name.lower():
            return name
    raise ValueError(f"unknown {what} {value!r}; valid: {', '.join(valid)}")


@dataclass(frozen=True)
class SweepCollectConfig:
    """What to collect: the env configuration, the policy and how many episodes."""

    embodiment: str = "Shortstick"
    obs: str = "State"
    policy: str = "expert"
    episodes: int = 10
    variant: str = "TestLayout"
    view: str = "Allo"
    seed: int = 0
    render_size: int = 64
    noise_std: float = 0.3
    pause_prob: float = 0.1
    #: State vectors: "native" (16 floats for the sticks, 17 for the Gripper) or "shared" (17 for every body).
    state_layout: str = "native"

    def validated(self) -> SweepCollectConfig:
        """A copy with canonical names; ValueError on unknown names or non-positive counts."""
        from envs.sweep import EMBODIMENT_NAMES, OBS_TYPES, STATE_LAYOUTS, VARIANTS, VIEW_MODES

        if isinstance(self.episodes, bool) or int(self.episodes) != self.episodes or self.episodes <= 0:
            raise ValueError(f"episodes must be a positive int, got {self.episodes!r}")
        if int(self.render_size) != self.render_size or self.render_size <= 0:
            raise ValueError(f"render_size must be a positive int, got {self.render_size!r}")
        if self.noise_std < 0 or not 0 <= self.pause_prob <= 1:
            raise ValueError(
                f"need noise_std >= 0 and 0 <= pause_prob <= 1, got {self.noise_std}, {self.pause_prob}"
            )
        return SweepCollectConfig(
            embodiment=_choose(self.embodiment, EMBODIMENT_NAMES, "embodiment"),
            obs=_choose(self.obs, OBS_TYPES, "observation type"),
            policy=_choose(self.policy, POLICIES, "policy"),
            episodes=int(self.episodes),
            variant=_choose(self.variant, VARIANTS, "variant"),
            view=_choose(self.view, VIEW_MODES, "view mode"),
            seed=int(self.seed),
            render_size=int(self.render_size),
            noise_std=float(self.noise_std),
            pause_prob=float(self.pause_prob),
            state_layout=_choose(self.state_layout, STATE_LAYOUTS, "state layout"),
        )

    @property
    def env_id(self) -> str:
        """The registered Gymnasium id of this configuration."""
        from envs.sweep import env_id

        return env_id(self.embodiment, self.obs, self.view, self.variant)


def make_policy(name: str, env: Any, seed: int, noise_std: float = 0.3, pause_prob: float = 0.1) -> Callable:
    """The policy ``name`` (one of ``POLICIES``) for ``env`` as a callable obs -> action."""
    from envs.sweep.experts import NoisyExpert, RandomPolicy, ReactiveExpert, SweepExpert

    name = _choose(name, POLICIES, "policy")
    if name == "expert":
        return SweepExpert(env)
    if name == "reactive":
        return ReactiveExpert(env)
    if name in ("noisy", "reactive_noisy"):
        expert = "reactive" if name == "reactive_noisy" else "planner"
        return NoisyExpert(env, noise_std=noise_std, pause_prob=pause_prob, seed=seed, expert=expert)
    return RandomPolicy(env, seed=seed)


def make_sweep_env(cfg: SweepCollectConfig) -> Any:
    """The registered env of ``cfg`` (Pixels at ``cfg.render_size``, State in ``cfg.state_layout``)."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids)

    kwargs: dict[str, Any] = {"disable_env_checker": True}
    if cfg.obs == "Pixels":
        kwargs["render_size"] = cfg.render_size
    else:
        kwargs["state_layout"] = cfg.state_layout
    return gym.make(cfg.env_id, **kwargs)


def collect_sweep_episodes(
    cfg: SweepCollectConfig, *, progress: bool = False
) -> tuple[list[dict[str, Any]], dict[str, Any], Any]:
    """Roll out ``cfg.episodes`` episodes; return (episodes in Minari's layout, metadata, the env).

    Each episode maps ``observations`` (T + 1 rows), ``actions``, ``rewards``, ``terminations``,
    ``truncations`` (T rows) and its reset ``seed``. The env is returned open (for its spaces and spec).
    """
    from tqdm.auto import tqdm

    cfg = cfg.validated()
    env = make_sweep_env(cfg)
    policy = make_policy(cfg.policy, env, cfg.seed, cfg.noise_std, cfg.pause_prob)
    episodes: list[dict[str, Any]] = []
    scores: list[float] = []
    bar = tqdm(total=cfg.episodes, desc=f"collect {cfg.env_id}", unit="ep", disable=not progress)
    try:
        for i in range(cfg.episodes):
            ep_seed = cfg.seed + i
            obs, info = env.reset(seed=ep_seed)
            observations, actions, rewards, terms, truncs = [obs], [], [], [], []
            done = False
            while not done:
                action = np.asarray(policy(obs), dtype=np.float32)
                obs, reward, terminated, truncated, info = env.step(action)
                observations.append(obs)
                actions.append(action)
                rewards.append(reward)
                terms.append(terminated)
                truncs.append(truncated)
                done = terminated or truncated
            scores.append(float(info.get("eval_score", rewards[-1])))
            episodes.append(
                {
                    "observations": np.stack(observations),
                    "actions": np.stack(actions),
                    "rewards": np.asarray(rewards, dtype=np.float32),
                    "terminations": np.asarray(terms, dtype=bool),
                    "truncations": np.asarray(truncs, dtype=bool),
                    "seed": ep_seed,
                }
            )
            bar.update(1)
    finally:
        bar.close()
    metadata = {
        "collector": "sweep-collect",
        "env_id": cfg.env_id,
        **asdict(cfg),
        "episode_seeds": [cfg.seed, cfg.seed + cfg.episodes - 1],
        "num_transitions": int(sum(len(ep["rewards"]) for ep in episodes)),
        "mean_eval_score": float(np.mean(scores)),
    }
    if cfg.obs == "State":
        metadata.pop("render_size")
    else:  # frames do not depend on the state layout
        metadata.pop("state_layout")
    if cfg.policy not in ("noisy", "reactive_noisy"):
        metadata.pop("noise_std")
        metadata.pop("pause_prob")
    return episodes, metadata, env


def episodes_to_offline(
    episodes: Sequence[Mapping[str, Any]],
    action_space: Any,
    metadata: Mapping[str, Any] | None = None,
    frame_stack: int = 1,
) -> OfflineDataset:
    """Concatenate episodes (T + 1 observations, T steps each) into an :class:`OfflineDataset` (row layout);
    ``frame_stack > 1`` for single frames read back as stacks by index."""
    if not episodes:
        raise ValueError("no episodes to concatenate")
    obs = np.concatenate([ep["observations"] for ep in episodes])
    ends = np.zeros(len(obs), dtype=bool)
    ends[np.cumsum([len(ep["observations"]) for ep in episodes]) - 1] = True
    cat = {
        k: np.concatenate([ep[k] for ep in episodes])
        for k in ("actions", "rewards", "terminations", "truncations")
    }
    return OfflineDataset.from_arrays(
        obs,
        cat["actions"],
        cat["rewards"],
        cat["terminations"],
        cat["truncations"],
        episode_ends=ends,
        action_space=action_space,
        metadata=dict(metadata or {}),
        frame_stack=frame_stack,
    )


def write_episodes(
    out: str | os.PathLike,
    path: Path,
    fmt: str,
    episodes: Sequence[Mapping[str, Any]],
    env_or_spaces: Any,
    action_space: Any,
    metadata: Mapping[str, Any],
    minari_info: Mapping[str, Any],
    *,
    frame_stack: int = 1,
    compress: bool = True,
) -> None:
    """Write collected episodes to ``path`` (from :func:`check_output`): an ``.npz`` OfflineDataset, or the
    local Minari dataset ``out`` (frames lossless; ``minari_info`` holds its algorithm name and description;
    an existing one is replaced, as ``check_output`` allowed)."""
    from sb3_icvf.data import io

    if fmt == "npz":
        episodes_to_offline(episodes, action_space, metadata, frame_stack).save_npz(path, compress=compress)
        return
    if path.exists():
        shutil.rmtree(path)
    io.write_minari_dataset(
        str(out), episodes, env_or_spaces, minari_info, jpeg_encoding=False, extra_metadata=metadata
    )


def _minari_root(dataset_id: str) -> Path:
    """Where the local Minari dataset ``dataset_id`` lives (without creating it)."""
    root = os.environ.get("MINARI_DATASETS_PATH") or os.path.join(
        os.path.expanduser("~"), ".minari", "datasets"
    )
    return Path(root) / dataset_id


def check_output(out: str | os.PathLike, fmt: str, overwrite: bool = False) -> Path:
    """Validate the output target; FileExistsError when it exists and ``overwrite`` is off."""
    fmt = _choose(fmt, FORMATS, "format")
    if fmt == "minari":
        from minari.dataset.minari_dataset import parse_dataset_id

        dataset_id = str(out)
        try:
            parse_dataset_id(dataset_id)
        except Exception as e:
            raise ValueError(
                f"--out must be a Minari dataset id such as 'sweep/shortstick-state-expert-v0' with "
                f"--format minari, got {dataset_id!r} ({e})"
            ) from None
        path = _minari_root(dataset_id)
    else:
        path = Path(out)
        if path.is_dir():
            raise ValueError(f"{path} is a directory; --out must be the .npz file to write")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} already exists; pass overwrite (--overwrite) to replace it")
    return path


def collect_sweep(
    cfg: SweepCollectConfig,
    out: str | os.PathLike,
    fmt: str = "minari",
    *,
    overwrite: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Collect ``cfg`` and write it to ``out`` (npz file or Minari dataset id); return a summary."""

    fmt = _choose(fmt, FORMATS, "format")
    cfg = cfg.validated()
    path = check_output(out, fmt, overwrite)
    episodes, metadata, env = collect_sweep_episodes(cfg, progress=progress)
    try:
        info = {
            "algorithm_name": f"sweep-{cfg.policy}",
            "description": f"{metadata['num_transitions']} transitions of the {cfg.policy} policy on "
            f"{cfg.env_id}, episode seeds {cfg.seed}..{cfg.seed + cfg.episodes - 1}",
        }
        write_episodes(out, path, fmt, episodes, env, env.action_space, metadata, info)
    finally:
        env.close()
    return {"out": str(path), "format": fmt, **metadata}


__all__ = [
    "FORMATS",
    "POLICIES",
    "SweepCollectConfig",
    "check_output",
    "collect_sweep",
    "collect_sweep_episodes",
    "episodes_to_offline",
    "make_policy",
    "make_sweep_env",
    "write_episodes",
]
