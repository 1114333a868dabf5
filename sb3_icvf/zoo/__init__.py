"""rl-baselines3-zoo runs of the offline learners: ``python -m sb3_icvf.zoo train --algo iql ...``.

rl_zoo3 (the optional ``zoo`` extra) supports algorithms outside it through its ``ALGOS`` mapping:
:func:`register` adds ``iql`` and ``cql_qrdqn`` (constructors that read our config keys: dataset, passive
dataset, ICVF checkpoint, representation mode, alpha) and imports ``envs`` for the project's env ids, then
rl_zoo3's own ``train``, ``enjoy`` and plotting scripts run unchanged. Offline data comes from an npz path,
a local Minari id or a recipe (:mod:`sb3_icvf.zoo.datasets`), made on first use and cached.
"""

from sb3_icvf.zoo.algos import OUR_KEYS, REPRESENTATION_MODES, ZOO_ALGOS, ZooCQLQRDQN, ZooIQL
from sb3_icvf.zoo.cli import EXTRA_HINT, main, register, require_rl_zoo3
from sb3_icvf.zoo.datasets import (
    CACHE_ENV,
    RECIPES,
    Recipe,
    ZooConfigError,
    ZooDataNotFoundError,
    ZooError,
    load_offline_dataset,
    load_passive_dataset,
    register_recipe,
)

__all__ = [
    "CACHE_ENV",
    "EXTRA_HINT",
    "OUR_KEYS",
    "RECIPES",
    "REPRESENTATION_MODES",
    "ZOO_ALGOS",
    "Recipe",
    "ZooCQLQRDQN",
    "ZooConfigError",
    "ZooDataNotFoundError",
    "ZooError",
    "ZooIQL",
    "load_offline_dataset",
    "load_passive_dataset",
    "main",
    "register",
    "register_recipe",
    "require_rl_zoo3",
]
