"""Names of the SweepToTop configurations and their Gymnasium ids (no physics imports here)."""

from __future__ import annotations

import itertools

import gymnasium

TASK = "SweepToTop"
EMBODIMENT_NAMES: tuple[str, ...] = ("Gripper", "Shortstick", "Mediumstick", "Longstick")
OBS_TYPES: tuple[str, ...] = ("Pixels", "State")
VIEW_MODES: tuple[str, ...] = ("Allo", "Ego")
VARIANTS: tuple[str, ...] = ("Demo", "TestLayout", "TestShape", "TestColor", "TestDynamics", "TestAll")
#: State-vector layouts: "native" (16 floats for the sticks, 17 for the Gripper) or "shared" (17 for every body).
STATE_LAYOUTS: tuple[str, ...] = ("native", "shared")
VERSION = "v0"
#: Episode length per embodiment (x-magical halves it for the Longstick, which needs little time).
EPISODE_STEPS: dict[str, int] = {"Gripper": 100, "Shortstick": 100, "Mediumstick": 100, "Longstick": 50}
ENTRY_POINT = "envs.sweep.env:SweepToTopEnv"


def env_id(embodiment: str, obs_type: str, view_mode: str, variant: str) -> str:
    """x-magical's id scheme, e.g. `SweepToTop-Gripper-Pixels-Allo-Demo-v0`."""
    return "-".join((TASK, embodiment, obs_type, view_mode, variant, VERSION))


#: Every registered id -> the constructor kwargs it stands for.
ENV_IDS: dict[str, dict[str, str]] = {
    env_id(e, o, v, var): {"embodiment": e, "obs_type": o, "view_mode": v, "variant": var}
    for e, o, v, var in itertools.product(EMBODIMENT_NAMES, OBS_TYPES, VIEW_MODES, VARIANTS)
}


def register_envs() -> None:
    """Register every id (idempotent); the time limit is Gymnasium's TimeLimit from the spec."""
    for name, kwargs in ENV_IDS.items():
        if name in gymnasium.registry:
            continue
        gymnasium.register(
            id=name,
            entry_point=ENTRY_POINT,
            max_episode_steps=EPISODE_STEPS[kwargs["embodiment"]],
            # The spec's TimeLimit truncates (so `gym.make(id, max_episode_steps=N)` works); the class's own
            # limit is switched off to leave a single source of truncation.
            kwargs={**kwargs, "max_episode_steps": None},
        )
