"""The offline learners as rl_zoo3 sees them: constructors that read the zoo config's own keys.

rl_zoo3's ExperimentManager calls ``ALGOS[algo](env=..., tensorboard_log=..., seed=..., verbose=...,
device=..., **hyperparams)`` with every key of the YAML section it does not consume itself. ``ZooIQL`` and
``ZooCQLQRDQN`` take our keys out of those hyperparameters before the learner sees them:

- ``dataset``: npz path, local Minari id or ``recipe:NAME`` (see :mod:`sb3_icvf.zoo.datasets`);
- ``checkpoint``: a pretrained checkpoint (``python -m sb3_icvf.zoo pretrain``) for ``PretrainedFeaturesExtractor``;
- ``representation_mode``: ``frozen`` (default with a checkpoint), ``finetuned`` or ``regularised``
  (finetuned plus ``alpha`` times the ICVF loss on ``passive_dataset``, default: the dataset's own frames);
- ``alpha``: the regulariser's weight (regularised only; default 10, the paper's XMagical value).

The saved zip is a plain IQL / CQLQRDQN model (``IQL.load`` reads it) and holds no dataset, so ``enjoy``
loads it without one.

rl_zoo3's own algorithms (``sac``, ``ppo``, ``dqn``, ``td3``, ``a2c``, ``ddpg``, ``qrdqn``, ``tqc``, ``trpo``,
``crossq``, ``ppo_lstm``) take ``checkpoint`` and ``representation_mode`` (``frozen``, the default, or
``finetuned``) too, in the zoo's usual hyperparameter YAML (or ``-params``): :class:`ZooPretrainedMixin`. Their
zips are plain SB3 models as well (``SAC.load`` reads them without the checkpoint file).
"""

from __future__ import annotations

import contextlib
import inspect
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from sb3_contrib import QRDQN, TQC, TRPO, CrossQ, RecurrentPPO
from stable_baselines3 import A2C, DDPG, DQN, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.monitor import Monitor, ResultsWriter
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

from sb3_icvf.algos import CQLQRDQN, IQL
from sb3_icvf.zoo.datasets import (
    ZooConfigError,
    ZooDataNotFoundError,
    load_offline_dataset,
    load_passive_dataset,
    parse_data_spec,
)

OUR_KEYS: tuple[str, ...] = ("dataset", "passive_dataset", "checkpoint", "representation_mode", "alpha")
REPRESENTATION_MODES: tuple[str, ...] = ("frozen", "finetuned", "regularised")
# what rl_zoo3's own (online) algorithms read: the extractor, frozen or finetuned (no regulariser)
ONLINE_KEYS: tuple[str, ...] = ("checkpoint", "representation_mode")
ONLINE_MODES: tuple[str, ...] = ("frozen", "finetuned")
DEFAULT_ALPHA = 10.0
# keys of a YAML section that rl_zoo3's ExperimentManager consumes before the algorithm is built
ZOO_KEYS: tuple[str, ...] = (
    "n_timesteps",
    "n_envs",
    "env_kwargs",
    "env_wrapper",
    "vec_env_wrapper",
    "frame_stack",
    "monitor_kwargs",
    "callback",
)
# constructor arguments rl_zoo3 passes from its command line (--seed, --device, -tb, --verbose), not the YAML
GIVEN_BY_ZOO: tuple[str, ...] = ("env", "tensorboard_log", "verbose", "seed", "device")
# algorithm parameters nobody sets here: fixed by the offline learners or derived from our keys
_FIXED: frozenset[str] = frozenset(
    {"self", "_init_setup_model", "representation_alpha", "passive_dataset", *IQL.OFFLINE_KWARGS}
    | {"replay_buffer_class", "replay_buffer_kwargs", "optimize_memory_usage", "exploration_initial_eps"}
    | {"exploration_final_eps", "exploration_fraction", "n_steps"}
)


