"""The ``sb3-icvf`` command line, one command per job:

    sb3-icvf pretrain                      pre-train an ICVF (or a comparison method) on a local dataset (also
                                           under torchrun)
    sb3-icvf convert                       a dataset -> a memory-mapped .npy folder
    sb3-icvf collect FAMILY                make a dataset: sweep, atari, maze (a scripted policy), videos (local
                                           game videos -> passive data)
    sb3-icvf experiment list|run|report    the paper's experiments, by name, on a config (--set KEY=VALUE)
    sb3-icvf probe list|KIND               probes of a run's representations and units

``python -m sb3_icvf.zoo`` is the rl-baselines3-zoo entry (rl_zoo3's own verbs: train, enjoy, ...).
Bad input is one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import json
import sys
from pathlib import Path
from typing import Any

import yaml

SET_EXAMPLE = "--set hidden_dims=[64,64] --set learning_rate=3e-4"
SET_SYNTAX = f"each --set is one KEY=VALUE, the value read as YAML (e.g. {SET_EXAMPLE}; lists in brackets, no spaces)"


def _parse_value(key: str, text: str) -> Any:
    """The YAML value of one ``--set key=text`` (``hidden_dims=[64,16]``, ``lr=1e-3``), read by the experiments'
    own ``--set`` parser (:func:`sb3_icvf.experiments.framework.config.apply_overrides`): one syntax everywhere."""
    from sb3_icvf.experiments.framework.config import apply_overrides

    return apply_overrides({}, [f"{key}={text}"])[key]


def _config_label(cls: type) -> str:
    """The name the config's own errors use for it (``ICVF``, ``VIP``, ...)."""
    return cls.CONFIG_CLASS.__name__.removesuffix("Config")


