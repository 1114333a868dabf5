"""The maze experiment's names and arms: the datasets (a body, a maze, a collection kind), the evaluation's
start and goal cells and episode lengths, and the arm registry (:data:`ARMS`; :func:`register_arm` adds one)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sb3_icvf.experiments.framework.arms import ArmRegistry

MODES = ("frozen", "finetuned", "regularised")
PLACEMENTS = ("v_only", "shared")


@dataclass(frozen=True)
class MazeTask:
    """A dataset name's body, maze and (AntMaze) collection kind."""

    body: str
    maze: str
    kind: str | None = None


#: Dataset names (D4RL's spelling without the version) -> what collect makes for them.
TASKS: dict[str, MazeTask] = {
    **{f"antmaze-{m.lower()}-{k}": MazeTask("ant", m, k) for m in ("UMaze", "Medium", "Large") for k in ("play", "diverse")},
    **{f"pointmaze-{m.lower()}": MazeTask("point", m) for m in ("UMaze", "Medium", "Large")},
}
#: The evaluation start cell (D4RL's ``r`` cell) and goal cells (D4RL's antmaze goals in gymnasium-robotics'
#: maps: the corner the paper calls top-right, which gymnasium-robotics draws bottom-right).
START_CELL: tuple[int, int] = (1, 1)
GOAL_CELLS: dict[str, tuple[int, int]] = {"UMaze": (3, 3), "Medium": (6, 6), "Large": (7, 9)}
#: Evaluation episode lengths: D4RL's (antmaze 700 / 1000; maze2d 300 / 600 / 800).
EPISODE_STEPS: dict[str, dict[str, int]] = {
    "ant": {"UMaze": 700, "Medium": 1000, "Large": 1000},
    "point": {"UMaze": 300, "Medium": 600, "Large": 800},
}


@dataclass(frozen=True)
class ArmSpec:
    """One arm: the representation it pre-trains (ICVF config overrides; None: none) and its labels."""

    representation: dict | None  # overrides of the method's config (e.g. {"variant": "no_intent"}); None: none
    #: "subsample" (downstream.transitions of whole episodes), "all", or "rlv" (the subsample plus every
    #: frame of the dataset with actions from RLV's inverse model fitted on the subsample)
    labelled: str = "subsample"
    description: str = ""
    method: str = "icvf"  # the pretrainer (sb3_icvf.methods.METHODS): icvf, vip, cpc, curl, apv


def _check_arm(name: str, spec: ArmSpec) -> None:
    if spec.labelled not in ("subsample", "all", "rlv"):
        raise ValueError(f"bad arm spec {spec}: labelled must be 'subsample', 'all' or 'rlv'")


ARMS: ArmRegistry = ArmRegistry({
    "none": ArmSpec(None, description="IQL from scratch on the labelled subsample"),
    "icvf": ArmSpec({}, description="ICVF (multilinear, many intents) pre-trained on the passive frames"),
    "icvf_no_intent": ArmSpec({"variant": "no_intent"}, description="single-intent ablation (the behaviour's own value)"),
    "icvf_monolithic": ArmSpec({"variant": "monolithic"}, description="V = f(phi(s), s+, z) ablation"),
    "oracle": ArmSpec(None, labelled="all", description="IQL on every transition of the dataset, with labels"),
    # the representation-dimension ablation (the paper's d in {4, 32, 256, 2048}; "icvf" is d = 256)
    **{f"icvf_d{d}": ArmSpec({"hidden_dims": [256, d]}, description=f"ICVF with d = {d}") for d in (4, 32, 2048)},
    # the paper's comparison methods, pre-trained on the same passive frames
    **{m: ArmSpec({}, method=m, description=f"{m} representation") for m in ("vip", "cpc", "curl", "apv")},
    # RLV: no representation; the passive frames join the labelled subsample with inferred actions
    "rlv": ArmSpec(None, labelled="rlv", description="IQL on the subsample plus every frame labelled by RLV"),
}, _check_arm)
#: Add an arm (e.g. a comparison method) that configs can then name in ``arms``.
register_arm = ARMS.register


def arm_setting(cfg: Any, arm: str, maze: str | None = None) -> dict[str, Any]:
    """The arm's mode, placement, alpha and steps on ``maze``: its ``arm_settings`` over the maze's
    ``maze_steps`` over the section's defaults (a comparison method's alpha defaults to the paper's AntMaze
    value for it)."""
    from sb3_icvf.methods import PAPER_ALPHA

    over = cfg.arm_settings.get(arm, {})
    method = ARMS[arm].method
    alpha = cfg.alpha if method == "icvf" else PAPER_ALPHA[method]["antmaze"]
    steps = over.get("steps", cfg.maze_steps.get(maze, cfg.steps) if maze is not None else cfg.steps)
    return {"mode": over.get("mode", cfg.mode), "placement": over.get("placement", cfg.placement),
            "alpha": float(over.get("alpha", alpha)), "steps": int(steps)}


__all__ = [
    "ARMS", "ArmSpec", "EPISODE_STEPS", "GOAL_CELLS", "MODES", "MazeTask", "PLACEMENTS", "START_CELL", "TASKS",
    "arm_setting", "register_arm"
]
