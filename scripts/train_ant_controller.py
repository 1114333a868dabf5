"""Train the AntMaze locomotion controller: SB3 SAC on the ant rewarded for moving in a commanded direction.

    python scripts/train_ant_controller.py --config full --keep-actors   # 525k steps, results/ant/
    python scripts/train_ant_controller.py --config full --resume   # continue from results/ant/ckpt/
    python scripts/train_ant_controller.py --config smoke --out /tmp/ant  # a few hundred steps

Every ``checkpoint_every`` steps (and at the end) the model and its replay buffer are written atomically
to ``OUT/ckpt/`` (temporary file, then rename), and the deterministic actor is exported to
``OUT/ant_controller.pt`` (the file :class:`sb3_icvf.collect.ant_controller.AntController` loads; copy it to
``envs/maze/assets/`` to ship it). ``--resume`` reloads both and trains to the configured total; when
the config's reward weights or the controller's observation layout differ from those recorded in
``OUT/ckpt/state.json``, the stored transitions are first rewritten exactly for the new ones
(:func:`relabel_rewards`, :func:`relabel_heading_frame`, :func:`relabel_episode_ends`), so a run can
change them midway; ``--init-from DIR`` does the same to start from another run's checkpoint.

The shipped actor is the 525k-step checkpoint of ``--config full`` (seed 0; trained to 400k, then
``--resume --total-timesteps 800000``, and chosen among the kept actors by U-maze goal success). It ran at
101 steps/s (first 400k) and 85 steps/s (the rest) with two runs side by side on 2 cores: 91 minutes.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor

from envs.maze.ant_direction import make_ant_direction_env, to_heading_frame, torso_up_z, torso_yaw
from sb3_icvf.collect.ant_controller import OBSERVATION_LAYOUT, export_actor
from sb3_icvf.data.io import write_json

#: Ant-v5's reward weights, assumed for checkpoints that do not record theirs.
REWARD_DEFAULTS = {"ctrl_cost_weight": 0.5, "healthy_reward": 1.0}
#: Episode-end, tilt and speed-cap settings, with the values assumed for checkpoints that do not record
#: theirs: a resumed or warm-started run rewrites its buffer for new ones only where that is exact
#: (:func:`relabel_episode_ends`) and is refused otherwise.
FIXED_SETTINGS = {
    "flip_threshold": None,
    "upright_weight": 0.0,
    "max_speed_reward": None,
    "healthy_z_max": 1.0,
}
#: The settings that may be None (off).
NULLABLE = ("flip_threshold", "max_speed_reward", "healthy_z_max")
#: The config entries that build the training env (:func:`make_ant_direction_env`'s keywords).
ENV_KEYS = ("resample_interval", "max_episode_steps", *REWARD_DEFAULTS, *FIXED_SETTINGS)
CONFIGS: dict[str, dict[str, Any]] = {
    "full": {
        "total_timesteps": 525_000,
        "learning_starts": 10_000,
        "buffer_size": 400_000,
        "batch_size": 256,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "tau": 0.005,
        "train_freq": 2,
        "gradient_steps": 1,
        "net_arch": [256, 256],
        "resample_interval": 100,
        "max_episode_steps": 500,
        "ctrl_cost_weight": 0.1,
        "healthy_reward": 0.1,
        "flip_threshold": 0.3,
        "upright_weight": 0.0,
        "max_speed_reward": None,
        "healthy_z_max": None,
        "checkpoint_every": 25_000,
    },
    "smoke": {
        "total_timesteps": 300,
        "learning_starts": 100,
        "buffer_size": 1_000,
        "batch_size": 32,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "tau": 0.005,
        "train_freq": 2,
        "gradient_steps": 1,
        "net_arch": [32, 32],
        "resample_interval": 50,
        "max_episode_steps": 100,
        "ctrl_cost_weight": 0.5,
        "healthy_reward": 1.0,
        "flip_threshold": 0.3,
        "upright_weight": 0.0,
        "max_speed_reward": None,
        "healthy_z_max": None,
        "checkpoint_every": 150,
    },
}


def _replace_into(save: Any, path: Path, suffix: str) -> None:
    """Run ``save(tmp)`` on a temporary name beside ``path`` (ending in ``suffix``), then rename it onto ``path``."""
    tmp = path.with_name(f".{path.stem}.{secrets.token_hex(4)}.tmp{suffix}")
    try:
        save(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _stored(buffer: Any) -> int:
    """How many transitions an SB3 replay buffer holds."""
    return buffer.buffer_size if buffer.full else buffer.pos


def relabel_rewards(buffer: Any, old: dict[str, float], new: dict[str, float]) -> int:
    """Rewrite stored rewards for new ``ctrl_cost_weight`` / ``healthy_reward`` values, exactly: the control
    cost is ``weight * sum(a^2)`` of the stored action (SB3 keeps it scaled to [-1, 1], the Ant's own box)
    and the healthy bonus is paid on every transition but those that terminated. Returns how many changed."""
    d_ctrl = old["ctrl_cost_weight"] - new["ctrl_cost_weight"]
    d_healthy = new["healthy_reward"] - old["healthy_reward"]
    if d_ctrl == 0 and d_healthy == 0:
        return 0
    n = _stored(buffer)
    alive = 1.0 - buffer.dones[:n] * (1.0 - buffer.timeouts[:n])
    buffer.rewards[:n] += d_ctrl * np.square(buffer.actions[:n]).sum(axis=-1) + d_healthy * alive
    print(f"relabelled {n} stored rewards: {old} -> {new}", flush=True)
    return n


def relabel_heading_frame(buffer: Any) -> int:
    """Turn the world-frame directions of a buffer written before the controller saw heading-frame
    directions into heading-frame ones (exact: each stored observation holds the torso quaternion)."""
    n = _stored(buffer)
    for arr in (buffer.observations, buffer.next_observations):
        obs = arr[:n]
        arr[:n, ..., 27:29] = to_heading_frame(obs[..., 27:29], torso_yaw(obs[..., 1:5]))
    print(f"relabelled {n} stored observations: world-frame -> heading-frame directions", flush=True)
    return n


def relabel_episode_ends(buffer: Any, old: dict[str, Any], new: dict[str, Any]) -> int:
    """Rewrite stored transitions for new flip-termination / tilt settings where that is exact, from the
    torso quaternion each stored next observation holds: a stricter ``flip_threshold`` marks the newly
    flipped transitions terminal (and takes back their healthy bonus); a new ``upright_weight`` changes the
    tilt penalty. A looser threshold, a changed ``max_speed_reward`` or a lower ``healthy_z_max`` cannot be
    undone from the buffer and raise ValueError; a raised ``healthy_z_max`` keeps the stored hop
    terminals (a conservative bias, printed). Returns how many rewards or flags changed."""
    lo_old = -np.inf if old["flip_threshold"] is None else old["flip_threshold"]
    lo_new = -np.inf if new["flip_threshold"] is None else new["flip_threshold"]
    problems = []
    if lo_new < lo_old:
        problems.append(f"flip_threshold {old['flip_threshold']} -> {new['flip_threshold']} (looser)")
    if old["max_speed_reward"] != new["max_speed_reward"]:
        problems.append(f"max_speed_reward {old['max_speed_reward']} -> {new['max_speed_reward']}")
    z_old = np.inf if old["healthy_z_max"] is None else old["healthy_z_max"]
    z_new = np.inf if new["healthy_z_max"] is None else new["healthy_z_max"]
    if z_new < z_old:
        problems.append(f"healthy_z_max {old['healthy_z_max']} -> {new['healthy_z_max']} (lower)")
    if problems:
        raise ValueError("the stored transitions cannot be rewritten exactly for " + "; ".join(problems))
    n = _stored(buffer)
    nxt = buffer.next_observations[:n]
    up_z = torso_up_z(nxt[..., 1:5])  # the controller's observation holds qpos[2:]: z, then the quaternion
    changed = np.zeros(up_z.shape, dtype=bool)
    if new["upright_weight"] != old["upright_weight"]:
        buffer.rewards[:n] -= (new["upright_weight"] - old["upright_weight"]) * (1.0 - up_z)
        changed |= True
    if lo_new > lo_old:
        alive = buffer.dones[:n] * (1.0 - buffer.timeouts[:n]) == 0
        flips = alive & (up_z < lo_new)
        buffer.rewards[:n][flips] -= new["healthy_reward"]
        buffer.dones[:n][flips] = 1.0
        buffer.timeouts[:n][flips] = 0.0
        changed |= flips
        print(f"marked {int(flips.sum())} stored transitions into flipped states terminal", flush=True)
    if z_new > z_old:
        print(
            f"healthy_z_max {old['healthy_z_max']} -> {new['healthy_z_max']}: stored hop terminals are kept",
            flush=True,
        )
    return int(changed.sum())


class AtomicCheckpoint(BaseCallback):
    """Every ``every`` steps: model + replay buffer to ``ckpt_dir`` (atomic), actor to ``export_path``."""

    def __init__(
        self,
        every: int,
        ckpt_dir: Path,
        export_path: Path,
        info: dict[str, Any],
        keep_dir: Path | None = None,
    ) -> None:
        super().__init__()
        self.every, self.ckpt_dir, self.export_path, self.info = int(every), ckpt_dir, export_path, info
        self.keep_dir = keep_dir
        self.t0 = time.perf_counter()
        self.start_steps = 0
        self.last_saved = -1

    def _on_training_start(self) -> None:
        self.t0, self.start_steps = time.perf_counter(), self.model.num_timesteps

    def _on_step(self) -> bool:
        if self.model.num_timesteps % self.every == 0:
            self.save()
        return True

    def save(self) -> None:
        """Write the checkpoint now (the buffer first, so a model never points past its buffer)."""
        self.ckpt_dir.mkdir(parents=True, exist_ok=True)
        _replace_into(self.model.save_replay_buffer, self.ckpt_dir / "replay_buffer.pkl", ".pkl")
        _replace_into(self.model.save, self.ckpt_dir / "model.zip", ".zip")
        steps = int(self.model.num_timesteps)
        self.last_saved = steps
        export_actor(self.model, self.export_path, info={**self.info, "train_steps": steps})
        if self.keep_dir is not None:  # every checkpoint's actor, so they can be compared afterwards
            export_actor(
                self.model,
                self.keep_dir / f"ant_controller_{steps:07d}.pt",
                info={**self.info, "train_steps": steps},
            )
        elapsed = time.perf_counter() - self.t0
        rate = (steps - self.start_steps) / max(elapsed, 1e-9)
        rewards = [ep["r"] for ep in self.model.ep_info_buffer] if self.model.ep_info_buffer else []
        state = {
            "ctrl_cost_weight": self.info["ctrl_cost_weight"],
            "healthy_reward": self.info["healthy_reward"],
            **{k: self.info[k] for k in FIXED_SETTINGS},
            "init_from": self.info.get("init_from"),
            "observation_layout": OBSERVATION_LAYOUT,
            "num_timesteps": steps,
            "steps_per_s_this_run": rate,
            "recent_episode_reward": float(sum(rewards) / len(rewards)) if rewards else None,
        }
        write_json(self.ckpt_dir / "state.json", state)
        print(f"[checkpoint] {json.dumps(state)}", flush=True)


def main(argv: list[str] | None = None) -> int:
    """Parse arguments, build or resume the SAC model, train, checkpoint and export the actor."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", choices=sorted(CONFIGS), default="full")
    p.add_argument("--out", type=Path, default=Path("results/ant"))
    p.add_argument(
        "--resume", action="store_true", help="continue from OUT/ckpt/model.zip and its replay buffer"
    )
    p.add_argument(
        "--init-from",
        type=Path,
        default=None,
        help="start from another run's checkpoint dir (model.zip + replay_buffer.pkl), its buffer rewritten "
        "for this config; steps count on from that run's",
    )
    p.add_argument("--total-timesteps", type=int, default=None, help="override the config's total")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--threads", type=int, default=1, help="torch intra-op threads (1 is fastest for these MLPs)"
    )
    p.add_argument(
        "--keep-actors", action="store_true", help="also export each checkpoint's actor to OUT/actors/"
    )
    p.add_argument(
        "--set",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="override config entries (numbers or none/inf), e.g. --set upright_weight=0.5",
    )
    args = p.parse_args(argv)

    cfg = dict(CONFIGS[args.config])
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or key not in cfg or key == "net_arch":
            p.error(f"--set {item!r}: expected KEY=VALUE with KEY one of {sorted(set(cfg) - {'net_arch'})}")
        if value.lower() == "none":
            if key not in NULLABLE:
                p.error(f"--set {item!r}: only {', '.join(NULLABLE)} can be none")
            cfg[key] = None
            continue
        whole = isinstance(CONFIGS[args.config][key], int)
        try:
            cfg[key] = int(value) if whole else float(value)
        except ValueError:
            p.error(f"--set {item!r}: {value!r} is not a {'whole ' if whole else ''}number")
    if args.total_timesteps is not None:
        if args.total_timesteps <= 0:
            p.error(f"--total-timesteps must be positive, got {args.total_timesteps}")
        cfg["total_timesteps"] = args.total_timesteps
    th.set_num_threads(args.threads)
    ckpt_dir, export_path = args.out / "ckpt", args.out / "ant_controller.pt"
    env = Monitor(make_ant_direction_env(**{k: cfg[k] for k in ENV_KEYS}))
    env.reset(seed=args.seed)
    info = {
        "config": args.config,
        "seed": args.seed,
        "algo": "SAC",
        "env": "Ant-v5 (AntDirectionEnv)",
        "net_arch": cfg["net_arch"],
        **{k: cfg[k] for k in ENV_KEYS},
    }

    if args.resume and args.init_from is not None:
        p.error("--resume continues OUT's own run; --init-from starts OUT from another run: give one")
    source_dir = ckpt_dir if args.resume else args.init_from
    if source_dir is not None:
        flag = "--resume" if args.resume else "--init-from"
        if not (source_dir / "model.zip").is_file():
            p.error(f"{flag}: no checkpoint at {source_dir / 'model.zip'}")
        if args.init_from is not None and not (source_dir / "replay_buffer.pkl").is_file():
            p.error(f"--init-from: no replay buffer at {source_dir / 'replay_buffer.pkl'}")
        model = SAC.load(source_dir / "model.zip", env=env, device="cpu")
        if (source_dir / "replay_buffer.pkl").is_file():
            model.load_replay_buffer(source_dir / "replay_buffer.pkl")
            state_path = source_dir / "state.json"
            saved = json.loads(state_path.read_text()) if state_path.is_file() else {}
            old_ends = {k: saved.get(k, default) for k, default in FIXED_SETTINGS.items()}
            old = {k: saved.get(k, default) for k, default in REWARD_DEFAULTS.items()}
            try:  # the stored rewards still pay the old healthy bonus: take that back from new flips
                relabel_episode_ends(
                    model.replay_buffer,
                    old_ends,
                    {**{k: cfg[k] for k in FIXED_SETTINGS}, "healthy_reward": old["healthy_reward"]},
                )
            except ValueError as exc:
                p.error(f"{flag}: {exc}; start a new run in another --out")
            relabel_rewards(model.replay_buffer, old, {k: cfg[k] for k in REWARD_DEFAULTS})
            if (
                saved.get("observation_layout", "antmaze29-minus-xy+world-unit-direction")
                != OBSERVATION_LAYOUT
            ):
                relabel_heading_frame(model.replay_buffer)
            info["init_from"] = (
                saved.get("init_from")
                if args.resume
                else {
                    "dir": str(source_dir),
                    "num_timesteps": int(model.num_timesteps),
                    **old_ends,
                    **old,
                }
            )
        print(f"{'resumed' if args.resume else 'initialised'} at {model.num_timesteps} steps", flush=True)
    else:
        model = SAC(
            "MlpPolicy",
            env,
            learning_rate=cfg["learning_rate"],
            buffer_size=cfg["buffer_size"],
            learning_starts=cfg["learning_starts"],
            batch_size=cfg["batch_size"],
            tau=cfg["tau"],
            gamma=cfg["gamma"],
            train_freq=cfg["train_freq"],
            gradient_steps=cfg["gradient_steps"],
            policy_kwargs={"net_arch": cfg["net_arch"]},
            seed=args.seed,
            device="cpu",
            verbose=1,
        )
    remaining = cfg["total_timesteps"] - model.num_timesteps
    callback = AtomicCheckpoint(
        cfg["checkpoint_every"],
        ckpt_dir,
        export_path,
        info,
        keep_dir=args.out / "actors" if args.keep_actors else None,
    )
    if remaining > 0:
        model.learn(remaining, callback=callback, log_interval=20, reset_num_timesteps=source_dir is None)
    if callback.last_saved != model.num_timesteps:
        callback.init_callback(model)
        callback.save()
    print(f"exported {export_path}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
