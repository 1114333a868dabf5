"""Config sections: dataclasses read from nested dicts (unknown keys are errors at every level), the one
``--set`` parser (:func:`apply_overrides`), :func:`load_config` (a YAML file plus overrides), and the
``pretrain`` section the experiments share (:class:`PretrainConfig`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, TypeVar

T = TypeVar("T")

#: how ``--set`` values are written, for error messages
SET_SYNTAX = "KEY=VALUE, the value in YAML (e.g. seeds=[0,1] or pretrain.icvf.hidden_dims=[64,64])"


def check_keys(values: dict[str, Any], cls: type, where: str) -> None:
    """A ValueError naming keys of ``values`` that are not fields of the dataclass ``cls``."""
    valid = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(values) - set(valid))
    if unknown:
        raise ValueError(f"unknown {where} keys {unknown}; valid keys: {valid}")


def choice(value: str, valid: Sequence[str], what: str) -> str:
    """``value`` if it is one of ``valid``, else a ValueError listing them."""
    if value not in valid:
        raise ValueError(f"unknown {what} {value!r}; valid: {', '.join(valid)}")
    return value


def apply_overrides(values: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Set ``a.b=value`` entries (values parsed as YAML) in a nested config dict; unknown keys fail later,
    when the config is built. A malformed entry is a ValueError naming it and showing the syntax."""
    import yaml

    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set needs {SET_SYNTAX}; got {item!r}")
        *parents, leaf = key.split(".")
        node = values
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ValueError(f"--set {key}: {p!r} is not a section")
        try:
            node[leaf] = yaml.safe_load(raw)
        except yaml.YAMLError as err:
            raise ValueError(f"--set {key}: the value {raw!r} is not YAML ({SET_SYNTAX}): {err}") from None
    return values


def sections_from_dict(cls: type, values: dict[str, Any], parts: Mapping[str, type]) -> Any:
    """Build the dataclass ``cls`` from nested dicts, its ``parts`` sections as their own dataclasses."""
    values = dict(values)
    check_keys(values, cls, "experiment config")
    for key, sub in parts.items():
        if key in values:
            section = dict(values[key] or {})
            check_keys(section, sub, key)
            values[key] = sub(**section)
    return cls(**values)


def read_yaml(path: str | Path) -> dict[str, Any]:
    """A YAML config file's mapping (empty for an empty file); FileNotFoundError naming a missing one."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"experiment config {path} does not exist")
    return yaml.safe_load(path.read_text()) or {}


def load_config(cls: type[T], path: str | Path, overrides: Sequence[str] = ()) -> T:
    """The config ``cls`` from the YAML file ``path`` with the ``--set`` ``overrides`` applied."""
    return cls.from_dict(apply_overrides(read_yaml(path), list(overrides)))  # type: ignore[attr-defined]


class Sections:
    """Mixin of an experiment's top-level config dataclass: ``SECTIONS`` names its nested sections."""

    SECTIONS: ClassVar[dict[str, type]] = {}

    @classmethod
    def from_dict(cls: type[T], values: dict[str, Any]) -> T:
        """Build from nested dicts, naming unknown keys at every level."""
        return sections_from_dict(cls, values, cls.SECTIONS)  # type: ignore[attr-defined]

    @classmethod
    def from_yaml(cls: type[T], path: str | Path) -> T:
        return cls.from_dict(read_yaml(path))  # type: ignore[attr-defined]

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)  # type: ignore[call-overload]


def check_arm_settings(arm_settings: dict[str, dict[str, Any]], keys: Sequence[str],
                       choices: Mapping[str, Sequence[str]]) -> None:
    """Per-arm overrides (``downstream.arm_settings``): only ``keys``, and each of ``choices`` one of its values."""
    for arm, over in arm_settings.items():
        bad = sorted(set(over) - set(keys))
        if bad:
            raise ValueError(f"unknown arm_settings keys {bad} for {arm!r}; valid: {', '.join(sorted(keys))}")
        for name, valid in choices.items():
            if name in over:
                choice(over[name], valid, f"{name} of {arm}")


