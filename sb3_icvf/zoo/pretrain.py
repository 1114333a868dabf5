"""``python -m sb3_icvf.zoo pretrain``: ICVF (or comparison-method) pre-training from a zoo-style YAML, laid
out like a zoo run.

The pretrainers are not SB3 algorithms, so rl_zoo3's ExperimentManager cannot build them; this command
reads the same kind of file (one section per env id: the method's config keys plus ``dataset``,
``n_timesteps`` and optionally ``preset`` and ``method``: icvf (default), vip, cpc, curl or apv) and writes
``<log folder>/<method>/<env>_<run>/<method>.pt`` next to the run's ``config.yml`` and SB3 logs (csv,
tensorboard), numbering runs as rl_zoo3 does.
"""

from __future__ import annotations

import argparse
import json
from collections import OrderedDict
from pathlib import Path
from typing import Any

import torch as th
import yaml

from sb3_icvf.zoo.conf import default_conf, read_section
from sb3_icvf.zoo.datasets import ZooConfigError, load_passive_dataset, parse_data_spec

PRETRAIN_KEYS: tuple[str, ...] = ("dataset", "n_timesteps", "preset", "method")


def check_pretrain_section(section: dict[str, Any], where: str) -> None:
    """Raise ZooConfigError for an unknown method, keys that are neither its config's fields nor ours, or a bad
    dataset entry."""
    from sb3_icvf.baselines import METHODS

    method = section.get("method", "icvf")
    if method not in METHODS:
        raise ZooConfigError(f"{where}: unknown method {method!r}; valid methods: {sorted(METHODS)}")
    cls = METHODS[method]
    valid = cls.CONFIG_CLASS.field_names()
    unknown = sorted(set(section) - set(valid) - set(PRETRAIN_KEYS))
    if unknown:
        raise ZooConfigError(
            f"{where}: unknown key(s) {unknown}; valid keys: {valid} ({cls.CONFIG_CLASS.__name__}) and {list(PRETRAIN_KEYS)}"
        )
    if "dataset" not in section:
        raise ZooConfigError(f"{where}: a dataset: key is needed (npz path, Minari id or recipe:NAME)")
    parse_data_spec(section["dataset"], f"{where}: dataset")
    preset = section.get("preset")
    if preset is not None and preset not in cls.PRESETS:
        raise ZooConfigError(f"{where}: unknown preset {preset!r}; valid presets: {sorted(cls.PRESETS)}")


def _parser() -> argparse.ArgumentParser:
    from rl_zoo3.utils import StoreDict

    p = argparse.ArgumentParser(prog="python -m sb3_icvf.zoo pretrain", description=__doc__.splitlines()[0])
    p.add_argument("--env", required=True, help="environment ID (selects the YAML section)")
    p.add_argument("-conf", "--conf-file", default=None, help="zoo YAML with ICVF sections (default: the packaged sb3_icvf/zoo/configs/icvf.yml)")
    p.add_argument("-f", "--log-folder", default="logs", help="log folder (the run goes to <folder>/icvf/<env>_<run>)")
    p.add_argument("-n", "--n-timesteps", type=int, default=-1, help="override the section's n_timesteps (gradient steps)")
    p.add_argument("--seed", type=int, default=-1, help="override the config's seed")
    p.add_argument("--device", default="auto", help="PyTorch device (cpu, cuda, ...)")
    p.add_argument(
        "--num-threads", type=int, default=1,
        help="PyTorch CPU threads (default 1: fastest for small networks; -1: torch's default)",
    )
    p.add_argument("--log-interval", type=int, default=1000, help="gradient steps between log lines")
    p.add_argument("--save-freq", type=int, default=-1, help="also checkpoint every n steps (if positive)")
    p.add_argument("--verbose", type=int, default=1, help="0: quiet, 1: log table")
    p.add_argument("-P", "--progress", action="store_true", default=False, help="show a progress bar")
    p.add_argument(
        "-params", "--hyperparams", type=str, nargs="+", action=StoreDict,
        help="override section keys (e.g. learning_rate:1e-4 batch_size:64), as rl_zoo3's train",
    )
    return p


def pretrain(argv: list[str]) -> Path:
    """Run the ``pretrain`` command line ``argv``; return the checkpoint written."""
    from rl_zoo3.utils import get_latest_run_id

    from sb3_icvf.baselines import METHODS

    args = _parser().parse_args(argv)
    if args.num_threads > 0:
        th.set_num_threads(args.num_threads)
    conf = args.conf_file or default_conf("icvf")
    where = f"{conf} [{args.env}]"
    section = read_section(conf, args.env)
    section.update(args.hyperparams or {})
    if args.n_timesteps > 0:
        section["n_timesteps"] = args.n_timesteps
    if args.seed >= 0:
        section["seed"] = args.seed
    check_pretrain_section(section, where)
    steps = section.get("n_timesteps")
    if isinstance(steps, bool) or not isinstance(steps, int | float) or int(steps) != steps or steps <= 0:
        raise ZooConfigError(f"{where}: n_timesteps must be a positive integer (or pass -n), got {steps!r}")
    saved = OrderedDict(sorted(section.items()))
    config = {k: v for k, v in section.items() if k not in PRETRAIN_KEYS}
    dataset = load_passive_dataset(section["dataset"], verbose=args.verbose)

    method = section.get("method", "icvf")
    log_path = Path(args.log_folder) / method
    run_dir = log_path / f"{args.env.replace('/', '-')}_{get_latest_run_id(str(log_path), args.env.replace('/', '-')) + 1}"
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yml").write_text(yaml.dump(dict(saved), sort_keys=True))
    (run_dir / "args.yml").write_text(yaml.dump(dict(sorted(vars(args).items()))))
    model = METHODS[method](
        dataset, config, preset=section.get("preset"), device=args.device, verbose=args.verbose, log_dir=run_dir
    )
    checkpoint = run_dir / f"{method}.pt"
    print(f"Pre-training {method} on {args.env} for {int(steps)} steps; log path: {run_dir}")
    model.fit(
        int(steps),
        progress_bar=args.progress,
        log_interval=args.log_interval,
        checkpoint_path=checkpoint,
        checkpoint_interval=args.save_freq if args.save_freq > 0 else None,
    )
    print(json.dumps({"checkpoint": str(checkpoint), "method": method, "steps": model.num_timesteps,
                      "features_dim": model.features_dim}))
    return checkpoint


__all__ = ["PRETRAIN_KEYS", "check_pretrain_section", "pretrain", "read_section"]
