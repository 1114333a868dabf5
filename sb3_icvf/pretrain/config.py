"""The config part of a pre-training method: what every method's config dataclass provides.

A method's config is a ``@dataclass`` that subclasses :class:`PretrainConfig` (which adds ``from_dict``,
``to_dict`` and ``field_names``, no fields) and has at least the fields the trainer reads:

- ``learning_rate: float`` and ``adam_eps: float``: the Adam optimiser;
- ``batch_size: int``: samples per gradient step (per rank in a distributed run);
- ``seed: int``: the network's initialisation and every sampling stream;
- ``augmentation: dict``: image augmentation of training batches (``{}`` for none);
- ``tau: float``: only when the method keeps a Polyak target (``USES_TARGET``);
- ``mixed_precision: str`` (optional, ``"no"`` when absent): ``"bf16"`` runs the loss under bfloat16 autocast.

``to_dict`` is what checkpoints record, and resuming compares configs field by field.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, Self

MIXED_PRECISION = ("no", "bf16")


def check_mixed_precision(value: Any) -> None:
    """A ValueError unless ``value`` is one of :data:`MIXED_PRECISION`."""
    if value not in MIXED_PRECISION:
        raise ValueError(f"unknown mixed_precision {value!r}; valid: {', '.join(MIXED_PRECISION)}")


def coerce_config_numbers(config: Any) -> None:
    """Turn numeric strings (YAML reads ``1e-3`` as one) into a dataclass's float/int fields, naming bad ones."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if f.type in ("float", "int") and not isinstance(value, bool):
            try:
                number = float(value)
                if f.type == "int" and not number.is_integer():
                    raise ValueError
                setattr(config, f.name, number if f.type == "float" else int(number))
            except (TypeError, ValueError):
                raise ValueError(f"config key {f.name!r} must be a {f.type}, got {value!r}") from None


class PretrainConfig:
    """Mixin of a method's config dataclass: building from a dict (unknown keys are errors) and back.

    ``CONFIG_NAME`` names the method in error messages (default: ``METHOD`` when the class has one, else the
    class name without ``Config``).
    """

    CONFIG_NAME: ClassVar[str] = ""

    @classmethod
    def config_name(cls) -> str:
        """The name error messages give this config (``"ICVF"``, ``"vip"``, ...)."""
        return cls.CONFIG_NAME or getattr(cls, "METHOD", "") or cls.__name__.removesuffix("Config")

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> Self:
        """Build a config, naming any unknown key (a typo must not be silently ignored)."""
        unknown = sorted(set(values) - set(cls.field_names()))
        if unknown:
            raise ValueError(f"unknown {cls.config_name()} config keys {unknown}; valid keys: {cls.field_names()}")
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """The fields as plain data (tuple fields as lists), as checkpoints record them."""
        d = dataclasses.asdict(self)  # type: ignore[call-overload]
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


def resolve_config(
    config_class: type, presets: dict[str, dict[str, Any]], owner: str, config: Any = None,
    preset: str | None = None, **kwargs: Any,
) -> Any:
    """The config from a preset, a config object or dict, and overrides (unknown keys are errors).

    ``owner`` (the pretrainer class's name) is what a wrong config type's error names.
    """
    values: dict[str, Any] = {}
    if preset is not None:
        if preset not in presets:
            raise ValueError(f"unknown preset {preset!r}; valid presets: {sorted(presets)}")
        values.update(presets[preset])
    if isinstance(config, config_class):
        values.update(config.to_dict())
    elif dataclasses.is_dataclass(config) and not isinstance(config, type):
        raise TypeError(f"{owner} takes a {config_class.__name__} or a dict, got {type(config).__name__}")
    elif config is not None:
        values.update(config)
    values.update(kwargs)
    return config_class.from_dict(values)


__all__ = ["MIXED_PRECISION", "PretrainConfig", "check_mixed_precision", "coerce_config_numbers", "resolve_config"]
