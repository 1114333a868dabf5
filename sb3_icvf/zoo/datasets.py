"""Datasets of zoo runs: an npz path, a local Minari id or one of the project's data recipes, cached.

A recipe is named ``recipe:NAME`` in a zoo config, optionally with parameters
(``recipe:sweep/gripper-state-mixed?expert=5&noisy=10``, or the mapping form
``{recipe: sweep/gripper-state-mixed, expert: 5}``). It is collected on first use and cached as an npz under
``$SB3_ICVF_DATA`` (default ``~/.cache/sb3-icvf/zoo-data``), one file per recipe version and parameter set,
written atomically so concurrent runs never read a partial file.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import parse_qsl

import yaml

CACHE_ENV = "SB3_ICVF_DATA"
RECIPE_PREFIX = "recipe:"


class ZooError(Exception):
    """Base of the errors a zoo command reports as one line (bad config, missing data, missing extra)."""


class ZooConfigError(ZooError, ValueError):
    """A zoo config or command line names something invalid."""


class ZooDataNotFoundError(ZooError, FileNotFoundError):
    """A dataset or checkpoint that a zoo config names does not exist."""


def cache_dir() -> Path:
    """Where recipe datasets are cached: ``$SB3_ICVF_DATA`` or ``~/.cache/sb3-icvf/zoo-data``."""
    root = os.environ.get(CACHE_ENV)
    return Path(root).expanduser() if root else Path.home() / ".cache" / "sb3-icvf" / "zoo-data"


@dataclass(frozen=True)
class Recipe:
    """A named, parameterised way of making an offline dataset for one env id."""

    name: str
    env_id: str
    description: str
    build: Callable[..., Any]  # build(**params) -> OfflineDataset
    params: Mapping[str, Any] = field(default_factory=dict)  # parameter -> default (its type is the parameter's)
    version: int = 1  # bump when ``build`` changes what it makes, so old cache files are not reused

    def resolve_params(self, given: Mapping[str, Any]) -> dict[str, Any]:
        """The defaults overridden by ``given``, each coerced to its default's type; unknown names raise."""
        unknown = sorted(set(given) - set(self.params))
        if unknown:
            raise ZooConfigError(
                f"unknown parameter(s) {unknown} of recipe {self.name!r}; valid: {sorted(self.params)}"
            )
        out = dict(self.params)
        for key, value in given.items():
            kind = type(self.params[key])
            try:
                number = float(value) if kind in (int, float) else None
                if kind is int and (isinstance(value, bool) or not float(number).is_integer()):
                    raise ValueError
                out[key] = kind(number) if number is not None else kind(value)
            except (TypeError, ValueError):
                raise ZooConfigError(
                    f"recipe {self.name!r} parameter {key!r} must be a {kind.__name__}, got {value!r}"
                ) from None
        return out

    def cache_path(self, params: Mapping[str, Any]) -> Path:
        """The cache file of this recipe with ``params`` (a hash of name, version and parameters)."""
        key = json.dumps({"recipe": self.name, "version": self.version, **params}, sort_keys=True)
        digest = hashlib.sha1(key.encode()).hexdigest()[:12]
        return cache_dir() / f"{self.name.replace('/', '__')}-v{self.version}-{digest}.npz"


RECIPES: dict[str, Recipe] = {}


def register_recipe(recipe: Recipe) -> Recipe:
    """Add ``recipe`` to :data:`RECIPES` (a name may be registered once)."""
    if recipe.name in RECIPES:
        raise ValueError(f"recipe {recipe.name!r} is already registered")
    RECIPES[recipe.name] = recipe
    return recipe


# ----------------------------------------------------------------------------- the project's recipes
def _sweep_env(embodiment: str) -> str:
    """The registered id of ``embodiment``'s State / Allo / TestLayout SweepToTop (without importing envs)."""
    return f"SweepToTop-{embodiment}-State-Allo-TestLayout-v0"


def _sweep_episodes(embodiment: str, policy: str, episodes: int, seed: int, **noise: float) -> tuple[list, dict, Any]:
    """Episodes of one SweepToTop policy (State, Allo, TestLayout), their metadata and the (closed) env."""
    from sb3_icvf.collect import SweepCollectConfig, collect_sweep_episodes

    cfg = SweepCollectConfig(embodiment=embodiment, obs="State", policy=policy, episodes=episodes, seed=seed, **noise)
    eps, meta, env = collect_sweep_episodes(cfg)
    env.close()
    return eps, meta, env


