"""``python -m sb3_icvf.zoo COMMAND ...``: rl_zoo3's own scripts, with our algorithms and env ids registered.

``train``, ``enjoy``, ``plot_train``, ``all_plots`` and ``plot_from_file`` are rl_zoo3's scripts, run
unchanged with their own flags after :func:`register` has put ``iql`` and ``cql_qrdqn`` into ``rl_zoo3.ALGOS``,
replaced its own algorithms (``sac``, ``ppo``, ``dqn``, ``td3``, ...) by subclasses that also read a
``checkpoint:`` key, and imported ``envs`` (which registers the project's Gymnasium ids). ``train`` first checks
our sections of the config (unknown keys, dataset entries, a checkpoint) so a typo fails before rl_zoo3 creates a
run folder. ``train`` and ``enjoy`` run torch on one CPU thread unless ``--num-threads`` is given.
``pretrain`` (ICVF, not an SB3 algorithm) and ``recipes`` (list the data recipes) are our own.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

from sb3_icvf.zoo.conf import default_conf, read_section
from sb3_icvf.zoo.datasets import ZooConfigError, ZooError, describe_recipes

EXTRA_HINT = "pip install sb3-icvf[zoo]"
# command -> (module, function) of rl_zoo3's scripts
ZOO_SCRIPTS: dict[str, tuple[str, str]] = {
    "train": ("rl_zoo3.train", "train"),
    "enjoy": ("rl_zoo3.enjoy", "enjoy"),
    "plot_train": ("rl_zoo3.plots.plot_train", "plot_train"),
    "all_plots": ("rl_zoo3.plots.all_plots", "all_plots"),
    "plot_from_file": ("rl_zoo3.plots.plot_from_file", "plot_from_file"),
}
OWN_COMMANDS: tuple[str, ...] = ("pretrain", "recipes")
USAGE = f"""usage: python -m sb3_icvf.zoo COMMAND [ARGS...]

