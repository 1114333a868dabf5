"""The one command line: ``sb3-icvf experiment list|run|report``, ``sb3-icvf probe list|KIND``, ``collect
videos``; bad names end in one line listing the valid ones (exit status 2); the scripts are thin (no import-path
edits, no sibling imports) and the zoo's modules import in either order."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from sb3_icvf.cli import build_parser, cmd_videos, cmd_videos_deprecated, main, resolve_experiment_config
from sb3_icvf.experiments import EXPERIMENTS
from sb3_icvf.experiments.probes import PROBES

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "zoo_configs" / "experiments"
#: the embodiment swap's smoke config at sizes that take seconds
TINY_SWAP = ["--set", "seeds=[0]", "--set", "arms=[none,icvf_cross]", "--set", "data.frames=600",
             "--set", "pretrain.steps=5", "--set", "downstream.steps=10", "--set", "downstream.eval_interval=10",
             "--set", "downstream.eval_episodes=1", "--set", "downstream.transitions=100"]


def _one_line_error(capsys: pytest.CaptureFixture[str], command: str) -> str:
    """The single stderr line of a failed command, from ``command`` (no traceback)."""
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith(f"{command}: error: "), err
    return err


# ----------------------------------------------------------------------------- experiment
def test_experiment_list_names_each_experiment_and_its_configs(capsys):
    assert main(["experiment", "list"]) == 0
    configs: dict[str, str] = {}
    for line in capsys.readouterr().out.splitlines():
        if not line.startswith(" "):
            name = line.split(":", 1)[0]
            assert line == f"{name}: {EXPERIMENTS[name].summary}"
        elif line.strip().startswith("configs: "):
            configs[name] = line
    assert set(configs) == set(EXPERIMENTS)
    assert "embodiment_swap_smoke" in configs["embodiment_swap"] and "antmaze_smoke" in configs["maze"]
    assert "pointmaze_cpu" in configs["maze"] and "atari_smoke" in configs["atari"]
    assert "antmaze_smoke" not in configs["embodiment_swap"]  # a config is listed under the experiment reading it


def test_a_config_is_a_path_or_a_bare_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a user's folder: the name is found in the checkout the package runs from
    smoke = CONFIGS / "embodiment_swap_smoke.yml"
    assert resolve_experiment_config("embodiment_swap_smoke").resolve() == smoke
    assert resolve_experiment_config("embodiment_swap_smoke.yml").resolve() == smoke
    assert resolve_experiment_config(str(smoke)) == smoke
    (tmp_path / "zoo_configs" / "experiments").mkdir(parents=True)  # the working folder's own come first
    (tmp_path / "zoo_configs" / "experiments" / "embodiment_swap_smoke.yml").write_text("name: mine\n")
    assert resolve_experiment_config("embodiment_swap_smoke").resolve() == (
        tmp_path / "zoo_configs" / "experiments" / "embodiment_swap_smoke.yml")
    with pytest.raises(FileNotFoundError, match="config nope not found"):
        resolve_experiment_config("nope")


def test_experiment_run_then_report_a_tiny_smoke(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["--out", str(out), "--set", f"cache_dir={tmp_path / 'cache'}", *TINY_SWAP]
    assert main(["experiment", "run", "embodiment_swap", *args]) == 0  # the smoke config by default
    printed = capsys.readouterr().out
    assert "| icvf_cross |" in printed and f"results in {out}/" in printed
    for name in ("config.yaml", "metrics.csv", "table.md", "summary.json"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["gripper/icvf_cross/n_seeds"] == 1
    (out / "table.md").unlink()
    assert main(["experiment", "report", "embodiment_swap", "--config", "embodiment_swap_smoke", *args,
                 "--json", str(tmp_path / "probes.json")]) == 0
    assert (out / "table.md").is_file() and json.loads((tmp_path / "probes.json").read_text())
    assert json.loads((out / "summary.json").read_text())["seconds"] == summary["seconds"]  # the run's, kept


@pytest.mark.parametrize("verb", ["run", "report"])
def test_an_unknown_experiment_lists_the_valid_ones(capsys, verb):
    assert main(["experiment", verb, "embodiment_swop"]) == 2
    err = _one_line_error(capsys, f"sb3-icvf experiment {verb}")
    assert "unknown experiment 'embodiment_swop'" in err
    for name in EXPERIMENTS:
        assert name in err


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--config", "missing_config"], ["config missing_config not found", "sb3-icvf experiment list"]),
        (["--set", "downstream.alfa=1"], ["unknown downstream keys ['alfa']"]),
        (["--set", "seeds"], ["--set needs KEY=VALUE"]),
        (["--allow-missing"], ["--allow-missing needs --report-only"]),
    ],
)
def test_bad_experiment_input_is_one_line(tmp_path, capsys, extra, words):
    assert main(["experiment", "run", "embodiment_swap", "--out", str(tmp_path / "o"), *extra]) == 2
    err = _one_line_error(capsys, "sb3-icvf experiment run")
    for word in words:
        assert word in err, err
    assert not (tmp_path / "o").exists()


def test_report_of_an_experiment_without_a_report_mode(capsys):
    name = next(n for n, e in EXPERIMENTS.items() if not e.report_only)
    assert main(["experiment", "report", name]) == 2
    assert "has no report-only mode" in _one_line_error(capsys, "sb3-icvf experiment report")


# ----------------------------------------------------------------------------- probe
def test_probe_list_names_every_probe(capsys):
    assert main(["probe", "list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split()[0] for line in lines] == list(PROBES)
    assert all(len(line.split(None, 1)) == 2 for line in lines)  # each with its one-line summary


def test_an_unknown_probe_lists_the_valid_ones(capsys):
    assert main(["probe", "value_heads", "--config", "x.yml"]) == 2
    err = _one_line_error(capsys, "sb3-icvf probe value_heads")
    assert "unknown probe 'value_heads'" in err
    for kind in PROBES:
        assert kind in err


@pytest.mark.parametrize("kind", list(PROBES))
def test_each_probe_has_its_own_help(capsys, kind):
    with pytest.raises(SystemExit) as exit_info:
        main(["probe", kind, "--help"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: sb3-icvf probe {kind} ")


def test_a_probe_of_a_missing_config_is_argparse_s_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["probe", "value_head", "--config", "missing_config"])
    assert exit_info.value.code == 2
    assert "config missing_config not found" in capsys.readouterr().err


# ----------------------------------------------------------------------------- collect, aliases
def test_videos_is_a_collect_family_and_the_old_spelling_still_parses():
    common = ["--manifest", "m.yaml", "--video-dir", "v", "--out", "o.npz"]
    new = build_parser().parse_args(["collect", "videos", *common])
    old = build_parser().parse_args(["videos", *common])
    assert vars(new).keys() - {"env_name"} == vars(old).keys() - {"env_name"}
    assert new.func is cmd_videos and old.func is cmd_videos_deprecated


def test_the_old_videos_spelling_says_its_new_name(tmp_path, capsys):
    code = main(["videos", "--manifest", str(tmp_path / "m.yaml"), "--video-dir", str(tmp_path), "--out",
                 str(tmp_path / "o.npz")])  # the manifest is missing: an error after the deprecation line
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and err[0] == "sb3-icvf videos is deprecated; use sb3-icvf collect videos"
    assert "manifest not found" in err[1]


def test_the_help_lists_one_command_per_job(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    listed = [line.split()[0] for line in text.split("positional arguments:")[1].split("options:")[0].splitlines()
              if line.startswith("    ") and not line.startswith("     ")]
    assert listed == ["pretrain", "convert", "collect", "experiment", "probe"]


# ----------------------------------------------------------------------------- scripts and imports
def _tracked_python_files() -> list[Path]:
    """The repository's .py files: tracked, and new ones git does not ignore."""
    try:
        names = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "*.py"], cwd=ROOT, capture_output=True, text=True, check=True,
                               timeout=60).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [ROOT / n for n in names if (ROOT / n).is_file()]


