"""The Atari experiment's names and arms: the modes, the data an arm learns from, the learners, the
pre-training settings every method shares here, and the arm registry (:data:`ARMS`; :func:`register_arm`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sb3_icvf.experiments.framework.arms import ArmRegistry

MODES = ("frozen", "finetuned", "regularised")
LABELS = ("labelled", "oracle", "rlv")
LEARNERS = ("cql", "bc")
#: CQLQRDQN keywords that make it behaviour cloning (the CQL term is the cross-entropy under softmax(Q))
BC_KWARGS: dict[str, float] = {"td_weight": 0.0, "cql_alpha": 1.0}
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


def _check_arm(name: str, spec: ArmSpec) -> None:
    if spec.data not in LABELS or (spec.mode is not None and spec.mode not in MODES) or spec.learner not in LEARNERS:
        raise ValueError(f"bad arm spec {spec}: data must be one of {LABELS}, mode one of {MODES} or None, "
                         f"learner one of {LEARNERS}")


ARMS: ArmRegistry = ArmRegistry({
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
}, _check_arm)
#: Add an arm that configs can then name in ``arms``.
register_arm = ARMS.register


def method_of(arm: str) -> str:
    """The arm's pretrainer method (the randomly initialised arms use the ICVF's network)."""
    return ARMS[arm].method or "icvf"



def arm_setting(cfg: Any, arm: str) -> dict[str, Any]:
    """The arm's mode, alpha and steps: its ``arm_settings`` over its spec and the section's defaults."""
    from sb3_icvf.methods import PAPER_ALPHA

    spec, over = ARMS[arm], cfg.arm_settings.get(arm, {})
    method = spec.method
    alpha = cfg.alpha if method in (None, "icvf") else PAPER_ALPHA[method]["atari"]
    mode = over.get("mode", spec.mode or cfg.mode)
    if method is None and mode == "regularised":
        raise ValueError(f"arm {arm!r} has no pre-training to regularise towards: use mode frozen or finetuned")
    return {"mode": mode, "alpha": float(over.get("alpha", alpha)), "steps": int(over.get("steps", cfg.steps))}


__all__ = [
    "ARMS", "ArmSpec", "BC_KWARGS", "ICVF_PRETRAIN", "LABELS", "LEARNERS", "MODES", "SHARED_PRETRAIN",
    "arm_setting", "method_of", "register_arm"
]
