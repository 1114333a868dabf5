"""The thin scripts' shared entry (``scripts/<experiment>.py``): parse the command line, load the config
with its ``--set`` overrides, run, print the table."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from sb3_icvf.data.io import write_json
from sb3_icvf.experiments.framework.config import apply_overrides, read_yaml


def run_experiment_script(
    argv: list[str] | None, doc: str, config_cls: Any, run: Callable[..., dict[str, Any]], outputs: str,
    *, report_only: bool = False, allow_missing: bool = False, json_key: str | None = None,
) -> int:
    """``--config``, ``--out``, ``--workers``, ``--set`` (and ``--report-only``, with ``allow_missing`` also
    ``--allow-missing``; with ``json_key``, ``--json PATH`` also writes that entry of the run's result,
    e.g. its probes)."""
    import argparse

    parser = argparse.ArgumentParser(description=doc.split("\n")[0])
    parser.add_argument("--config", required=True, help="experiment YAML (zoo_configs/experiments/*.yml)")
    parser.add_argument("--out", default=None, help="results folder (default results/<name>)")
    parser.add_argument("--workers", type=int, default=None, help="parallel processes (overrides the config)")
    if report_only:
        parser.add_argument("--report-only", action="store_true",
                            help="rebuild the report from the finished units in OUT/runs (no training)")
    if report_only and allow_missing:
        parser.add_argument("--allow-missing", action="store_true",
                            help="with --report-only: report the units that have finished, listing the others")
    if json_key:
        parser.add_argument("--json", default=None, metavar="PATH", help=f"also write the run's {json_key} here")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config entry")
    args = parser.parse_args(argv)
    path = Path(args.config)
    if not path.is_file():
        parser.error(f"config {path} does not exist")
    try:
        cfg = config_cls.from_dict(apply_overrides(read_yaml(path), args.set))
    except ValueError as err:
        parser.error(str(err))
    if args.workers is not None:
        cfg.workers = args.workers
    out = args.out or f"results/{cfg.name}"
    kwargs = {"report_only": True} if getattr(args, "report_only", False) else {}
    if getattr(args, "allow_missing", False):
        if not kwargs:
            parser.error("--allow-missing needs --report-only")
        kwargs["allow_missing"] = True
    result = run(cfg, out, **kwargs)
    if json_key and args.json:
        write_json(Path(args.json), result[json_key])
    print(result["table"])
    print(f"results in {out}/ ({outputs})")
    return 0


__all__ = ["run_experiment_script"]
