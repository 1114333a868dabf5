"""Record actionful Atari data (the downstream dataset) with a scripted RAM controller or random actions.

Each 84 x 84 grayscale frame is stored once: a dataset of T transitions in E episodes holds T + E frames
``(N, 84, 84)`` uint8, never stacked copies; it is read back with ``frame_stack`` (default 4), which
rebuilds exactly the ``(4, 84, 84)`` stacks :func:`envs.atari.make_atari_env` returns (the first frame of an
episode repeated, as after a reset). Episode ``i`` is reset with seed ``seed + i``; the policy's random
stream (epsilon noise, Qbert's choices, random actions) is seeded with ``seed``.

Output as :mod:`sb3_icvf.collect`: with ``fmt="npz"`` ``out`` is the file (compressed unless ``compress``
is off; the frame stack is stored and restored); with ``fmt="minari"`` ``out`` is a Minari dataset id under
``MINARI_DATASETS_PATH``, frames stored losslessly (no JPEG); ``from_minari`` restores the stack from ``metadata["frame_stack"]``. Game, policy, epsilon, seed, frame skip, sticky actions, ... are in
the dataset's ``metadata`` in both formats.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_icvf.collect import FORMATS, check_output, write_episodes

POLICIES: tuple[str, ...] = ("controller", "random")


def _count(value: Any, name: str, *, optional: bool = False) -> int | None:
    """A positive int (or None when ``optional``), else a ValueError naming ``name``."""
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
        raise ValueError(f"{name} must be a positive int, got {value!r}")
    return int(value)


def _choose(value: str, valid: Sequence[str], what: str) -> str:
    """``value`` matched case-insensitively against ``valid``, else a ValueError listing them."""
    for name in valid:
        if str(value).lower() == name.lower():
            return name
    raise ValueError(f"unknown {what} {value!r}; valid: {', '.join(valid)}")


@dataclass(frozen=True)
class AtariCollectConfig:
    """What to record: the game and its preprocessing, the policy, and how much (``steps`` or ``episodes``).

    ``steps`` stops after that many transitions (the last episode is cut and flagged truncated);
    ``max_episode_steps`` truncates each episode at that many agent steps (None: the ALE's own limit).
    """

    game: str = "Pong"
    policy: str = "controller"
    epsilon: float = 0.05
    steps: int | None = None
    episodes: int | None = None
    seed: int = 0
    sticky_actions: bool = False
    frame_skip: int = 4
    noop_max: int = 30
    terminal_on_life_loss: bool = False
    frame_stack: int = 4
    max_episode_steps: int | None = None

    def validated(self) -> AtariCollectConfig:
        """A copy with canonical names; ValueError naming any bad field."""
        from envs.atari import game_name

        if (self.steps is None) == (self.episodes is None):
            raise ValueError(
                f"pass exactly one of steps and episodes, got steps={self.steps}, episodes={self.episodes}"
            )
        eps = self.epsilon
        if isinstance(eps, bool) or not isinstance(eps, int | float) or not 0.0 <= eps <= 1.0:
            raise ValueError(f"epsilon must be a number in [0, 1], got {eps!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise ValueError(f"seed must be an int, got {self.seed!r}")
        if (
            isinstance(self.noop_max, bool)
            or not isinstance(self.noop_max, int | np.integer)
            or self.noop_max < 0
        ):
            raise ValueError(f"noop_max must be an int >= 0, got {self.noop_max!r}")
        return replace(
            self,
            game=game_name(self.game),
            policy=_choose(self.policy, POLICIES, "policy"),
            epsilon=float(eps),
            steps=_count(self.steps, "steps", optional=True),
            episodes=_count(self.episodes, "episodes", optional=True),
            seed=int(self.seed),
            frame_skip=_count(self.frame_skip, "frame_skip"),
            noop_max=int(self.noop_max),
            frame_stack=_count(self.frame_stack, "frame_stack"),
            max_episode_steps=_count(self.max_episode_steps, "max_episode_steps", optional=True),
        )

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """Keywords of :func:`envs.atari.make_atari_env` that reproduce the recorded frames (one per step)."""
        return {
            "sticky_actions": bool(self.sticky_actions),
            "noop_max": self.noop_max,
            "frame_skip": self.frame_skip,
            "terminal_on_life_loss": bool(self.terminal_on_life_loss),
        }


def collect_atari_episodes(
    cfg: AtariCollectConfig, *, progress: bool = False
) -> tuple[list[dict[str, Any]], dict[str, Any], spaces.Discrete]:
    """Roll out ``cfg``; return (episodes in Minari's layout, metadata, the action space).

    Each episode maps ``observations`` (T + 1 frames ``(84, 84)`` uint8), ``actions`` (int64),
    ``rewards``, ``terminations``, ``truncations`` (T rows) and its reset ``seed``.
    """
    from tqdm.auto import tqdm

    from envs.atari import ale_env_id, make_atari_env
    from envs.atari.controllers import RandomPolicy, make_controller

    cfg = cfg.validated()
    env = make_atari_env(cfg.game, frame_stack=1, **cfg.env_kwargs)
    action_space = env.action_space
    policy: Any = (
        make_controller(
            cfg.game, epsilon=cfg.epsilon, seed=cfg.seed, action_meanings=env.unwrapped.get_action_meanings()
        )
        if cfg.policy == "controller"
        else RandomPolicy(int(action_space.n), seed=cfg.seed)
    )
    episodes: list[dict[str, Any]] = []
    returns: list[float] = []
    total = 0
    by_steps = cfg.steps is not None
    bar = tqdm(
        total=cfg.steps if by_steps else cfg.episodes,
        desc=f"collect {cfg.game} ({cfg.policy})",
        unit="step" if by_steps else "ep",
        disable=not progress,
    )
    try:
        while (total < cfg.steps) if by_steps else (len(episodes) < cfg.episodes):  # type: ignore[operator]
            ep_seed = cfg.seed + len(episodes)
            obs, _ = env.reset(seed=ep_seed)
            policy.reset()
            frames, actions, rewards, terms, truncs = [obs[0]], [], [], [], []
            done = False
            while not done:
                action = policy(env)
                obs, reward, terminated, truncated, _ = env.step(action)
                frames.append(obs[0])
                actions.append(action)
                rewards.append(float(reward))
                total += 1
                cut = (by_steps and total >= cfg.steps) or (
                    cfg.max_episode_steps is not None and len(actions) >= cfg.max_episode_steps
                )
                truncated = bool(truncated) or (cut and not terminated)
                terms.append(bool(terminated))
                truncs.append(truncated)
                done = bool(terminated) or truncated
                if by_steps:
                    bar.update(1)
            if terms[-1] or not by_steps or total < cfg.steps:  # a whole episode (not cut by the budget)
                returns.append(float(np.sum(rewards)))
            episodes.append(
                {
                    "observations": np.stack(frames),
                    "actions": np.asarray(actions, dtype=np.int64),
                    "rewards": np.asarray(rewards, dtype=np.float32),
                    "terminations": np.asarray(terms, dtype=bool),
                    "truncations": np.asarray(truncs, dtype=bool),
                    "seed": ep_seed,
                }
            )
            if not by_steps:
                bar.update(1)
    finally:
        bar.close()
        env.close()
    metadata: dict[str, Any] = {
        "collector": "atari-collect",
        "env_id": ale_env_id(cfg.game),
        **asdict(cfg),
        "screen_size": 84,
        "episode_seeds": [cfg.seed, cfg.seed + len(episodes) - 1],
        "num_transitions": total,
        "num_episodes": len(episodes),
        "episode_returns": returns,
        "mean_return": float(np.mean(returns)) if returns else None,
    }
    if cfg.policy == "random":
        metadata.pop("epsilon")
    return episodes, metadata, action_space


def collect_atari(
    cfg: AtariCollectConfig,
    out: str | os.PathLike,
    fmt: str = "minari",
    *,
    overwrite: bool = False,
    progress: bool = False,
    compress: bool = True,
) -> dict[str, Any]:
    """Record ``cfg`` and write it to ``out`` (npz file or Minari dataset id); return a summary with the
    recording speed (``steps_per_second``: env creation, steps, policy and frame copies; not the write)."""

    fmt = _choose(fmt, FORMATS, "format")
    cfg = cfg.validated()
    path = check_output(out, fmt, overwrite)
    start = time.perf_counter()
    episodes, metadata, action_space = collect_atari_episodes(cfg, progress=progress)
    seconds = time.perf_counter() - start
    frame = episodes[0]["observations"].shape[1:]
    info = {
        "algorithm_name": f"atari-{cfg.policy}",
        "description": f"{metadata['num_transitions']} transitions of the {cfg.policy} policy on "
        f"{metadata['env_id']} (84x84 grayscale frames, frame skip {cfg.frame_skip}; read with "
        f"frame_stack={cfg.frame_stack}), episode seeds {cfg.seed}..{metadata['episode_seeds'][1]}",
    }
    spaces_pair = (spaces.Box(0, 255, frame, dtype=np.uint8), action_space)
    write_episodes(
        out,
        path,
        fmt,
        episodes,
        spaces_pair,
        action_space,
        metadata,
        info,
        frame_stack=cfg.frame_stack,
        compress=compress,
    )
    return {
        "out": str(path),
        "format": fmt,
        **{k: v for k, v in metadata.items() if k != "episode_returns"},
        "seconds": round(seconds, 3),
        "steps_per_second": round(metadata["num_transitions"] / seconds, 1),
    }


__all__ = ["POLICIES", "AtariCollectConfig", "collect_atari", "collect_atari_episodes"]