def _sweep_single(embodiment: str, policy: str) -> Callable[..., Any]:
    def build(episodes: int, seed: int, **noise: float) -> Any:
        from sb3_icvf.collect import episodes_to_offline

        eps, meta, env = _sweep_episodes(embodiment, policy, episodes, seed, **noise)
        return episodes_to_offline(eps, env.action_space, meta)

    return build


def _sweep_mixed(embodiment: str) -> Callable[..., Any]:
    def build(expert: int, noisy: int, seed: int, noise_std: float, pause_prob: float) -> Any:
        """``expert`` expert then ``noisy`` noisy episodes (reset seeds ``seed ..`` then ``seed + expert ..``)."""
        from sb3_icvf.collect import episodes_to_offline
        from sb3_icvf.data import OfflineDataset

        parts = []
        if expert > 0:
            parts.append(("expert", *_sweep_episodes(embodiment, "expert", expert, seed)))
        if noisy > 0:
            noise = {"noise_std": noise_std, "pause_prob": pause_prob}
            parts.append(("noisy", *_sweep_episodes(embodiment, "noisy", noisy, seed + expert, **noise)))
        if not parts:
            raise ZooConfigError("recipe needs expert > 0 or noisy > 0 episodes")
        concatenate = getattr(OfflineDataset, "concatenate", None)
        if concatenate is None:  # an older OfflineDataset: join the episodes before building one dataset
            episodes = [ep for _, eps, _, _ in parts for ep in eps]
            meta = {"parts": [{"name": name, "metadata": m} for name, _, m, _ in parts]}
            return episodes_to_offline(episodes, parts[0][3].action_space, meta)
        datasets = [episodes_to_offline(eps, env.action_space, meta) for _, eps, meta, env in parts]
        return concatenate(datasets, names=[name for name, *_ in parts])

    return build


def _scripted(env_id: str, controller: str) -> Callable[..., Any]:
    def build(transitions: int, seed: int, **kwargs: float) -> Any:
        """The scripted behaviour of the offline sanity checks (epsilon-random or noisy controller)."""
        from sb3_icvf.experiments import offline_sanity

        policy = getattr(offline_sanity, controller)(**kwargs)
        dataset, _ = offline_sanity.collect(env_id, policy, transitions, seed)
        return dataset

    return build


def _register_project_recipes() -> None:
    noise = {"noise_std": 0.3, "pause_prob": 0.1}
    for embodiment in ("Gripper", "Shortstick", "Mediumstick", "Longstick"):
        low = embodiment.lower()
        env = _sweep_env(embodiment)
        register_recipe(
            Recipe(
                f"sweep/{low}-state-mixed",
                env,
                f"expert then noisy-expert episodes of {env}",
                _sweep_mixed(embodiment),
                {"expert": 30, "noisy": 60, "seed": 0, **noise},
            )
        )
        for policy in ("expert", "noisy", "random"):
            register_recipe(
                Recipe(
                    f"sweep/{low}-state-{policy}",
                    env,
                    f"{policy}-policy episodes of {env}",
                    _sweep_single(embodiment, policy),
                    {"episodes": 60, "seed": 0, **(noise if policy == "noisy" else {})},
                )
            )
    register_recipe(
        Recipe(
            "cartpole/scripted",
            "CartPole-v1",
            "a linear balancing controller acting uniformly at random with probability epsilon",
            _scripted("CartPole-v1", "cartpole_controller"),
            {"transitions": 20_000, "seed": 0, "epsilon": 0.4},
        )
    )
    register_recipe(
        Recipe(
            "pendulum/scripted",
            "Pendulum-v1",
            "an energy-pumping swing-up with a PD stabiliser and Gaussian torque noise",
            _scripted("Pendulum-v1", "pendulum_controller"),
            {"transitions": 20_000, "seed": 0, "noise": 2.5},
        )
    )


_register_project_recipes()


# ----------------------------------------------------------------------------- dataset specs
@dataclass(frozen=True)
class DataSpec:
    """A parsed dataset entry: ``kind`` is "recipe", "npz" or "minari"."""

    kind: str
    target: str  # recipe name, file path or Minari id / directory
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def recipe(self) -> Recipe | None:
        return RECIPES[self.target] if self.kind == "recipe" else None


def _recipe_spec(name: str, params: Mapping[str, Any], key: str) -> DataSpec:
    name = name.strip()
    if name not in RECIPES:
        raise ZooConfigError(f"{key}: unknown recipe {name!r}; valid recipes: {sorted(RECIPES)}")
    return DataSpec("recipe", name, RECIPES[name].resolve_params(params))


