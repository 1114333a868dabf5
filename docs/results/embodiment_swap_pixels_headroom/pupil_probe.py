"""Does a pixel unit's actor read the eyes' pupils, which lag the robot's turns and so show its last actions?

The pupils hang on damped springs (x-magical's googly eyes): in a frame, where they sit says how the robot
turned over the last steps. The State observation has no such cue. A policy that reads it can copy its own last
turn (a "copycat": right on the data's states, where actions are smooth, and self-reinforcing in its own
rollouts). On the expert's episodes on the evaluation seeds, every frame is rendered twice: as the env renders it,
and with the pupils at rest (each pupil body's angle set to the robot's for the render, then restored, so the
physics is untouched). Per unit and action dimension: how many frames the rest pose changes, how much the unit's
action moves between the two renders against how much the expert's varies, and whether that move follows the
expert's previous action.

Usage: ``python pupil_probe.py --config CONFIG [--set KEY=VALUE ...] [--episodes 10] --unit LABEL=MODEL.zip [...]
--json OUT.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from sb3_icvf.collect.sweep import make_policy
from sb3_icvf.data.io import write_json
from sb3_icvf.experiments import embodiment_swap as es
from sb3_icvf.experiments.framework.config import load_config
from sb3_icvf.experiments.probes import config_path


def render_at_rest(env: Any) -> np.ndarray:
    """The env's current frame with every pupil at rest (its angle the robot's), the bodies restored after."""
    inner = env.unwrapped
    robot = inner.world.robot
    saved = [p.angle for p in robot.pupil_bodies]
    try:
        for p in robot.pupil_bodies:
            p.angle = robot.body.angle
        return inner.world.render(inner.render_size, inner._view)  # noqa: SLF001
    finally:
        for p, a in zip(robot.pupil_bodies, saved, strict=True):
            p.angle = a


def expert_frames(env: Any, cfg: Any, episodes: int) -> dict[str, np.ndarray]:
    """The expert's episodes on the evaluation seeds: each frame as rendered and at rest, the expert's action and
    its previous action (0 at an episode's start)."""
    name = cfg.data.experts.get(es.TARGET, "expert")
    frames, rest, labels, previous = [], [], [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=cfg.downstream.eval_seed + i)
        expert = make_policy(name, env, seed=i)
        last = np.zeros(env.action_space.shape, np.float32)
        done = False
        while not done:
            label = np.asarray(expert(obs), dtype=np.float32)
            frames.append(obs)
            rest.append(render_at_rest(env))
            labels.append(label)
            previous.append(last)
            last = label
            obs, _, term, trunc, _ = env.step(label)
            done = term or trunc
    return {"frames": np.stack(frames), "rest": np.stack(rest), "labels": np.stack(labels),
            "previous": np.stack(previous)}


def actions(model: Any, frames: np.ndarray) -> np.ndarray:
    """The unit's deterministic actions on ``frames``, in chunks."""
    out = []
    with th.no_grad():
        for i in range(0, len(frames), 256):
            out.append(model.predict(frames[i:i + 256], deterministic=True)[0])
    return np.concatenate(out)


def pupil_reliance(model: Any, data: dict[str, np.ndarray]) -> dict[str, Any]:
    """Per action dimension (speed, turn, gripper): how the unit's action moves when only the pupils move, against
    the spread of the expert's action, and whether the move follows the expert's previous action."""
    shown, at_rest = actions(model, data["frames"]), actions(model, data["rest"])
    shift = shown - at_rest
    prev, label = data["previous"], data["labels"]
    changed = np.any(data["frames"] != data["rest"], axis=(1, 2, 3))

    def corr(a: np.ndarray, b: np.ndarray) -> float | None:
        return float(np.corrcoef(a, b)[0, 1]) if a.std() > 1e-12 and b.std() > 1e-12 else None

    dims = range(label.shape[1])
    return {
        "frames": float(len(shift)),
        "frames_changed": float(changed.mean()),
        "shift_mean_abs": [float(np.abs(shift[:, d]).mean()) for d in dims],
        "expert_std": [float(label[:, d].std()) for d in dims],
        "shift_over_expert_std": [float(np.abs(shift[:, d]).mean() / label[:, d].std()) if label[:, d].std() > 1e-12
                                  else None for d in dims],
        "shift_corr_previous": [corr(shift[:, d], prev[:, d]) for d in dims],
        "corr_expert": [corr(shown[:, d], label[:, d]) for d in dims],
        "corr_expert_at_rest": [corr(at_rest[:, d], label[:, d]) for d in dims],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--unit", action="append", default=[], metavar="LABEL=MODEL.zip", required=True)
    parser.add_argument("--json", required=True)
    args = parser.parse_args(argv)
    from sb3_icvf.algos import IQL

    cfg = load_config(es.SwapConfig, config_path(args.config, parser), args.overrides)
    if cfg.data.obs != "Pixels":
        parser.error("the pupils are a pixel cue: the config's data.obs must be Pixels")
    env = es.make_env(cfg.data)
    data = expert_frames(env, cfg, args.episodes)
    out: dict[str, Any] = {"episodes": args.episodes, "units": {}}
    for item in args.unit:
        label, _, path = item.partition("=")
        if not Path(path).is_file():
            parser.error(f"no model at {path}")
        out["units"][label] = pupil_reliance(IQL.load(path, env=env, device="cpu"), data)
        print(label, json.dumps(out["units"][label]))
    env.close()
    write_json(Path(args.json), out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