def _set_value(item: str, key: str, text: str, kind: str) -> Any:
    """The value of one ``--set key=text`` for a config field of type ``kind``; a bad one names the key."""
    try:
        value = _parse_value(key, text)
    except ValueError as exc:
        cause = exc.__context__ if isinstance(exc.__context__, yaml.YAMLError) else exc
        problem = getattr(cause, "problem", None) or type(cause).__name__
        raise ValueError(f"--set {item}: the value of {key} does not parse as YAML ({problem}); {SET_SYNTAX}") from None
    if kind == "str":  # YAML reads no / on / 1 as other types; a string field takes the text itself
        return value if isinstance(value, str) else text.strip()
    if kind.startswith("tuple") and not (
        isinstance(value, list) and value and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        raise ValueError(
            f"--set {item}: {key} is a list of integers, written --set {key}=[64,64] (no spaces, or quote the "
            f"whole argument), got {value!r}"
        )
    if kind == "dict":
        if not isinstance(value, dict):
            raise ValueError(f'--set {item}: {key} is a mapping, written --set "{key}={{pad: 4}}", got {value!r}')
        glued = [k for k, v in value.items() if v is None and ":" in str(k)]
        if glued:
            raise ValueError(f'--set {item}: {key} needs a space after each colon, e.g. --set "{key}={{pad: 4}}"')
    if kind == "bool" and not isinstance(value, bool):
        raise ValueError(f"--set {item}: {key} is true or false, got {value!r}")
    return value


def parse_set_items(items: list[str] | None, cls: type) -> dict[str, Any]:
    """The ``--set KEY=VALUE`` overrides for ``cls``'s config; a missing ``=``, unknown key or bad value names it."""
    fields = {f.name: str(f.type) for f in dataclasses.fields(cls.CONFIG_CLASS)}
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--set expects key=value, got {item!r}: {SET_SYNTAX}")
        if key not in fields:
            close = difflib.get_close_matches(key, list(fields), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(
                f"--set {item}: unknown {_config_label(cls)} config keys [{key!r}]{hint}; valid keys: {list(fields)}"
            )
        out[key] = _set_value(item, key, text, fields[key])
    return out


def _read_config_file(path: str) -> dict[str, Any]:
    """The mapping of config keys in the ``--config`` YAML file."""
    cfg_path = Path(path)
    if not cfg_path.is_file():
        raise FileNotFoundError(f"config file not found: {cfg_path}")
    try:
        loaded = yaml.safe_load(cfg_path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ValueError(f"config file {cfg_path} is not valid YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(loaded, dict):
        raise ValueError(f"{cfg_path} must hold a mapping of ICVF config keys, got {type(loaded).__name__}")
    return loaded


def _load_dataset(path: str, obs_key: str | None) -> Any:
    """The PassiveDataset at ``path``: an .npz file, a .npy folder, else a Minari id or folder."""
    from sb3_icvf.data import PassiveDataset
    from sb3_icvf.data.npy_folder import is_npy_folder, load_npy_folder

    p = Path(path)
    try:
        if p.suffix == ".npz":
            return PassiveDataset.from_npz(p)
        if is_npy_folder(p):
            return load_npy_folder(p)
        return PassiveDataset.from_minari(path, obs_key=obs_key)
    except TypeError as exc:  # e.g. int64 observations: the message says what to cast to, this names the data
        raise TypeError(f"{path}: {exc}") from exc


def set_num_threads(n: int) -> None:
    """``torch.set_num_threads(n)`` for ``n > 0``; 0 or -1 keep torch's default (one thread per core)."""
    if n > 0:
        import torch as th

        th.set_num_threads(n)


def cmd_pretrain(args: argparse.Namespace) -> int:
    """Pre-train, in one process or, under torchrun, on every rank (DDP); only rank 0 logs and writes."""
    from sb3_icvf import distributed

    set_num_threads(args.num_threads)
    info = distributed.init_from_env(timeout=args.dist_timeout)
    try:
        return _pretrain(args, info)
    finally:
        distributed.shutdown()


def _checkpoint_header(path: Path, info: Any) -> dict[str, Any] | None:
    """What resuming needs from the checkpoint at ``path`` (None: no file), read by rank 0 and broadcast."""
    from sb3_icvf import distributed
    from sb3_icvf.checkpoint import load_checkpoint

    def read() -> dict[str, Any] | None:
        if not path.exists():
            return None
        try:
            ckpt = load_checkpoint(path)
        except ValueError as exc:
            raise ValueError(f"{exc}; --out must be a checkpoint to resume: pass --overwrite to replace it") from exc
        keys = ("method", "config", "features_dim", "num_timesteps", "distributed")
        return {k: ckpt.get(k) for k in keys}

    if not info.enabled:
        return read()
    header, error = None, None
    if info.is_main:
        try:
            header = read()
        except (ValueError, FileNotFoundError) as exc:
            error = str(exc)
    distributed.agree(error, info)
    return distributed.broadcast_object(header, 0, info)


def _resume_config(cls: type, header: dict[str, Any], given: dict[str, Any], args: argparse.Namespace, info: Any
                   ) -> dict[str, Any]:
    """The checkpoint's config, which a resumed run keeps; a key the command line sets otherwise is an error."""
    from sb3_icvf import distributed

    saved = cls.resolve_config(header["config"])
    wanted = cls.resolve_config({**saved.to_dict(), **given})
    differ = [k for k in cls.CONFIG_CLASS.field_names() if k != "batch_size" and getattr(saved, k) != getattr(wanted, k)]
    if differ:
        new, old = wanted.to_dict(), saved.to_dict()
        pairs = ", ".join(f"{k}={new[k]!r} (the checkpoint has {old[k]!r})" for k in differ)
        raise ValueError(
            f"cannot resume {args.out}: --preset/--config/--set give {pairs}; a resumed run keeps the checkpoint's "
            "config: leave those keys out to continue it, or pass --overwrite to train afresh with the new values"
        )
    saved_world = int((header.get("distributed") or {}).get("world_size", 1))
    saved_global = saved.batch_size * saved_world
    if args.global_batch_size is not None:
        batch = distributed.per_rank_batch(args.global_batch_size, info.world_size)
    elif "batch_size" in given:
        batch = wanted.batch_size
    else:  # the checkpoint's global batch, split over this run's ranks
        batch = distributed.per_rank_batch(saved_global, info.world_size)
    if batch * info.world_size != saved_global:
        raise ValueError(
            f"cannot resume {args.out}: batch_size differs: the checkpoint was trained with a global batch of "
            f"{saved_global} ({saved_world} x {saved.batch_size}), this run's is {batch * info.world_size} "
            f"({info.world_size} x {batch}); leave batch_size / --global-batch-size out to keep it, or pass --overwrite"
        )
    return {**wanted.to_dict(), "batch_size": batch}


def _pretrain(args: argparse.Namespace, info: Any) -> int:
    import numpy as np

    from sb3_icvf import distributed
    from sb3_icvf.baselines import method_class

    cls = method_class(args.method)
    if args.shard and args.method != "icvf":
        raise ValueError(f"--shard (episode sharding) is the ICVF's only; method {args.method!r} samples the whole dataset")
    config: dict[str, Any] = _read_config_file(args.config) if args.config else {}
    sets = parse_set_items(args.set, cls)
    config.update(sets)
    if args.global_batch_size is not None and "batch_size" in config:
        raise ValueError("give batch_size (per rank) or --global-batch-size, not both")
    out = Path(args.out)
    header = None if args.overwrite else _checkpoint_header(out, info)
    preset = args.preset
    if header is not None:
        if header["method"] != args.method:
            raise ValueError(
                f"--out {out} holds a {header['method']!r} checkpoint, not {args.method!r}: pass --method "
                f"{header['method']} to resume it, or --overwrite to replace it"
            )
        given = {**(cls.PRESETS[preset] if preset else {}), **config}
        config, preset = _resume_config(cls, header, given, args, info), None
        done = int(header.get("num_timesteps") or 0)
        if done >= args.steps:
            if info.is_main:
                print(
                    f"sb3-icvf pretrain: {out} is already trained for {done} steps (--steps {args.steps}): left "
                    f"unchanged; pass --steps above {done} to resume it, or --overwrite to train afresh",
                    file=sys.stderr,
                )
                print(json.dumps({"checkpoint": str(out), "method": args.method, "steps": done,
                                  "features_dim": int(header["features_dim"]), "unchanged": True}))
            return 0
    elif args.global_batch_size is not None:
        config["batch_size"] = distributed.per_rank_batch(args.global_batch_size, info.world_size)
    dataset = distributed.on_every_rank(
        lambda: _load_dataset(args.data, args.obs_key), f"cannot read the dataset {args.data!r}", info
    )
    if info.enabled and info.is_main and not isinstance(dataset.observations, np.memmap):
        print(
            f"sb3-icvf pretrain: every rank holds its own {dataset.observations.nbytes / 2**20:.0f} MiB copy of the "
            "observations: an uncompressed .npz or a .npy folder is memory-mapped and shared by a node's ranks",
            file=sys.stderr,
        )
    extra = {"shard": True} if args.shard else {}
    model = cls(dataset, config, preset=preset, verbose=1, log_dir=args.log_dir, **extra)
    if args.overwrite and info.is_main and out.is_file():
        out.unlink()  # everything checked: train afresh (fit would resume a file still there)
    model.fit(
        args.steps,
        progress_bar=args.progress,
        log_interval=args.log_interval,
        checkpoint_path=args.out,
        checkpoint_interval=args.checkpoint_interval,
    )
    if info.is_main:
        summary = {"checkpoint": str(args.out), "method": args.method, "steps": model.num_timesteps,
                   "features_dim": model.features_dim}
        if info.enabled:
            summary.update(world_size=info.world_size, global_batch_size=model.global_batch_size)
        print(json.dumps(summary))
    return 0


def cmd_convert(args: argparse.Namespace) -> int:
    """Write a dataset as a memory-mappable .npy folder, chunk by chunk (Minari is streamed per episode)."""
    from sb3_icvf.data.npy_folder import minari_to_npy_folder, save_npy_folder

    if Path(args.data).suffix == ".npz":
        path = save_npy_folder(_load_dataset(args.data, None), args.out, overwrite=args.overwrite)
    else:
        path = minari_to_npy_folder(args.data, args.out, obs_key=args.obs_key, overwrite=args.overwrite)
    print(json.dumps({"out": str(path)}))
    return 0


EXPERIMENT_CONFIGS = Path("zoo_configs") / "experiments"


def experiment_config_dirs() -> list[Path]:
    """Where a bare config name is looked up, in order: ``zoo_configs/experiments/`` of the working folder and of
    the source checkout the package runs from, then the configs packaged with :mod:`sb3_icvf.experiments`."""
    import importlib.resources

    import sb3_icvf

    dirs = [Path.cwd() / EXPERIMENT_CONFIGS, Path(sb3_icvf.__file__).resolve().parents[1] / EXPERIMENT_CONFIGS]
    packaged = importlib.resources.files("sb3_icvf.experiments") / "configs"
    if isinstance(packaged, Path):
        dirs.append(packaged)
    out: list[Path] = []
    for d in dirs:
        if d.is_dir() and d.resolve() not in [o.resolve() for o in out]:
            out.append(d)
    return out


def resolve_experiment_config(name: str) -> Path:
    """The config file ``name``: a path, else a bare name (``.yml`` optional) under :func:`experiment_config_dirs`."""
    path = Path(name)
    if path.is_file():
        return path
    if path.name == name:  # a bare name
        for d in experiment_config_dirs():
            for candidate in (name, f"{name}.yml", f"{name}.yaml"):
                if (d / candidate).is_file():
                    return d / candidate
    where = ", ".join(str(d) for d in experiment_config_dirs()) or str(EXPERIMENT_CONFIGS)
    raise FileNotFoundError(f"config {name} not found (a path, or a name under {where}); "
                            "sb3-icvf experiment list names each experiment's configs")


def experiment_configs() -> dict[str, list[str]]:
    """The config names (file stems) under :func:`experiment_config_dirs`, by the experiment whose config
    class reads them (a file no experiment reads is left out)."""
    import yaml

    from sb3_icvf.experiments import EXPERIMENTS

    found: dict[str, list[str]] = {name: [] for name in EXPERIMENTS}
    seen: set[str] = set()
    for d in experiment_config_dirs():
        for path in sorted([*d.glob("*.yml"), *d.glob("*.yaml")]):
            if path.stem in seen:
                continue
            seen.add(path.stem)
            try:
                values = yaml.safe_load(path.read_text()) or {}
            except yaml.YAMLError:
                continue
            readers = [name for name, exp in EXPERIMENTS.items() if _reads(exp, values)]
            if len(readers) > 1:  # several accept it: the experiment its name starts with
                readers = [n for n in readers if path.stem.startswith(n)] or readers
            for name in readers:
                found[name].append(path.stem)
    return found


def _reads(experiment: Any, values: Any) -> bool:
    """Whether ``experiment``'s config class accepts the mapping ``values``."""
    import copy

    if not isinstance(values, dict):
        return False
    try:
        experiment.config_cls.from_dict(copy.deepcopy(values))
    except Exception:  # noqa: BLE001  (any refusal: not this experiment's config)
        return False
    return True


def cmd_experiment_list(args: argparse.Namespace) -> int:
    from sb3_icvf.experiments import EXPERIMENTS

    configs = experiment_configs()
    for name, exp in sorted(EXPERIMENTS.items()):
        print(f"{name}: {exp.summary}")
        smoke = Path(exp.smoke_config).stem if exp.smoke_config else "none (the config class's defaults)"
        listed = ", ".join(configs[name]) or "-"
        print(f"  smoke config: {smoke}; report-only: {'yes' if exp.report_only else 'no'}")
        print(f"  configs: {listed}")
    return 0


def experiment_config(experiment: Any, config: str | None, sets: list[str]) -> tuple[Any, str]:
    """``experiment``'s config: the file ``config`` (default: its smoke config, else its config class's
    defaults) with the ``--set`` overrides; and the config's name (the default results folder)."""
    from sb3_icvf.experiments.framework.config import apply_overrides, load_config

    cls = experiment.config_cls
    if config is None and experiment.smoke_config:
        config = experiment.smoke_config
    if config is None:
        cfg = cls.from_dict(apply_overrides({}, list(sets)))
        return cfg, getattr(cfg, "name", None) or experiment.name
    path = resolve_experiment_config(config)
    cfg = load_config(cls, path, list(sets))
    return cfg, getattr(cfg, "name", None) or path.stem


def cmd_experiment_run(args: argparse.Namespace) -> int:
    """``experiment run`` and ``experiment report``: the registry's run of NAME on its config."""
    from sb3_icvf.data.io import write_json
    from sb3_icvf.experiments import get_experiment

    experiment = get_experiment(args.name)
    report_only = args.report_only or args.experiment_command == "report"
    if report_only and not experiment.report_only:
        raise ValueError(f"experiment {args.name!r} has no report-only mode (it rebuilds nothing): run it instead")
    if args.allow_missing and not report_only:
        raise ValueError("--allow-missing needs --report-only (or experiment report)")
    cfg, name = experiment_config(experiment, args.config, args.set)
    if args.workers is not None:
        if not hasattr(cfg, "workers"):
            raise ValueError(f"experiment {args.name!r} has no workers setting")
        cfg.workers = args.workers
    out = Path(args.out or Path("results") / name)
    kwargs: dict[str, Any] = {"report_only": True} if report_only else {}
    if args.allow_missing:
        if not getattr(experiment, "partial_reports", False):
            raise ValueError(f"experiment {args.name!r} cannot report a partial run (--allow-missing): "
                             "its report needs every unit")
        kwargs["allow_missing"] = True
    result = experiment.run(cfg, out, **kwargs)
    if args.json:
        if "probes" not in result:
            raise ValueError(f"experiment {args.name!r} computes no probes for --json (its outputs: {experiment.outputs})")
        write_json(Path(args.json), result["probes"])
    print(result["table"] if "table" in result else json.dumps(result.get("summary", result)))
    print(f"results in {out}/ ({experiment.outputs})")
    return 0


def cmd_gridworld(args: argparse.Namespace) -> int:
    """Deprecated spelling of ``sb3-icvf experiment run gridworld`` (``--smoke``: its smoke sizes)."""
    print("sb3-icvf gridworld is deprecated; use sb3-icvf experiment run gridworld [--config FILE] "
          "[--set steps=N] [--out DIR]", file=sys.stderr)
    from sb3_icvf.experiments import get_experiment

    experiment = get_experiment("gridworld")
    cls = experiment.config_cls
    sets = [f"steps={args.steps}"] if args.steps else []
    if args.smoke and experiment.smoke_config:
        cfg, _ = experiment_config(experiment, experiment.smoke_config, sets)
    else:
        from sb3_icvf.experiments.framework.config import apply_overrides

        base = cls.smoke().to_dict() if args.smoke else {}
        cfg = cls.from_dict(apply_overrides(base, sets))
    result = experiment.run(cfg, Path(args.out))
    print(json.dumps(result.get("summary", result)))
    return 0


def cmd_probe(args: argparse.Namespace) -> int:
    """``probe list`` names the probes; ``probe KIND ARGS`` runs one (its own flags: ``probe KIND --help``)."""
    from sb3_icvf.experiments.probes import describe_probes, run_probe

    if args.kind == "list":
        if args.args:
            raise ValueError(f"probe list takes no arguments, got {' '.join(args.args)}")
        print(describe_probes())
        return 0
    run_probe(args.kind, args.args)
    return 0


def cmd_collect(args: argparse.Namespace) -> int:
    from sb3_icvf.collect import SweepCollectConfig, collect_sweep

    cfg = SweepCollectConfig(
        embodiment=args.embodiment,
        obs=args.obs,
        policy=args.policy,
        episodes=args.episodes,
        variant=args.variant,
        view=args.view,
        seed=args.seed,
        render_size=args.render_size,
        noise_std=args.noise_std,
        pause_prob=args.pause_prob,
        state_layout=args.state_layout,
    )
    summary = collect_sweep(cfg, args.out, args.format, overwrite=args.overwrite, progress=not args.no_progress)
    print(json.dumps(summary))
    return 0


def cmd_collect_atari(args: argparse.Namespace) -> int:
    from sb3_icvf.collect.atari import AtariCollectConfig, collect_atari

    cfg = AtariCollectConfig(
        game=args.game,
        policy=args.policy,
        epsilon=args.epsilon,
        steps=args.steps,
        episodes=args.episodes,
        seed=args.seed,
        sticky_actions=args.sticky_actions,
        max_episode_steps=args.max_episode_steps,
    )
    summary = collect_atari(
        cfg,
        args.out,
        args.format,
        overwrite=args.overwrite,
        progress=not args.no_progress,
        compress=not args.no_compress,
    )
    print(json.dumps(summary))
    return 0


def cmd_collect_maze(args: argparse.Namespace) -> int:
    from sb3_icvf.collect.maze import PointMazeCollectConfig, collect_pointmaze

    cfg = PointMazeCollectConfig(
        maze=args.maze,
        transitions=args.transitions,
        episode_steps=args.episode_steps,
        noise_std=args.noise_std,
        seed=args.seed,
    )
    summary = collect_pointmaze(cfg, args.out, args.format, overwrite=args.overwrite, progress=not args.no_progress)
    summary.pop("maze_grid", None)
    print(json.dumps(summary))
    return 0


def cmd_videos(args: argparse.Namespace) -> int:
    from sb3_icvf.data.videos import ingest_videos_to_npz

    games = [g.strip() for g in args.games.split(",") if g.strip()] if args.games else None
    summary = ingest_videos_to_npz(
        args.manifest,
        args.video_dir,
        args.out,
        overwrite=args.overwrite,
        compress=args.compress,
        games=games,
        frame_stack=args.frame_stack,
        size=args.size,
        strict=args.strict,
        progress=not args.no_progress,
    )
    for item in summary["skipped"]:
        print(f"sb3-icvf collect videos: skipped {item['video_id']}: {item['reason']}", file=sys.stderr)
    print(json.dumps(summary))
    return 0


def cmd_videos_deprecated(args: argparse.Namespace) -> int:
    """The older spelling ``sb3-icvf videos``: one line naming the new command, then ``collect videos``."""
    print("sb3-icvf videos is deprecated; use sb3-icvf collect videos", file=sys.stderr)
    return cmd_videos(args)


PRETRAIN_EPILOG = """\
data (--data; its kind is told by the path):
  FILE.npz       arrays of np.savez / np.savez_compressed, one row per time step, episode after episode:
    observations   (N, ...) float32 state vectors (N, D) (float16 is kept, float64 copied to float32), or
                   uint8 images: (N, C, H, W) channel-first, (N, H, W, C) (the channel axis, of 1, 3 or 4,
                   is found) or (N, H, W) grayscale; uint8 (N, D) is read as vectors. Other dtypes (int64,
                   bool, ...) are refused: cast to float32 (or to uint8 for 0..255 images). No NaN or Inf.
    episode_ends   (N,) bool (or 0/1), True at the last row of each episode (the final row always ends
                   one); row i -> i + 1 is a transition unless episode_ends[i]. Instead of it: dones,
                   dones_float, or terminals / terminations / truncations / timeouts (OR-ed together).
    optional       frame_stack (int k: each observation stacks k frames by index), image_layout ('chw' or
                   'hwc'), context, sources, source_names, metadata, observation_low / observation_high:
                   what PassiveDataset.save_npz writes.
                 An uncompressed .npz is memory-mapped; a compressed one is read into memory.
  FOLDER         a .npy folder (sb3-icvf convert): observations.npy and episode_ends.npy as above, plus an
                 optional meta.json (image_layout, frame_stack, metadata); memory-mapped.
  ID or FOLDER   anything else is a local Minari dataset: an id under $MINARI_DATASETS_PATH or a dataset
                 folder; each episode's T + 1 observations are kept (the last ends it); dict observations
                 need --obs-key.
  e.g.  python -c "import numpy as np; np.savez('data.npz', episode_ends=np.arange(1000) % 100 == 99,
            observations=np.random.randn(1000, 4).astype(np.float32))"
        sb3-icvf pretrain --data data.npz --out icvf.pt --steps 2000 --set hidden_dims=[64,64]

config: --preset, then --config FILE (a YAML mapping), then each --set KEY=VALUE in order; a --set value is
  YAML: numbers (1e-3), true / false, lists --set hidden_dims=[64,64] (no spaces, or quote the argument),
  mappings --set "augmentation={{pad: 4}}". {method} keys:{keys}
  (other methods' keys: an unknown key's error lists them).

--out, resuming and --overwrite:
  no file at --out      train from step 0, writing --out every --checkpoint-interval steps and at the end.
  fewer than --steps    resume exactly where it stopped, up to --steps, with the checkpoint's config: --preset,
                        --config and --set may be left out; a key they do give must equal the checkpoint's
                        (a different value is an error naming the key: change it with --overwrite). Under
                        torchrun the global batch is kept (split over the new world size).
  --steps or more       left unchanged (one line on stderr says so; the JSON line has "unchanged": true).
  --overwrite           whatever is at --out (a checkpoint, or any other file) is deleted once the data
                        and config are read, and training starts afresh.

threads: --num-threads 1 (default) runs torch on one CPU thread per process: small networks train fastest
  so, and processes sharing a machine (torchrun ranks, parallel runs) do not fight over its cores.
"""


def pretrain_epilog() -> str:
    """The epilog of ``sb3-icvf pretrain --help``: data formats, config syntax, resume rules, threads."""
    import textwrap

    from sb3_icvf.icvf import ICVFConfig

    keys = textwrap.fill(", ".join(ICVFConfig.field_names()), width=104, initial_indent="  ", subsequent_indent="  ")
    return PRETRAIN_EPILOG.format(method="ICVF", keys="\n" + keys)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sb3-icvf", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    import textwrap

    from sb3_icvf.baselines import METHODS
    from sb3_icvf.experiments.probes import describe_probes
    from sb3_icvf.icvf import PRESETS

    p = sub.add_parser(
        "pretrain",
        help="pre-train an ICVF (or --method vip|cpc|curl|apv) on a local .npz, .npy folder or Minari dataset "
        "(resumes --out)",
        description="Pre-train a representation (the ICVF, or a comparison method) on observations-only data and "
        "write a checkpoint for PretrainedFeaturesExtractor / pretrained_policy_kwargs.",
        epilog=pretrain_epilog(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--method", default="icvf", choices=sorted(METHODS),
                   help="representation learner (default icvf; the others are the paper's comparison methods)")
    p.add_argument("--data", required=True, help=".npz file, .npy folder, Minari dataset id or Minari dataset folder "
                   "(formats below)")
    p.add_argument("--obs-key", default=None, help="key of dict observations in a Minari dataset")
    p.add_argument("--out", required=True, help="checkpoint path (an unfinished one there is resumed; see below)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace whatever is at --out and train from step 0 with this command line's config")
    p.add_argument("--steps", type=int, required=True, help="total gradient steps (a resumed run counts its own)")
    p.add_argument("--config", default=None, help="YAML mapping of the method's config keys")
    p.add_argument("--preset", default=None, choices=sorted(PRESETS))
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override one config key, the value as YAML (repeatable): --set hidden_dims=[64,64]")
    p.add_argument("--num-threads", type=int, default=1,
                   help="torch CPU threads of this process (default 1, fastest for small networks and for several "
                   "processes on a machine; -1: torch's default, one per core)")
    p.add_argument("--log-dir", default=None, help="folder for csv and tensorboard logs")
    p.add_argument("--log-interval", type=int, default=1000)
    p.add_argument("--checkpoint-interval", type=int, default=10_000)
    p.add_argument("--progress", action="store_true", help="show a progress bar")
    p.add_argument(
        "--global-batch-size", type=int, default=None,
        help="samples per step over all ranks (under torchrun: batch_size = this / world size, which must divide it)",
    )
    p.add_argument("--shard", action="store_true", help="under torchrun: each rank samples from its own block of episodes")
    p.add_argument(
        "--dist-timeout", type=float, default=None,
        help="seconds a collective waits for a hung rank before failing (default: $SB3_ICVF_DIST_TIMEOUT or 300)",
    )
    p.set_defaults(func=cmd_pretrain)

    cv = sub.add_parser(
        "convert", help="a .npz or Minari dataset -> a .npy folder (memory-mapped by pretrain, shared by a node's ranks)"
    )
    cv.add_argument("--data", required=True, help=".npz file, Minari dataset id or Minari dataset folder")
    cv.add_argument("--obs-key", default=None, help="key of dict observations in a Minari dataset")
    cv.add_argument("--out", required=True, help="output folder (appears complete or not at all)")
    cv.add_argument("--overwrite", action="store_true", help="replace an existing output")
    cv.set_defaults(func=cmd_convert)

    c = sub.add_parser("collect", help="make a dataset: an env run by a scripted policy (sweep, atari, maze), or "
                       "local game videos (videos)")
    c_sub = c.add_subparsers(dest="env_name", required=True, metavar="FAMILY")
    s = c_sub.add_parser(
        "sweep",
        help="SweepToTop episodes -> a local Minari dataset (--out is its id, under MINARI_DATASETS_PATH) "
        "or a compressed .npz (--out is the file); both load as PassiveDataset or OfflineDataset",
    )
    s.add_argument("--embodiment", default="Shortstick", help="Gripper, Shortstick, Mediumstick or Longstick")
    s.add_argument("--obs", default="State", help="State or Pixels")
    s.add_argument("--policy", default="expert", help="expert, noisy, random, reactive or reactive_noisy")
    s.add_argument("--episodes", type=int, required=True)
    s.add_argument("--out", required=True, help="Minari dataset id (e.g. sweep/shortstick-state-expert-v0) or .npz path")
    s.add_argument("--format", default="minari", help="minari (default) or npz")
    s.add_argument("--variant", default="TestLayout", help="Demo, TestLayout, TestShape, TestColor, TestDynamics, TestAll")
    s.add_argument("--view", default="Allo", help="Allo or Ego")
    s.add_argument("--seed", type=int, default=0, help="episode i is reset with seed + i")
    s.add_argument("--render-size", type=int, default=64, help="frame size of Pixels observations")
    s.add_argument("--noise-std", type=float, default=0.3, help="action noise of the noisy policy")
    s.add_argument("--pause-prob", type=float, default=0.1, help="pause probability of the noisy policy")
    s.add_argument(
        "--state-layout",
        default="native",
        help="State vectors: native (16 floats for the sticks, 17 for the Gripper) or shared (17 for every "
        "body, a stick's finger opening 1.0); ignored with --obs Pixels",
    )
    s.add_argument("--overwrite", action="store_true", help="replace an existing output")
    s.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    s.set_defaults(func=cmd_collect)

    a = c_sub.add_parser(
        "atari",
        help="Atari transitions of a RAM controller or random actions (84x84 frames stored once, read with "
        "frame_stack=4) -> a local Minari dataset (--out is its id) or a .npz (--out is the file)",
    )
    a.add_argument("--game", required=True, help="Pong, Breakout, Seaquest or Qbert (or an ALE id)")
    a.add_argument("--policy", default="controller", help="controller (default) or random")
    a.add_argument("--epsilon", type=float, default=0.05, help="random-action probability of the controller")
    amount = a.add_mutually_exclusive_group(required=True)
    amount.add_argument("--steps", type=int, default=None, help="transitions to record (the last episode is cut)")
    amount.add_argument("--episodes", type=int, default=None, help="whole episodes to record")
    a.add_argument("--out", required=True, help="Minari dataset id (e.g. atari/pong-controller-v0) or .npz path")
    a.add_argument("--format", default="minari", help="minari (default) or npz")
    a.add_argument("--seed", type=int, default=0, help="episode i is reset with seed + i")
    a.add_argument("--sticky-actions", action="store_true", help="repeat the previous action with probability 0.25")
    a.add_argument("--max-episode-steps", type=int, default=None, help="truncate episodes at this many steps")
    a.add_argument("--no-compress", action="store_true", help="write an uncompressed (memory-mappable) .npz")
    a.add_argument("--overwrite", action="store_true", help="replace an existing output")
    a.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    a.set_defaults(func=cmd_collect_atari)

    m = c_sub.add_parser(
        "maze",
        help="PointMaze data, D4RL's maze2d recipe (noisy waypoint PD controller, random goals, no resets) -> "
        "a local Minari dataset (--out is its id) or a compressed .npz (--out is the file)",
    )
    m.add_argument("--maze", default="UMaze", help="UMaze, Open, Medium or Large")
    m.add_argument("--transitions", type=int, default=1_000_000, help="steps of the one long walk")
    m.add_argument("--episode-steps", type=int, default=1000, help="the walk is cut into episodes of this length")
    m.add_argument("--noise-std", type=float, default=0.5, help="std of the Gaussian action noise")
    m.add_argument("--seed", type=int, default=0, help="seed of the env reset and of the noise")
    m.add_argument("--out", required=True, help="Minari dataset id (e.g. maze/pointmaze-umaze-v0) or .npz path")
    m.add_argument("--format", default="minari", help="minari (default) or npz")
    m.add_argument("--overwrite", action="store_true", help="replace an existing output")
    m.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    m.set_defaults(func=cmd_collect_maze)

    e = sub.add_parser(
        "experiment", help="the paper's experiments: list them, run one on a config, or rebuild its report",
        description="The experiments of sb3_icvf.experiments, by name (sb3-icvf experiment list). A config is a "
        "path or a name under zoo_configs/experiments/ (the experiment's smoke config by default); --set "
        "KEY=VALUE overrides an entry (dotted keys for sections, YAML values: --set downstream.alpha=1 --set "
        "seeds=[100,101]). A run resumes: finished stages and units are reused.",
    )
    e_sub = e.add_subparsers(dest="experiment_command", required=True)
    e_sub.add_parser("list", help="each experiment: what it asks, its smoke config and its configs").set_defaults(
        func=cmd_experiment_list)
    for verb, text in (("run", "run an experiment (resumable) and write its results folder"),
                       ("report", "rebuild an experiment's report from its finished units (no training)")):
        r = e_sub.add_parser(verb, help=text, description=text)
        r.add_argument("name", metavar="NAME", help="the experiment (sb3-icvf experiment list)")
        r.add_argument("--config", default=None,
                       help="experiment YAML: a path or a name under zoo_configs/experiments/ (default: its smoke config)")
        r.add_argument("--out", default=None, help="results folder (default results/<config name>)")
        r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a config entry (dotted keys, YAML values; repeatable)")
        r.add_argument("--workers", type=int, default=None, help="parallel processes (overrides the config)")
        if verb == "run":
            r.add_argument("--report-only", action="store_true", help="the same as experiment report")
        r.add_argument("--allow-missing", action="store_true",
                       help="with a report: report the units that have finished, listing the others")
        r.add_argument("--json", default=None, metavar="PATH", help="also write the run's probe values here")
        r.set_defaults(func=cmd_experiment_run, report_only=False)

    pr = sub.add_parser(
        "probe", help="probes of a run's representations and units (sb3-icvf probe list; sb3-icvf probe KIND --help)",
        description="Probes of what a run's representations and trained units hold. sb3-icvf probe list names "
        "them; sb3-icvf probe KIND --help gives a kind's flags.",
        epilog="kinds:\n" + textwrap.indent(describe_probes(), "  "), formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    pr.add_argument("kind", metavar="KIND", help="list, or the probe to run")
    pr.add_argument("args", nargs=argparse.REMAINDER, help="the probe's own arguments")
    pr.set_defaults(func=cmd_probe)

    g = sub.add_parser("gridworld", description="deprecated: sb3-icvf experiment run gridworld")
    g.add_argument("--smoke", action="store_true")
    g.add_argument("--steps", type=int, default=None)
    g.add_argument("--out", default="results/gridworld")
    g.set_defaults(func=cmd_gridworld)

    videos_help = ("local game videos (mp4, webm, mkv) listed in a YAML/CSV manifest -> a PassiveDataset .npz of "
                   "84x84 grayscale frames, 4 stacked by index (video i is {video-dir}/{video_id}.mp4|webm|mkv)")
    _add_videos_arguments(c_sub.add_parser("videos", help=videos_help, description=videos_help))
    old = sub.add_parser("videos", description=f"deprecated: {videos_help}; the same as sb3-icvf collect videos")
    _add_videos_arguments(old)
    old.set_defaults(func=cmd_videos_deprecated)
    return parser


def _add_videos_arguments(v: argparse.ArgumentParser) -> None:
    """The flags of ``collect videos`` (and of its older spelling ``videos``)."""
    v.add_argument("--manifest", required=True, help="YAML or CSV: game, video_id, clip_window, start_frame, "
                   "end_frame, frame_skip (e.g. zoo_configs/atari_youtube_videos.yaml)")
    v.add_argument("--video-dir", required=True, help="folder holding {video_id}.mp4 / .webm / .mkv")
    v.add_argument("--out", required=True, help="output .npz (written atomically)")
    v.add_argument("--games", default=None, help="comma-separated games of the manifest to keep (default all)")
    v.add_argument("--frame-stack", type=int, default=4, help="frames per observation, stacked by index")
    v.add_argument("--size", type=int, default=84, help="output frame size (square)")
    v.add_argument("--strict", action="store_true", help="a missing or unreadable video is an error, not skipped")
    v.add_argument("--compress", action="store_true", help="compress the npz (then it is not memory-mapped)")
    v.add_argument("--overwrite", action="store_true", help="replace an existing output")
    v.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    v.set_defaults(func=cmd_videos)


def _command_label(args: argparse.Namespace) -> str:
    """``sb3-icvf pretrain``, ``sb3-icvf experiment run``, ``sb3-icvf probe maze``: who an error line is from."""
    words = [args.command]
    if args.command == "experiment":
        words.append(args.experiment_command)
    elif args.command == "probe":
        words.append(args.kind)
    return " ".join(["sb3-icvf", *words])


def main(argv: list[str] | None = None) -> int:
    """Run the ``sb3-icvf`` command line ``argv`` (default ``sys.argv[1:]``): bad input is one line on stderr,
    exit status 2."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, FileExistsError, KeyError, TypeError) as exc:
        print(f"{_command_label(args)}: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # a failed collective (sb3_icvf.distributed.CollectiveError) names its cause
        if type(exc).__name__ != "CollectiveError":
            raise
        print(f"{_command_label(args)}: error: {exc}", file=sys.stderr)
        return 1


def experiment_script(name: str, argv: list[str] | None = None) -> int:
    """What ``scripts/<experiment>.py`` runs: ``sb3-icvf experiment run NAME`` with the script's arguments
    (default ``sys.argv[1:]``); a failure (one line on stderr) exits with its status, as the command does."""
    code = main(["experiment", "run", name, *(sys.argv[1:] if argv is None else argv)])
    if code:
        raise SystemExit(code)
    return code


__all__ = [
    "PRETRAIN_EPILOG",
    "SET_EXAMPLE",
    "SET_SYNTAX",
    "build_parser",
    "cmd_collect",
    "cmd_collect_atari",
    "cmd_collect_maze",
    "cmd_convert",
    "cmd_experiment_list",
    "cmd_experiment_run",
    "cmd_gridworld",
    "cmd_pretrain",
    "cmd_probe",
    "cmd_videos",
    "cmd_videos_deprecated",
    "experiment_config",
    "experiment_config_dirs",
    "experiment_configs",
    "experiment_script",
    "main",
    "parse_set_items",
    "pretrain_epilog",
    "resolve_experiment_config",
    "set_num_threads",
]


if __name__ == "__main__":
    sys.exit(main())
