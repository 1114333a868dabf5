"""What a policy that ignores the frames scores: the swap's evaluation (the same episodes and seeds) of
constant actions, and of finished units beside their own mean action held constant. A learner whose score
its constant twin matches has learned one action, not a policy; the best constant action is the floor a
comparison's oracle must clear before its margin over ``none`` means anything.

Usage: ``python constant_floor.py --config CONFIG [--set KEY=VALUE ...] [--speeds 0.25 0.5 1] [--turns 0]
[--grip -1] [--unit LABEL=MODEL.zip ...] --json OUT.json``. Prints one line per evaluation and writes the
rows and the best constant action to ``OUT.json``.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from sb3_icvf.data.io import write_json
from sb3_icvf.experiments import embodiment_swap as es
from sb3_icvf.experiments.framework.config import load_config
from sb3_icvf.experiments.probes import config_path


class Constant:
    """A stand-in model that plays one action in every frame."""

    def __init__(self, action: np.ndarray) -> None:
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        return np.repeat(self.action[None], len(obs), axis=0), None


class Recording:
    """A model's predictions, kept, so its actions over the evaluation can be summarised."""

    def __init__(self, model: Any) -> None:
        self.model, self.actions = model, []

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, Any]:
        actions, state = self.model.predict(obs, deterministic=deterministic)
        self.actions.append(np.array(actions))
        return actions, state


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--speeds", type=float, nargs="*", default=[0.25, 0.5, 0.75, 1.0])
    parser.add_argument("--turns", type=float, nargs="*", default=[0.0])
    parser.add_argument("--grip", type=float, nargs="*", default=[-1.0])
    parser.add_argument("--unit", action="append", default=[], metavar="LABEL=MODEL.zip")
    parser.add_argument("--json", required=True)
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    cfg = load_config(es.SwapConfig, config_path(args.config, parser), args.overrides)  # a path or a config name
    rows: list[dict[str, Any]] = []

    def record(label: str, score: tuple[float, float], **extra: Any) -> None:
        rows.append({"label": label, "eval_score": score[0], "eval_score_std": score[1], **extra})
        print(json.dumps(rows[-1]), flush=True)

    for action in itertools.product(args.speeds, args.turns, args.grip):
        record("constant", es.evaluate(Constant(np.array(action)), cfg), action=list(action))
    for item in args.unit:
        label, _, path = item.partition("=")
        if not Path(path).is_file():
            raise FileNotFoundError(f"--unit {label}: no model at {path}")
        from sb3_icvf.algos import CQLSAC, IQL

        model = (CQLSAC if "cqlsac" in Path(path).parent.name else IQL).load(path, device="cpu")
        seen = Recording(model)
        score = es.evaluate(seen, cfg)
        played = np.concatenate(seen.actions)
        record(label, score, action_std=played.std(0).tolist(), mean_action=played.mean(0).tolist())
        record(f"{label} (its mean action, held)", es.evaluate(Constant(played.mean(0)), cfg),
               action=played.mean(0).tolist())
    constants = [r for r in rows if r["label"] == "constant"]
    best = max(constants, key=lambda r: r["eval_score"]) if constants else None
    write_json(Path(args.json), {"config": args.config, "overrides": args.overrides, "rows": rows,
                                 "best_constant": best})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