def test_no_python_file_edits_the_import_path():
    needle = "sys." + "path"  # spelled apart, so this file does not match itself
    hits = [f"{p.relative_to(ROOT)}:{i}" for p in _tracked_python_files()
            for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1) if needle in line]
    assert hits == []


def test_scripts_import_no_sibling_script():
    """A script run as a file (``python scripts/x.py``) cannot import ``scripts.y``: what two share is in the package."""
    for path in sorted((ROOT / "scripts").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                assert node.module.split(".")[0] != "scripts", f"{path.name} imports {node.module}"
            if isinstance(node, ast.Import):
                assert all(a.name.split(".")[0] != "scripts" for a in node.names), path.name


@pytest.mark.parametrize(
    "how", [["scripts/bench_distributed.py"], ["scripts/value_head_probe.py"], ["-m", "scripts.maze_probes"],
            ["-m", "scripts.embodiment_swap"]],
    ids=lambda how: " ".join(how),
)
def test_scripts_run_as_files_and_as_modules(how):
    proc = subprocess.run([sys.executable, *how, "--help"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: ")


@pytest.mark.parametrize("first", ["sb3_icvf.zoo.pretrain", "sb3_icvf.zoo.cli"])
def test_the_zoo_modules_import_in_either_order(first):
    second = "sb3_icvf.zoo.cli" if first == "sb3_icvf.zoo.pretrain" else "sb3_icvf.zoo.pretrain"
    code = f"import {first}, {second}; from {second} import __all__ as names; print(len(names))"
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr


def test_the_zoo_has_no_import_circle():
    """Not even inside functions: ``pretrain`` reads the zoo's YAML files through ``conf``, not through ``cli``."""
    zoo = ROOT / "sb3_icvf" / "zoo"

    def imports(name: str) -> set[str]:
        tree = ast.parse((zoo / f"{name}.py").read_text())
        return {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}

    assert "sb3_icvf.zoo.cli" not in imports("pretrain")
    assert "sb3_icvf.zoo.cli" not in imports("conf") and "sb3_icvf.zoo.pretrain" not in imports("conf")


def test_allow_missing_reaches_the_maze_report_and_is_refused_elsewhere(tmp_path, capsys, monkeypatch):
    import sb3_icvf.experiments.maze as maze

    seen: dict = {}

    def fake_run_maze(cfg, out, log=print, **kwargs):
        seen.update(kwargs)
        return {"summary": {}, "table": "| partial |"}

    monkeypatch.setattr(maze, "run_maze", fake_run_maze)
    assert main(["experiment", "report", "maze", "--out", str(tmp_path / "m"), "--allow-missing"]) == 0
    assert seen == {"report_only": True, "allow_missing": True}
    capsys.readouterr()
    assert main(["experiment", "report", "embodiment_swap", "--out", str(tmp_path / "e"), "--allow-missing"]) == 2
    assert "cannot report a partial run" in _one_line_error(capsys, "sb3-icvf experiment report")