def constructor_keys(cls: type) -> set[str]:
    """Every named constructor parameter of ``cls`` (following ``**kwargs`` up the MRO, past the zoo classes)."""
    keys: set[str] = set()
    for klass in cls.__mro__:
        if "__init__" not in vars(klass) or klass.__module__.startswith(__name__):
            continue
        params = inspect.signature(klass.__init__).parameters.values()
        keys |= {p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            break
    return keys


def algorithm_keys(cls: type) -> list[str]:
    """Constructor parameters of ``cls`` a zoo config may set (following ``**kwargs`` up the MRO)."""
    return sorted(constructor_keys(cls) - _FIXED - set(GIVEN_BY_ZOO) - set(OUR_KEYS))


def check_section_keys(learner: type, hyperparams: Mapping[str, Any], where: str = "the zoo config") -> None:
    """Raise ZooConfigError naming every key of a YAML section that neither rl_zoo3, ``learner`` nor we read."""
    valid = algorithm_keys(learner)
    unknown = sorted(set(hyperparams) - set(valid) - set(ZOO_KEYS) - set(OUR_KEYS))
    by_flag = sorted(set(hyperparams) & set(GIVEN_BY_ZOO))
    if by_flag:
        raise ZooConfigError(f"{where}: {by_flag} come from rl_zoo3's command line (--seed, --device, -tb, --verbose), not the YAML")
    if "normalize" in hyperparams:
        raise ZooConfigError(
            f"{where}: normalize is not supported for offline learners (the training env is never stepped, so "
            "VecNormalize statistics would never match the dataset)"
        )
    if int(hyperparams.get("n_envs", 1)) != 1:
        raise ZooConfigError(f"{where}: n_envs must be 1 for offline learners (the env only gives spaces and evaluation)")
    if unknown:
        raise ZooConfigError(
            f"{where}: unknown key(s) {unknown} for {learner.__name__}; valid keys: {valid} (the algorithm), "
            f"{list(OUR_KEYS)} (sb3-icvf) and {list(ZOO_KEYS)} (rl_zoo3)"
        )
    if "policy" not in hyperparams:
        raise ZooConfigError(f"{where}: a policy: key is needed (e.g. MlpPolicy)")
    if "dataset" not in hyperparams:
        raise ZooConfigError(f"{where}: {learner.__name__} is offline and needs a dataset: key (npz path, Minari id or recipe:NAME)")
    parse_data_spec(hyperparams["dataset"], f"{where}: dataset")
    if hyperparams.get("passive_dataset") is not None:
        parse_data_spec(hyperparams["passive_dataset"], f"{where}: passive_dataset")
    representation_settings(
        hyperparams.get("checkpoint"), hyperparams.get("representation_mode"), hyperparams.get("alpha"),
        hyperparams.get("passive_dataset"), dict(_policy_kwargs(hyperparams.get("policy_kwargs"))), where, check_files=False,
    )


def _policy_kwargs(value: Any) -> Mapping[str, Any]:
    """policy_kwargs as a mapping (rl_zoo3 evaluates the string form before the algorithm sees it)."""
    if value is None or isinstance(value, str):  # a string is checked by rl_zoo3's own eval later
        return {}
    return value


def representation_settings(
    checkpoint: Any,
    mode: Any,
    alpha: Any,
    passive_dataset: Any,
    policy_kwargs: dict[str, Any],
    where: str = "the zoo config",
    *,
    check_files: bool = True,
) -> tuple[dict[str, Any], float]:
    """policy_kwargs with the ICVF extractor our keys ask for, and the learner's ``representation_alpha``."""
    if checkpoint is None:
        given = [k for k, v in (("representation_mode", mode), ("alpha", alpha), ("passive_dataset", passive_dataset)) if v is not None]
        if given:
            raise ZooConfigError(f"{where}: {given} need a checkpoint: (an ICVF checkpoint for the features extractor)")
        return policy_kwargs, 0.0
    mode = "frozen" if mode is None else str(mode).lower().replace("regularized", "regularised")
    if mode not in REPRESENTATION_MODES:
        raise ZooConfigError(f"{where}: unknown representation_mode {mode!r}; valid: {list(REPRESENTATION_MODES)}")
    if mode != "regularised" and (alpha is not None or passive_dataset is not None):
        raise ZooConfigError(f"{where}: alpha and passive_dataset apply only to representation_mode: regularised, not {mode}")
    try:
        weight = DEFAULT_ALPHA if alpha is None else float(alpha)
    except (TypeError, ValueError):
        raise ZooConfigError(f"{where}: alpha must be a number, got {alpha!r}") from None
    if mode == "regularised" and weight <= 0:
        raise ZooConfigError(f"{where}: alpha must be positive with representation_mode: regularised, got {weight}")
    if "features_extractor_class" in policy_kwargs:
        raise ZooConfigError(f"{where}: checkpoint: sets the features extractor; remove features_extractor_class from policy_kwargs")
    path = Path(str(checkpoint)).expanduser()
    if check_files and not path.is_file():
        raise ZooDataNotFoundError(
            f"{where}: checkpoint {checkpoint} not found (relative paths are read from {Path.cwd()}); make one with "
            "`python -m sb3_icvf.zoo pretrain --env ENV_ID [-conf FILE] -f logs/`"
        )
    from sb3_icvf.extractor import PretrainedFeaturesExtractor, pretrained_extractor_kwargs

    extractor_kwargs = {**policy_kwargs.get("features_extractor_kwargs", {}), "checkpoint": str(path), "freeze": mode == "frozen"}
    if check_files:  # record the architecture now, so the saved model loads without the checkpoint
        try:
            recorded = pretrained_extractor_kwargs(path, freeze=mode == "frozen", member=extractor_kwargs.get("member", 0))
        except ValueError as exc:  # not a checkpoint, an SB3 zip, a truncated file: one line naming the key
            raise ZooConfigError(f"{where}: checkpoint: {exc}") from exc
        extractor_kwargs = {**extractor_kwargs, **recorded}
    kwargs = {**policy_kwargs, "features_extractor_class": PretrainedFeaturesExtractor, "features_extractor_kwargs": extractor_kwargs}
    return kwargs, weight if mode == "regularised" else 0.0


def online_representation_settings(
    checkpoint: Any, mode: Any, policy_kwargs: dict[str, Any], where: str = "the zoo config", *, check_files: bool = True
) -> dict[str, Any]:
    """policy_kwargs of an online algorithm with the checkpoint's extractor (frozen or finetuned)."""
    if mode is not None and str(mode).lower().replace("regularized", "regularised") == "regularised":
        raise ZooConfigError(
            f"{where}: representation_mode: regularised (the pretraining loss as a regulariser) is the offline "
            f"learners' (iql, cql_qrdqn); an online algorithm takes {list(ONLINE_MODES)}"
        )
    kwargs, _ = representation_settings(checkpoint, mode, None, None, policy_kwargs, where, check_files=check_files)
    return kwargs


@contextlib.contextmanager
def space_errors(where: str) -> Iterator[None]:
    """Turn an observation-space mismatch (checkpoint or dataset vs env) into a one-line ZooConfigError."""
    try:
        yield
    except ValueError as exc:
        if isinstance(exc, ZooConfigError) or "observation space" not in str(exc):
            raise
        raise ZooConfigError(f"{where}: {exc}") from exc


def _iter_callbacks(callback: Any) -> Iterator[BaseCallback]:
    """Every callback in a callback, a list of them or a CallbackList (nested)."""
    if isinstance(callback, list | tuple):
        for cb in callback:
            yield from _iter_callbacks(cb)
    elif isinstance(callback, CallbackList):
        yield from _iter_callbacks(callback.callbacks)
    elif isinstance(callback, BaseCallback):
        yield callback


def _monitors(env: VecEnv) -> list[Monitor]:
    """The Monitor wrapper of each sub-env of a DummyVecEnv (under any VecEnv wrappers)."""
    while isinstance(env, VecEnvWrapper):
        env = env.venv
    found = []
    for sub in env.envs if isinstance(env, DummyVecEnv) else []:
        while not isinstance(sub, Monitor) and hasattr(sub, "env"):
            sub = sub.env
        if isinstance(sub, Monitor):
            found.append(sub)
    return found


def log_evaluation_episodes(callback: Any) -> None:
    """Make each EvalCallback's env write Monitor files (``evaluation_<i>.monitor.csv``) into its run folder.

    An offline learner never steps its training env, so that env's Monitor log stays empty; the evaluation
    episodes are the only episodes of a zoo run, and these files give ``plot_train`` something to show.
    """
    for cb in _iter_callbacks(callback):
        if not isinstance(cb, EvalCallback) or cb.log_path is None:
            continue
        folder = Path(cb.log_path).parent
        for i, monitor in enumerate(_monitors(cb.eval_env)):
            if monitor.results_writer is None:
                spec = monitor.spec
                monitor.results_writer = ResultsWriter(
                    str(folder / f"evaluation_{i}"),
                    header={"t_start": monitor.t_start, "env_id": str(spec.id if spec else None)},
                    extra_keys=monitor.reset_keywords + monitor.info_keywords,
                )


def _env_id(env: Any) -> str | None:
    try:
        spec = env.get_attr("spec")[0] if isinstance(env, VecEnv) else env.spec
    except Exception:  # an env without a spec: nothing to compare
        return None
    return getattr(spec, "id", None)


class ZooOfflineMixin:
    """Reads our zoo keys (dataset, passive_dataset, checkpoint, representation_mode, alpha); mix in first."""

    def __init__(
        self,
        policy: Any,
        env: Any,
        dataset: Any = None,
        passive_dataset: Any = None,
        checkpoint: str | None = None,
        representation_mode: str | None = None,
        alpha: float | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        learner = self._learner()
        where = f"zoo {learner.__name__}"
        if not _init_setup_model:  # SB3's load(): everything comes from the zip
            super().__init__(policy, env, policy_kwargs=policy_kwargs, _init_setup_model=False, **kwargs)  # type: ignore[call-arg]
            return
        unknown = sorted(set(kwargs) - set(algorithm_keys(learner)) - set(GIVEN_BY_ZOO))
        if unknown:
            raise ZooConfigError(f"{where}: unknown key(s) {unknown}; valid keys: {algorithm_keys(learner)} and {list(OUR_KEYS)}")
        if dataset is None:
            raise ZooConfigError(f"{where} is offline and needs dataset= (npz path, Minari id or recipe:NAME)")
        policy_kwargs, representation_alpha = representation_settings(
            checkpoint, representation_mode, alpha, passive_dataset, dict(policy_kwargs or {}), where
        )
        verbose = int(kwargs.get("verbose", 0))
        data = dataset if hasattr(dataset, "get") else load_offline_dataset(dataset, verbose=verbose)
        self._warn_other_env(dataset, env)
        passive = None
        if representation_alpha > 0:
            passive = data.passive() if passive_dataset is None else load_passive_dataset(passive_dataset, verbose=verbose)
        with space_errors(where):
            super().__init__(  # type: ignore[call-arg]
                policy, env, dataset=data, passive_dataset=passive, representation_alpha=representation_alpha,
                policy_kwargs=policy_kwargs, **kwargs,
            )

    @classmethod
    def _learner(cls) -> type:
        """The project's learner class this zoo class builds (the first non-zoo base)."""
        return next(k for k in cls.__mro__[1:] if k in (IQL, CQLQRDQN))

    @staticmethod
    def _warn_other_env(dataset: Any, env: Any) -> None:
        """Warn when a recipe was made for another env id than the one trained on (spaces may still agree)."""
        if hasattr(dataset, "get"):
            return
        recipe = parse_data_spec(dataset).recipe
        env_id = _env_id(env)
        if recipe is not None and env_id is not None and recipe.env_id != env_id:
            warnings.warn(f"recipe {recipe.name!r} was made on {recipe.env_id}, training env is {env_id}", stacklevel=3)

    @classmethod
    def load(cls, path: Any, env: Any = None, device: Any = "auto", custom_objects: Any = None, **kwargs: Any) -> Any:
        """SB3's ``load``; our keys among ``kwargs`` (rl_zoo3's ``-i`` passes the section) re-attach the data."""
        ours = {k: kwargs.pop(k) for k in OUR_KEYS if k in kwargs}
        verbose = int(kwargs.get("verbose", 0))
        model = super().load(path, env=env, device=device, custom_objects=custom_objects, **kwargs)  # type: ignore[misc]
        if ours.get("dataset") is not None:
            data = load_offline_dataset(ours["dataset"], verbose=verbose)
            model.set_dataset(data)
            if ours.get("alpha") is not None:
                model.representation_alpha = float(ours["alpha"])
            if model.representation_alpha > 0:
                passive = ours.get("passive_dataset")
                model.set_passive_dataset(data.passive() if passive is None else load_passive_dataset(passive, verbose=verbose))
        return model

    def learn(self, total_timesteps: int, callback: Any = None, **kwargs: Any) -> Any:
        """The learner's offline ``learn``, with the evaluation episodes logged as Monitor files."""
        log_evaluation_episodes(callback)
        return super().learn(total_timesteps, callback=callback, **kwargs)  # type: ignore[misc]


class ZooIQL(ZooOfflineMixin, IQL):
    """:class:`~sb3_icvf.algos.IQL` built from a zoo config section (``--algo iql``)."""


class ZooCQLQRDQN(ZooOfflineMixin, CQLQRDQN):
    """:class:`~sb3_icvf.algos.CQLQRDQN` built from a zoo config section (``--algo cql_qrdqn``)."""


ZOO_ALGOS: dict[str, type] = {"iql": ZooIQL, "cql_qrdqn": ZooCQLQRDQN}


class ZooPretrainedMixin:
    """Reads ``checkpoint`` and ``representation_mode`` for one of rl_zoo3's own algorithms; mix in first."""

    def __init__(
        self,
        policy: Any,
        env: Any,
        checkpoint: str | None = None,
        representation_mode: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        base = self._base()
        if not _init_setup_model:  # SB3's load(): everything comes from the zip
            super().__init__(policy, env, policy_kwargs=policy_kwargs, _init_setup_model=False, **kwargs)  # type: ignore[call-arg]
            return
        where = f"zoo {base.__name__}"
        offline = sorted(set(kwargs) & (set(OUR_KEYS) - set(ONLINE_KEYS)))
        if offline:
            raise ZooConfigError(
                f"{where}: {offline} are keys of the offline learners (iql, cql_qrdqn); {base.__name__} learns from "
                f"the env and takes {list(ONLINE_KEYS)}"
            )
        valid = constructor_keys(base) - {"self", "policy", "env", "_init_setup_model"}
        unknown = sorted(set(kwargs) - valid)
        if unknown:
            raise ZooConfigError(f"{where}: unknown key(s) {unknown}; valid keys: {sorted(valid)} and {list(ONLINE_KEYS)}")
        if checkpoint is not None or representation_mode is not None:
            policy_kwargs = online_representation_settings(checkpoint, representation_mode, dict(policy_kwargs or {}), where)
        with space_errors(where):
            super().__init__(policy, env, policy_kwargs=policy_kwargs, **kwargs)  # type: ignore[call-arg]

    @classmethod
    def _base(cls) -> type:
        """The SB3 / sb3-contrib algorithm this zoo class builds."""
        return next(k for k in cls.__mro__ if issubclass(k, BaseAlgorithm) and not issubclass(k, ZooPretrainedMixin))

    @classmethod
    def load(cls, path: Any, env: Any = None, device: Any = "auto", custom_objects: Any = None, **kwargs: Any) -> Any:
        """SB3's ``load``; our keys among ``kwargs`` (rl_zoo3's ``-i`` passes the section) are dropped: the zip has them."""
        for key in ONLINE_KEYS:
            kwargs.pop(key, None)
        return super().load(path, env=env, device=device, custom_objects=custom_objects, **kwargs)  # type: ignore[misc]


class ZooA2C(ZooPretrainedMixin, A2C):
    """:class:`~stable_baselines3.A2C` with the zoo's ``checkpoint:`` key (``--algo a2c``)."""


class ZooDDPG(ZooPretrainedMixin, DDPG):
    """:class:`~stable_baselines3.DDPG` with the zoo's ``checkpoint:`` key (``--algo ddpg``)."""


class ZooDQN(ZooPretrainedMixin, DQN):
    """:class:`~stable_baselines3.DQN` with the zoo's ``checkpoint:`` key (``--algo dqn``)."""


class ZooPPO(ZooPretrainedMixin, PPO):
    """:class:`~stable_baselines3.PPO` with the zoo's ``checkpoint:`` key (``--algo ppo``)."""


class ZooSAC(ZooPretrainedMixin, SAC):
    """:class:`~stable_baselines3.SAC` with the zoo's ``checkpoint:`` key (``--algo sac``)."""


class ZooTD3(ZooPretrainedMixin, TD3):
    """:class:`~stable_baselines3.TD3` with the zoo's ``checkpoint:`` key (``--algo td3``)."""


class ZooCrossQ(ZooPretrainedMixin, CrossQ):
    """:class:`~sb3_contrib.CrossQ` with the zoo's ``checkpoint:`` key (``--algo crossq``)."""


class ZooQRDQN(ZooPretrainedMixin, QRDQN):
    """:class:`~sb3_contrib.QRDQN` with the zoo's ``checkpoint:`` key (``--algo qrdqn``)."""


class ZooTQC(ZooPretrainedMixin, TQC):
    """:class:`~sb3_contrib.TQC` with the zoo's ``checkpoint:`` key (``--algo tqc``)."""


class ZooTRPO(ZooPretrainedMixin, TRPO):
    """:class:`~sb3_contrib.TRPO` with the zoo's ``checkpoint:`` key (``--algo trpo``)."""


class ZooRecurrentPPO(ZooPretrainedMixin, RecurrentPPO):
    """:class:`~sb3_contrib.RecurrentPPO` with the zoo's ``checkpoint:`` key (``--algo ppo_lstm``)."""


# rl_zoo3's names of its algorithms whose policies take a features extractor (ARS's do not)
ONLINE_ALGOS: dict[str, type] = {
    "a2c": ZooA2C, "ddpg": ZooDDPG, "dqn": ZooDQN, "ppo": ZooPPO, "sac": ZooSAC, "td3": ZooTD3,
    "crossq": ZooCrossQ, "qrdqn": ZooQRDQN, "tqc": ZooTQC, "trpo": ZooTRPO, "ppo_lstm": ZooRecurrentPPO,
}

__all__ = [
    "ONLINE_ALGOS",
    "ONLINE_KEYS",
    "ONLINE_MODES",
    "OUR_KEYS",
    "REPRESENTATION_MODES",
    "ZOO_ALGOS",
    "GIVEN_BY_ZOO",
    "ZOO_KEYS",
    "ZooA2C",
    "ZooCQLQRDQN",
    "ZooCrossQ",
    "ZooDDPG",
    "ZooDQN",
    "ZooIQL",
    "ZooOfflineMixin",
    "ZooPPO",
    "ZooPretrainedMixin",
    "ZooQRDQN",
    "ZooRecurrentPPO",
    "ZooSAC",
    "ZooTD3",
    "ZooTQC",
    "ZooTRPO",
    "algorithm_keys",
    "check_section_keys",
    "constructor_keys",
    "log_evaluation_episodes",
    "online_representation_settings",
    "representation_settings",
    "space_errors",
]
