"""x-magical's SweepToTop rebuilt on pymunk 7 and Gymnasium 1.x; importing this registers its ids.

Ids follow x-magical: `SweepToTop-{Gripper|Shortstick|Mediumstick|Longstick}-{Pixels|State}-{Allo|Ego}-
{Demo|TestLayout|TestShape|TestColor|TestDynamics|TestAll}-v0` (see `ENV_IDS`). Registration needs no
physics; the classes (which need pymunk and OpenCV, the `sweep` extra) load on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

from envs.sweep.ids import (
    EMBODIMENT_NAMES,
    ENV_IDS,
    EPISODE_STEPS,
    OBS_TYPES,
    STATE_LAYOUTS,
    VARIANTS,
    VIEW_MODES,
    env_id,
    register_envs,
)

register_envs()

_LAZY = {
    "SweepToTopEnv": "envs.sweep.env",
    "sample_layout": "envs.sweep.env",
    "World": "envs.sweep.world",
    "Scene": "envs.sweep.render",
    "Layer": "envs.sweep.render",
    "Geometry": "envs.sweep.render",
    "Part": "envs.sweep.render",
    "render_scene": "envs.sweep.render",
    "EMBODIMENTS": "envs.sweep.embodiments",
    "Embodiment": "envs.sweep.embodiments",
    "Gripper": "envs.sweep.embodiments",
    "Shortstick": "envs.sweep.embodiments",
    "Mediumstick": "envs.sweep.embodiments",
    "Longstick": "envs.sweep.embodiments",
    "Arena": "envs.sweep.entities",
    "Debris": "envs.sweep.entities",
    "GoalZone": "envs.sweep.entities",
    "PhysicsParams": "envs.sweep.entities",
}


def __getattr__(name: str) -> Any:
    """Load the physics-backed classes on first access, so `import envs` works without pymunk."""
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "EMBODIMENT_NAMES",
    "ENV_IDS",
    "EPISODE_STEPS",
    "OBS_TYPES",
    "STATE_LAYOUTS",
    "VARIANTS",
    "VIEW_MODES",
    "env_id",
    "register_envs",
    *_LAZY,
]