def parse_data_spec(value: Any, key: str = "dataset") -> DataSpec:
    """Parse and check (without building anything) a config's dataset entry; errors name ``key``."""
    if isinstance(value, Mapping):
        value = dict(value)
        if "recipe" not in value:
            raise ZooConfigError(f"{key}: a mapping must name a recipe ({{recipe: NAME, param: value}}), got {value}")
        return _recipe_spec(str(value.pop("recipe")), value, key)
    if not isinstance(value, str | os.PathLike) or not str(value).strip():
        raise ZooConfigError(
            f"{key} must be an npz path, a Minari dataset id or recipe:NAME, got {value!r}; valid recipes: "
            f"{sorted(RECIPES)}"
        )
    text = str(value).strip()
    if text.startswith(RECIPE_PREFIX):
        name, _, query = text[len(RECIPE_PREFIX) :].partition("?")
        try:
            pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=bool(query))
        except ValueError:
            raise ZooConfigError(f"{key}: recipe parameters must read ?name=value&name=value, got {text!r}") from None
        params = {k: yaml.safe_load(v) for k, v in pairs}
        return _recipe_spec(name, params, key)
    path = Path(text).expanduser()
    if path.suffix == ".npz":
        if not path.is_file():
            raise ZooDataNotFoundError(
                f"{key}: dataset file {text} not found (relative paths are read from {Path.cwd()}); give an "
                f"existing npz, a local Minari dataset id or recipe:NAME (valid recipes: {sorted(RECIPES)})"
            )
        return DataSpec("npz", str(path))
    return DataSpec("minari", text)


def _open_minari_checked(spec: DataSpec, key: str, reader: Callable[[str], Any]) -> Any:
    try:
        return reader(spec.target)
    except FileNotFoundError as e:
        raise ZooDataNotFoundError(
            f"{key}: {spec.target!r} is neither an npz file, a recipe (recipe:NAME; valid: {sorted(RECIPES)}) "
            f"nor a local Minari dataset ({e})"
        ) from e


def build_recipe(recipe: Recipe, params: Mapping[str, Any], *, verbose: int = 1) -> Path:
    """The cache file of ``recipe`` with ``params``, collected and written (atomically) when missing."""
    path = recipe.cache_path(params)
    if not path.is_file():
        if verbose:
            print(f"Making dataset recipe:{recipe.name} {dict(params)} (first use) -> {path}")
        dataset = recipe.build(**params)
        dataset.metadata.update(recipe=recipe.name, recipe_version=recipe.version, recipe_params=dict(params))
        dataset.save_npz(path)
    return path


def _load(cls: Any, value: Any, key: str, verbose: int) -> Any:
    """``cls`` (OfflineDataset or PassiveDataset) read from what a config entry names."""
    spec = parse_data_spec(value, key)
    if spec.kind == "recipe":
        return cls.from_npz(build_recipe(RECIPES[spec.target], spec.params, verbose=verbose))
    if spec.kind == "npz":
        return cls.from_npz(spec.target)
    return _open_minari_checked(spec, key, cls.from_minari)


def load_offline_dataset(value: Any, key: str = "dataset", *, verbose: int = 1) -> Any:
    """The :class:`~sb3_icvf.data.OfflineDataset` a config entry names (a recipe is made on first use)."""
    from sb3_icvf.data import OfflineDataset

    return _load(OfflineDataset, value, key, verbose)


def load_passive_dataset(value: Any, key: str = "passive_dataset", *, verbose: int = 1) -> Any:
    """The :class:`~sb3_icvf.data.PassiveDataset` a config entry names (observations only)."""
    from sb3_icvf.data import PassiveDataset

    return _load(PassiveDataset, value, key, verbose)


def describe_recipes() -> str:
    """One line per recipe: name, env id, defaults and description."""
    lines = []
    for name in sorted(RECIPES):
        r = RECIPES[name]
        params = " ".join(f"{k}={v}" for k, v in r.params.items())
        lines.append(f"recipe:{name}  [{r.env_id}]  {params}\n    {r.description}")
    return "\n".join(lines)


__all__ = [
    "CACHE_ENV",
    "RECIPES",
    "DataSpec",
    "Recipe",
    "ZooConfigError",
    "ZooDataNotFoundError",
    "ZooError",
    "build_recipe",
    "cache_dir",
    "describe_recipes",
    "load_offline_dataset",
    "load_passive_dataset",
    "parse_data_spec",
    "register_recipe",
]
