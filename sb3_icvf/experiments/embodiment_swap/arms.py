"""The embodiment swap's names and arms: the bodies, the modes and placements of phi, the offline learners,
and the arm registry (:data:`ARMS`; :func:`register_arm` adds one)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sb3_icvf.experiments.framework.arms import ArmRegistry
from sb3_icvf.experiments.framework.config import SET_BY_EXPERIMENT

TASK = "gripper"
TARGET = "Gripper"
EMBODIMENTS = ("Gripper", "Shortstick", "Mediumstick", "Longstick")
MODES = ("frozen", "finetuned", "regularised")
#: where phi goes: "v_only" (V's encoder), "shared" (one encoder for the whole learner, the actor reading it
#: detached), "each" (every network's own encoder starts from phi and is trained by that network's loss),
#: "critic" (IQL's V and Q share one encoder, phi's, trained by both losses; the actor has its own, a copy of phi)
PLACEMENTS = ("v_only", "shared", "each", "critic")
#: what ``downstream.arm_settings`` may set per arm; ``raw_state: true`` gives the heads [s, phi(s)] (State only)
ARM_SETTING_KEYS = ("mode", "placement", "alpha", "steps", "raw_state")
LEARNERS = ("iql", "bc", "rlv")
#: the offline learners ``downstream.algo`` names, each with the placements of phi it supports (CQLSAC has no V)
#: (CQLSAC's critic already has one encoder for both Q heads, so its "each" is IQL's "critic")
ALGOS: dict[str, tuple[str, ...]] = {"iql": PLACEMENTS, "cqlsac": ("shared", "each")}
#: learner keywords the experiment sets itself, so ``downstream.cqlsac`` and ``downstream.iql`` may not (the
#: framework's list; the name predates it)
CQLSAC_SET_BY_EXPERIMENT = SET_BY_EXPERIMENT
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

def _check_arm(name: str, spec: ArmSpec) -> None:
    if spec.labelled not in ("subsample", "all", "expert") or spec.learner not in LEARNERS:
        raise ValueError(f"bad arm spec {spec}")
    if spec.learner == "rlv" and not spec.passive:
        raise ValueError(f"arm {name!r}: RLV needs passive frames to relabel (passive=None)")


ARMS: ArmRegistry = ArmRegistry({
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
}, _check_arm)
#: Add an arm (e.g. a comparison method) that configs can then name in ``arms``.
register_arm = ARMS.register


def pretrains(arm: str) -> bool:
    """Whether the arm learns a representation from its passive frames (RLV uses them as data instead)."""
    return bool(ARMS[arm].passive) and ARMS[arm].learner != "rlv"


def unit_algo(cfg: Any, arm: str) -> str:
    """The algorithm that trains ``arm``'s unit (``cfg``: the downstream section): ``downstream.algo``, except
    behaviour cloning (IQL's actor)."""
    return "iql" if ARMS[arm].learner == "bc" else cfg.algo


def arm_setting(cfg: Any, arm: str) -> dict[str, Any]:
    """The arm's settings over the downstream section ``cfg``'s defaults (a comparison method's alpha: the
    paper's XMagical one)."""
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


__all__ = [
    "ALGOS", "ARMS", "ARM_SETTING_KEYS", "ArmSpec", "CQLSAC_SET_BY_EXPERIMENT", "DATA_SEED_STRIDE", "EMBODIMENTS",
    "LEARNERS", "MODES", "PLACEMENTS", "TARGET", "TASK", "arm_setting", "pretrains", "register_arm", "unit_algo"
]