commands (rl_zoo3's scripts, with sb3-icvf's algorithms {{algos}} and env ids registered):
  {", ".join(ZOO_SCRIPTS)}
  rl_zoo3's own algorithms (sac, ppo, dqn, td3, ...) take a checkpoint: key too (a pretrained features
  extractor, representation_mode: frozen by default, or finetuned); train and enjoy use one CPU thread
  unless --num-threads N is given (-1: torch's default)
sb3-icvf's own:
  pretrain   ICVF pre-training from a zoo YAML (writes <folder>/icvf/<env>_<run>/icvf.pt)
  recipes    list the dataset recipes a config can name as recipe:NAME

Each command takes -h. The zoo commands need the optional extra: {EXTRA_HINT}
"""


class ZooExtraMissingError(ZooError, ImportError):
    """rl_zoo3 (or a package its scripts import) is not installed."""


def require_rl_zoo3(module: str = "rl_zoo3") -> ModuleType:
    """Import ``module`` of rl_zoo3, or raise an ImportError that names the ``zoo`` extra."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        missing = getattr(e, "name", None) or "rl_zoo3"
        raise ZooExtraMissingError(
            f"the zoo commands need rl_zoo3 and its plotting packages ({missing} is missing): {EXTRA_HINT}"
        ) from e


def register() -> None:
    """Put our algorithms into ``rl_zoo3.ALGOS`` and register the project's env ids (idempotent)."""
    rl_zoo3 = require_rl_zoo3()
    from sb3_icvf.zoo.algos import ONLINE_ALGOS, ZOO_ALGOS

    try:
        import envs  # noqa: F401  (importing registers the SweepToTop and gridworld ids)
    except ImportError as e:  # e.g. without the sweep extra: Gymnasium's own ids still work
        warnings.warn(f"the project's env ids are not registered ({e}); pip install sb3-icvf[sweep]", stacklevel=2)

    rl_zoo3.ALGOS.update(ZOO_ALGOS)
    for name, cls in ONLINE_ALGOS.items():  # only where rl_zoo3 still has the plain algorithm
        if rl_zoo3.ALGOS.get(name) is cls._base():
            rl_zoo3.ALGOS[name] = cls


@contextlib.contextmanager
def _argv(command: str, args: list[str]) -> Iterator[None]:
    """``sys.argv`` as rl_zoo3's script expects it, restored afterwards."""
    saved = sys.argv
    sys.argv = [f"sb3_icvf.zoo {command}", *args]
    try:
        yield
    finally:
        sys.argv = saved


def prepare_train(args: list[str]) -> list[str]:
    """Check a ``train`` command line for our algorithms (config section, dataset) and add a default -conf."""
    from rl_zoo3.utils import StoreDict

    from sb3_icvf.zoo.algos import ONLINE_ALGOS, ZOO_ALGOS, check_section_keys

    if any(a in ("-h", "--help") for a in args):  # rl_zoo3 prints its help; no env section to check
        return args
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--algo", default="ppo")
    p.add_argument("--env", default="CartPole-v1")
    p.add_argument("-conf", "--conf-file", default=None)
    p.add_argument("-params", "--hyperparams", nargs="+", action=StoreDict, default=None)
    known, _ = p.parse_known_args(args)
    if known.algo in ONLINE_ALGOS:
        check_online_section(known.algo, known.env, known.conf_file, known.hyperparams)
    if known.algo not in ZOO_ALGOS:
        return args
    if any(a in ("-optimize", "--optimize-hyperparameters") for a in args):
        raise ZooConfigError(f"hyperparameter optimisation (-optimize) has no sampler for {known.algo}")
    if known.conf_file is None:
        known.conf_file = default_conf(known.algo)
        args = [*args, "-conf", known.conf_file]
    if not known.conf_file.endswith((".yml", ".yaml")):
        return args  # a python config: rl_zoo3 reads it, the learner checks its keys
    section = read_section(known.conf_file, known.env)
    section.update(known.hyperparams or {})
    learner = ZOO_ALGOS[known.algo]._learner()
    check_section_keys(learner, section, f"{known.conf_file} [{known.env}]")
    return args


def check_online_section(algo: str, env_id: str, conf: str | None, hyperparams: dict | None) -> None:
    """Check an rl_zoo3 algorithm's ``checkpoint:`` / ``representation_mode:`` (``-conf`` or rl_zoo3's YAML, ``-params``)."""
    # a section rl_zoo3 cannot find is left for rl_zoo3 to report
    from sb3_icvf.zoo.algos import ONLINE_KEYS, _policy_kwargs, online_representation_settings

    path = conf or str(Path(require_rl_zoo3().__file__).parent / "hyperparams" / f"{algo}.yml")
    section: dict = {}
    if path.endswith((".yml", ".yaml")) and Path(path).is_file():
        with contextlib.suppress(ZooConfigError):
            section = read_section(path, env_id)
    section.update(hyperparams or {})
    if not set(ONLINE_KEYS) & set(section):
        return
    online_representation_settings(
        section.get("checkpoint"), section.get("representation_mode"), dict(_policy_kwargs(section.get("policy_kwargs"))),
        f"{path} [{env_id}]",
    )


def _algo_of(args: list[str]) -> str | None:
    """The ``-a/--algo`` of a command line (rl_zoo3's scripts spell it either way)."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("-a", "--algo", default=None)
    return p.parse_known_args(args)[0].algo


def one_thread_default(args: list[str]) -> list[str]:
    """``args`` with ``--num-threads 1`` unless given (``-1``: torch's default, many times slower on a busy machine)."""
    if any(a == "--num-threads" or a.startswith("--num-threads=") for a in args):
        return args
    return [*args, "--num-threads", "1"]


def main(argv: list[str] | None = None) -> int:
    """Dispatch ``argv`` (default ``sys.argv[1:]``) to rl_zoo3's script or our own command."""
    from sb3_icvf.zoo.algos import ZOO_ALGOS

    argv = list(sys.argv[1:] if argv is None else argv)
    usage = USAGE.format(algos=", ".join(ZOO_ALGOS))
    if not argv or argv[0] in ("-h", "--help"):
        print(usage)
        return 0 if argv else 2
    command, args = argv[0], argv[1:]
    if command not in ZOO_SCRIPTS and command not in OWN_COMMANDS:
        raise ZooConfigError(f"unknown command {command!r}; valid: {[*ZOO_SCRIPTS, *OWN_COMMANDS]}")
    if command == "recipes":
        print(describe_recipes())
        return 0
    register()
    if command == "pretrain":
        from sb3_icvf.zoo.pretrain import pretrain

        pretrain(args)
        return 0
    if command == "train":
        args = prepare_train(args)
    if command in ("train", "enjoy"):  # every algorithm: rl_zoo3's own default is torch's (one thread per core)
        args = one_thread_default(args)
    if command == "plot_train" and _algo_of(args) in ZOO_ALGOS:
        print(
            "note: offline learners never step the training env, so its Monitor log is empty; plot_train shows "
            "the evaluation episodes of --eval-freq (evaluation_*.monitor.csv; -x episodes or time, small -w). "
            "all_plots plots the evaluation score against gradient steps."
        )
    module, function = ZOO_SCRIPTS[command]
    script = getattr(require_rl_zoo3(module), function)
    with _argv(command, args):
        script()
    return 0


__all__ = [
    "EXTRA_HINT",
    "ZOO_SCRIPTS",
    "ZooExtraMissingError",
    "check_online_section",
    "default_conf",
    "main",
    "one_thread_default",
    "prepare_train",
    "register",
    "require_rl_zoo3",
]
