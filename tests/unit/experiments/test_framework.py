"""The experiment framework: config loading and ``--set`` overrides, the registry (an unknown name lists the
valid ones), every registered experiment against the protocol, finished units and the report helpers."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from sb3_icvf.experiments import EXPERIMENTS, Experiment, get_experiment
from sb3_icvf.experiments.framework import units
from sb3_icvf.experiments.framework.arms import ArmRegistry
from sb3_icvf.experiments.framework.config import (
    Sections,
    apply_overrides,
    check_arm_settings,
    load_config,
    sections_from_dict,
)
from sb3_icvf.experiments.framework.report import (
    arms_by_tasks,
    markdown_table,
    read_metrics,
    summary_entries,
    write_metrics_csv,
    write_summary,
)

ROOT = Path(__file__).resolve().parents[3]
CONFIGS = ROOT / "zoo_configs" / "experiments"


@dataclasses.dataclass
class _Inner:
    hidden_dims: list = dataclasses.field(default_factory=lambda: [8])
    alpha: float = 1.0


@dataclasses.dataclass
class _Outer(Sections):
    SECTIONS = {"inner": _Inner}

    name: str = "toy"
    seeds: list = dataclasses.field(default_factory=lambda: [0])
    inner: _Inner = dataclasses.field(default_factory=_Inner)


def test_overrides_are_dotted_yaml_values() -> None:
    values = apply_overrides({"inner": {"alpha": 1}}, ["inner.alpha=0.5", "seeds=[1, 2]", "inner.hidden_dims=[64,64]",
                                                       "new.deep.key=true"])
    assert values == {"inner": {"alpha": 0.5, "hidden_dims": [64, 64]}, "seeds": [1, 2], "new": {"deep": {"key": True}}}
    with pytest.raises(ValueError, match=r"KEY=VALUE.*hidden_dims=\[64,64\].*'alpha'"):
        apply_overrides({}, ["alpha"])
    with pytest.raises(ValueError, match="--set seeds.x: 'seeds' is not a section"):
        apply_overrides({"seeds": [0]}, ["seeds.x=1"])
    with pytest.raises(ValueError, match=r"--set seeds: the value '\[0, 1' is not YAML"):
        apply_overrides({}, ["seeds=[0, 1"])


def test_load_config_reads_yaml_and_overrides(tmp_path: Path) -> None:
    path = tmp_path / "c.yml"
    path.write_text("name: mine\ninner: {alpha: 2.0}\n")
    cfg = load_config(_Outer, path, ["inner.hidden_dims=[64,64]"])
    assert cfg == _Outer(name="mine", inner=_Inner(hidden_dims=[64, 64], alpha=2.0))
    assert _Outer.from_dict(cfg.to_dict()) == cfg and _Outer.from_yaml(path).inner.alpha == 2.0
    with pytest.raises(ValueError, match=r"unknown inner keys \['alfa'\]; valid keys: \['hidden_dims', 'alpha'\]"):
        load_config(_Outer, path, ["inner.alfa=1"])
    with pytest.raises(ValueError, match="unknown experiment config keys"):
        sections_from_dict(_Outer, {"nmae": "x"}, _Outer.SECTIONS)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_config(_Outer, tmp_path / "missing.yml")


def test_arm_settings_and_registry_checks() -> None:
    check_arm_settings({"a": {"mode": "frozen"}}, ("mode", "steps"), {"mode": ("frozen", "finetuned")})
    with pytest.raises(ValueError, match="unknown arm_settings keys \\['x'\\] for 'a'; valid: mode, steps"):
        check_arm_settings({"a": {"x": 1}}, ("mode", "steps"), {})
    with pytest.raises(ValueError, match="unknown mode of a 'warm'"):
        check_arm_settings({"a": {"mode": "warm"}}, ("mode",), {"mode": ("frozen",)})

    def check(name: str, spec: int) -> None:
        if spec < 0:
            raise ValueError(f"bad arm spec {spec}")

    arms = ArmRegistry({"none": 0}, check)
    arms.register("one", 1)
    assert dict(arms) == {"none": 0, "one": 1}
    with pytest.raises(ValueError, match="already registered"):
        arms.register("one", 2)
    with pytest.raises(ValueError, match="bad arm spec"):
        arms.register("two", -1)


def test_unknown_experiment_lists_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="unknown experiment 'embodyment_swap'; valid: atari, embodiment_swap, "
                                         "gridworld, maze, offline_sanity"):
        get_experiment("embodyment_swap")


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_every_experiment_follows_the_protocol(name: str) -> None:
    exp = get_experiment(name)
    assert isinstance(exp, Experiment) and exp.name == name
    assert exp.summary and "\n" not in exp.summary and exp.outputs and "summary.json" in exp.outputs
    cls = exp.config_cls
    assert dataclasses.is_dataclass(cls) and callable(cls.from_dict)
    cfg = cls()
    assert cls.from_dict(cfg.to_dict()).to_dict() == cfg.to_dict()
    if exp.smoke_config:
        smoke = load_config(cls, CONFIGS / exp.smoke_config)
        assert isinstance(smoke, cls)
    else:
        assert isinstance(cls.smoke(), cls)
    if not exp.report_only:
        with pytest.raises(ValueError, match="no report-only mode"):
            exp.run(cfg, Path("unused"), report_only=True)


def test_listing_the_experiments_imports_no_experiment_package() -> None:
    import subprocess
    import sys

    code = ("import sys; from sb3_icvf.experiments import EXPERIMENTS; print(sorted(EXPERIMENTS)); "
            "loaded = [m for m in sys.modules for e in EXPERIMENTS if m.startswith('sb3_icvf.experiments.' + e)]; "
            "assert not loaded, loaded")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_finished_units_and_unit_reuse(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    runs = tmp_path / "runs"
    runs.mkdir()
    (runs / "a.json").write_text(json.dumps({"key": "k1", "rows": [{"seconds": 1.0}]}))
    paths = [runs / "a.json", runs / "b.json"]
    logs: list[str] = []
    assert [u["key"] for u in units.finished_units(paths, runs, allow_missing=True, log=logs.append)] == ["k1"]
    assert "b.json" in logs[0]
    with pytest.raises(FileNotFoundError, match="1 units have not run yet"):
        units.finished_units(paths, runs, allow_missing=False)
    with pytest.raises(FileNotFoundError, match="none has: no finished units"):
        units.finished_units([runs / "b.json"], runs, allow_missing=True)
    assert units.run_unit(runs / "a.json", "k1", lambda: pytest.fail("recomputed"))["key"] == "k1"
    made = units.run_unit(runs / "a.json", "k2", lambda: {"key": "k2", "rows": []})
    assert "recomputing" in capsys.readouterr().out
    assert made["key"] == "k2" and "provenance" in json.loads((runs / "a.json").read_text())


def test_report_helpers(tmp_path: Path) -> None:
    rows = [{"task": "t", "arm": "a", "seed": s, "step": 10, "score": 0.25 * s, "seconds": 1.0} for s in (1, 2)]
    write_metrics_csv(rows, tmp_path / "m.csv")
    assert [r["score"] for r in read_metrics(tmp_path / "m.csv")] == ["0.25", "0.5"]
    results = [{"task": "t", "arm": "a", "seed": r["seed"], "final": r["score"], "rows": [r]} for r in rows]
    summary, lines = arms_by_tasks(results, ["a", "b"], ["t"], ["T"], metric="score", digits=2, seeds=3)
    assert summary == {**summary_entries("t", "a", [0.25, 0.5]), "t/a/curve_mean": 0.375}
    assert lines[0] == "| arm | T | T (mean over evaluations) |" and lines[1] == "|---|---|---|"
    assert lines[2] == "| a | 0.38 +- 0.12 (n=2) | 0.38 +- 0.12 |" and lines[3] == "| b | - | - |"
    assert markdown_table(["x", "y"], [["1", "2"]]) == ["| x | y |", "|---|---|", "| 1 | 2 |"]
    seconds = write_summary(dict(summary), tmp_path, results, 0.0)
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written["unit_seconds"] == 2.0 and written["seconds"] == seconds
    again = write_summary(dict(summary), tmp_path, results, 0.0, report_only=True)
    assert json.loads((tmp_path / "summary.json").read_text())["report_seconds"] == again


def test_old_import_paths_still_work() -> None:
    from sb3_icvf.experiments import cache, common, maze_probes
    from sb3_icvf.experiments.framework import cache as framework_cache
    from sb3_icvf.experiments.maze import probes

    assert cache is framework_cache and maze_probes is probes
    assert common.apply_overrides is apply_overrides and callable(common.run_experiment_script)


def test_every_experiment_has_a_smoke_config_that_loads() -> None:
    """`sb3-icvf experiment run NAME` without --config runs the smoke config: it exists and loads; the gridworld's
    and the offline sanity check's are their config classes' ``smoke()`` sizes."""
    from sb3_icvf.experiments import EXPERIMENTS
    from sb3_icvf.experiments.framework.config import load_config

    configs = Path(__file__).resolve().parents[3] / "zoo_configs" / "experiments"
    for name, experiment in EXPERIMENTS.items():
        assert experiment.smoke_config, f"{name} has no smoke config"
        cfg = load_config(experiment.config_cls, configs / experiment.smoke_config, [])
        if hasattr(experiment.config_cls, "smoke"):
            assert cfg == experiment.config_cls.smoke(), name