@dataclass
class PretrainConfig:
    """Pre-training settings: a preset, overrides of each method's config, and the step count."""

    preset: str = "state"
    steps: int = 20_000
    icvf: dict = field(default_factory=dict)  # the ICVF's config overrides
    #: the comparison methods' config overrides, by method name (vip, cpc, curl, apv): e.g. {vip: {gamma: 0.98}}
    methods: dict = field(default_factory=dict)
    per_seed: bool = True  # one pre-training per downstream seed (else one run's serves every seed)
    seed: int | None = None  # with per_seed false, the one pre-training's seed (None: the first downstream seed)

    def __post_init__(self) -> None:
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int)):
            raise ValueError(f"pretrain.seed must be an int or null, got {self.seed!r}")
        from sb3_icvf.methods import METHODS

        if not isinstance(self.methods, dict):
            raise ValueError(f"pretrain.methods must map method names to settings, got {self.methods!r}")
        if "icvf" in self.methods:
            raise ValueError("pretrain.methods.icvf: the ICVF's settings go in pretrain.icvf")
        bad = sorted(set(self.methods) - set(METHODS))
        if bad:
            raise ValueError(f"unknown methods {bad} in pretrain.methods; valid: {sorted(set(METHODS) - {'icvf'})}")
        for name, over in [("icvf", self.icvf), *self.methods.items()]:
            if not isinstance(over, dict):
                raise ValueError(f"pretrain settings of {name} must be a mapping, got {over!r}")

    def method_settings(self, method: str) -> dict[str, Any]:
        """The config overrides of ``method``: ``icvf`` for the ICVF, ``methods[method]`` for the others."""
        return dict(self.icvf if method == "icvf" else self.methods.get(method, {}))

    def check_methods(self, used: Any, overrides: Callable[[str], dict[str, Any]] | None = None) -> None:
        """Errors when a config loads, not mid-run: settings a method's config does not take, for every method
        an arm pre-trains with and every method the section names (a subset of arms may leave some unused).
        ``overrides(method)`` gives the full override dict the experiment passes (default: :meth:`method_settings`)."""
        from sb3_icvf.methods import method_class

        named = set(self.methods) | ({"icvf"} if self.icvf else set())
        for method in sorted(set(used) | named):
            try:
                method_class(method).resolve_config((overrides or self.method_settings)(method), preset=self.preset)
            except (TypeError, ValueError) as err:
                raise ValueError(f"pretrain settings of method {method!r}: {err}") from None

    def run_seed(self, seed: int, seeds: list[int]) -> int:
        """The pre-training seed that serves downstream ``seed``: its own, or the one shared run's.

        Name ``seed`` to run a subset of a config's seeds (``--set seeds=[2]``) against the shared checkpoint
        of the whole run; without it, the subset's first seed would pre-train a second one."""
        if self.per_seed:
            return int(seed)
        return int(seeds[0] if self.seed is None else self.seed)

    def run_seeds(self, seeds: list[int]) -> list[int]:
        """The pre-training seeds a run over downstream ``seeds`` needs, in order."""
        return sorted({self.run_seed(s, seeds) for s in seeds})


#: constructor arguments an experiment passes its learner itself: a learner section may not set them
SET_BY_EXPERIMENT = ("policy", "env", "dataset", "passive_dataset", "representation_alpha", "policy_kwargs", "seed",
                     "device", "_init_setup_model")


def check_learner_keywords(section: str, algo_cls: type, kwargs: dict[str, Any], action_space: Any,
                           set_by_experiment: Sequence[str] = SET_BY_EXPERIMENT) -> None:
    """Errors at config load, not mid-run, for a learner's keyword section (e.g. ``downstream.iql``): keywords
    ``algo_cls`` does not take, those the experiment sets itself, and bad values, found by building the learner
    on a stand-in env with ``action_space`` (never stepped; torch's global RNG as it was)."""
    import inspect

    import gymnasium as gym
    import numpy as np
    import torch as th

    if not isinstance(kwargs, dict):
        raise ValueError(f"{section} must be a mapping of keyword arguments, got {kwargs!r}")
    taken = sorted(set(kwargs) & set(set_by_experiment))
    if taken:
        raise ValueError(f"{section} sets {taken}, which the experiment sets itself")
    valid = [n for n in inspect.signature(algo_cls.__init__).parameters if n not in ("self", *set_by_experiment)]
    unknown = sorted(set(kwargs) - set(valid))
    if unknown:
        raise ValueError(f"unknown {section} keys {unknown}: {algo_cls.__name__} does not take them; valid: {valid}")

    class _StandIn(gym.Env):
        observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    _StandIn.action_space = action_space
    with th.random.fork_rng(devices=[]):
        try:
            algo_cls("MlpPolicy", _StandIn(), policy_kwargs={"net_arch": [2]}, device="cpu", **kwargs)
        except (TypeError, ValueError, AssertionError) as err:
            raise ValueError(f"{section} {kwargs}: {err}") from None


__all__ = ["PretrainConfig", "SET_BY_EXPERIMENT", "SET_SYNTAX", "Sections", "apply_overrides", "check_arm_settings",
           "check_keys", "check_learner_keywords",
           "choice", "load_config", "read_yaml", "sections_from_dict"]
