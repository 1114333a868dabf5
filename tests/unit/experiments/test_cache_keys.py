"""Cache keys from meaning: settings and stage versions decide them, source bytes never do; every method's
settings reach its pre-training; reused files made by other code are named in one line."""

from __future__ import annotations

import ast
import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest
import yaml

import sb3_icvf.experiments.atari as ax
import sb3_icvf.experiments.embodiment_swap as es
import sb3_icvf.experiments.maze as mx
from sb3_icvf.experiments import cache

ROOT = Path(__file__).resolve().parents[3]
CONFIGS = ROOT / "zoo_configs" / "experiments"
OTHER_METHODS = ("vip", "cpc", "curl", "apv")


def swap_cfg(tmp_path: Path, **pretrain: Any) -> es.SwapConfig:
    values = yaml.safe_load((CONFIGS / "embodiment_swap_smoke.yml").read_text())
    values["cache_dir"] = str(tmp_path)
    values["arms"] = ["none", "icvf_cross", *(f"{m}_cross" for m in OTHER_METHODS)]
    values["pretrain"].update(pretrain)
    return es.SwapConfig.from_dict(values)


def swap_keys(cfg: es.SwapConfig) -> dict[str, str]:
    keys = {f"pretrain/{a}": es.pretrain_path(cfg, a, 0).name for a in cfg.arms if es.pretrains(a)}
    keys |= {f"unit/{a}": es.unit_key(cfg, a, 0) for a in cfg.arms}
    keys |= {f"data/{s['policy']}": es.data_path(Path("."), s).name for s in es.collect_specs(cfg.data, "Gripper")}
    return keys


def test_meaningful_drops_defaults_so_a_new_option_keeps_old_keys() -> None:
    @dataclasses.dataclass
    class Old:
        x: int = 1
        items: list = dataclasses.field(default_factory=list)
        description: str = ""

    @dataclasses.dataclass
    class New:
        x: int = 1
        items: list = dataclasses.field(default_factory=list)
        description: str = ""
        added: float = 0.5  # an option added later, at its default

    assert cache.meaningful(Old(x=3)) == {"x": 3}
    assert cache.cache_key("s", 1, Old(x=3, description="a")) == cache.cache_key("s", 1, New(x=3, description="b"))
    assert cache.cache_key("s", 1, Old(x=3)) != cache.cache_key("s", 1, New(x=3, added=0.7))
    assert cache.cache_key("s", 1, Old(x=3)) != cache.cache_key("s", 2, Old(x=3))  # a bumped version
    assert cache.cache_key("s", 1, Old(x=3)) != cache.cache_key("t", 1, Old(x=3))
    assert cache.meaningful(Old(items=[1]), x=9) == {"items": [1], "x": 9}
    with pytest.raises(ValueError, match="CACHE_VERSION"):
        cache.cache_key("s", 0, {})


def test_keys_do_not_read_source_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An edited comment (any change of the sources' bytes) keeps every key."""
    cfg = swap_cfg(tmp_path)
    before = swap_keys(cfg)
    monkeypatch.setattr(cache, "code_version", lambda *m: "edited00000")
    cache.provenance.cache_clear()
    try:
        assert swap_keys(cfg) == before
    finally:
        cache.provenance.cache_clear()


def test_no_experiment_module_hashes_source_for_a_key() -> None:
    """``code_version`` is provenance only: no experiment module calls it."""
    for path in sorted((ROOT / "sb3_icvf" / "experiments").rglob("*.py")):
        if path.name == "cache.py":
            continue
        calls = [n for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Call)
                 and getattr(n.func, "id", getattr(n.func, "attr", None)) == "code_version"]
        assert not calls, f"{path.name} calls code_version"


@pytest.mark.parametrize("method", ["icvf", *OTHER_METHODS])
def test_a_methods_settings_change_its_keys_only(tmp_path: Path, method: str) -> None:
    base = swap_keys(swap_cfg(tmp_path))
    over = {"icvf": {"hidden_dims": [64, 64], "batch_size": 64}} if method == "icvf" else \
        {"methods": {method: {"learning_rate": 1.23e-4}}}
    changed = swap_keys(swap_cfg(tmp_path, **over))
    arm = f"{method}_cross"
    assert changed[f"pretrain/{arm}"] != base[f"pretrain/{arm}"] and changed[f"unit/{arm}"] != base[f"unit/{arm}"]
    same = {k for k in base if base[k] == changed[k]}
    assert same == set(base) - {f"pretrain/{arm}", f"unit/{arm}"}  # data, none and the other methods keep theirs


class _Captured(Exception):
    pass


def _capture(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, dict[str, Any]]]:
    """Make ``make_pretrainer`` record (method, config) and stop there (where it is defined and re-exported)."""
    import sb3_icvf.baselines as baselines
    import sb3_icvf.methods as methods

    seen: list[tuple[str, dict[str, Any]]] = []

    def fake(method: str, dataset: Any, config: Any = None, **kwargs: Any) -> Any:
        seen.append((method, dict(config or {})))
        raise _Captured

    monkeypatch.setattr(methods, "make_pretrainer", fake)
    monkeypatch.setattr(baselines, "make_pretrainer", fake)
    return seen


@pytest.mark.parametrize("method", OTHER_METHODS)
def test_every_methods_settings_reach_its_pretraining(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                      method: str) -> None:
    seen = _capture(monkeypatch)
    settings = {"learning_rate": 1.23e-4, "batch_size": 16}
    # the embodiment swap
    monkeypatch.setattr(es.stages, "passive_frames", lambda cfg, bodies: None)
    cfg = swap_cfg(tmp_path, methods={method: settings})
    with pytest.raises(_Captured):
        es.pretrain_one(cfg.to_dict(), f"{method}_cross", 0)
    # the maze experiment
    class _Data:
        def passive(self) -> None:
            return None

    monkeypatch.setattr(mx.stages, "load_dataset", lambda cfg, name: _Data())
    mcfg = mx.MazeConfig.from_yaml(CONFIGS / "antmaze_smoke.yml")
    mcfg = mx.MazeConfig.from_dict({**mcfg.to_dict(), "cache_dir": str(tmp_path), "arms": ["none", method],
                                    "pretrain": {**mcfg.to_dict()["pretrain"], "methods": {method: settings}}})
    with pytest.raises(_Captured):
        mx.pretrain_one(mcfg.to_dict(), mcfg.datasets[0], method, 0)
    # the Atari experiment (its shared settings first, the method's own over them)
    monkeypatch.setattr(ax.PassiveDataset, "from_npz", staticmethod(lambda path: None))
    acfg = ax.AtariConfig.from_yaml(CONFIGS / "atari_smoke.yml").to_dict()
    acfg.update(cache_dir=str(tmp_path), arms=["none", method])
    acfg["pretrain"]["methods"] = {method: settings}
    with pytest.raises(_Captured):
        ax.pretrain_one(acfg, "Pong", method, 0, 3)
    assert [m for m, _ in seen] == [method] * 3
    for _, config in seen:
        assert {k: config[k] for k in settings} == settings


def test_bad_method_settings_are_errors_when_the_config_loads(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="pretrain settings of method 'vip'.*learnin_rate"):
        swap_cfg(tmp_path, methods={"vip": {"learnin_rate": 1e-4}})
    with pytest.raises(ValueError, match=r"unknown methods \['byol'\]"):
        swap_cfg(tmp_path, methods={"byol": {}})
    with pytest.raises(ValueError, match="pretrain.icvf"):
        swap_cfg(tmp_path, methods={"icvf": {}})


def test_reuse_across_code_versions_is_one_line(tmp_path: Path) -> None:
    lines: list[str] = []
    path = tmp_path / "data.npz"
    path.write_bytes(b"x")
    assert cache.reuse_file(path, lines.append) and len(lines) == 1 and "before provenance" in lines[0]
    assert cache.reuse_file(path, lines.append) and len(lines) == 1  # once per file and process
    other = tmp_path / "other.npz"
    other.write_bytes(b"x")
    cache.record_provenance(other)
    assert cache.reuse_file(other, lines.append) and len(lines) == 1  # made by this code: nothing to say
    third = tmp_path / "third.npz"
    third.write_bytes(b"x")
    cache.provenance_path(third).write_text(json.dumps({"commit": "abc", "code": "0" * 12}))
    assert cache.reuse_file(third, lines.append) and "by other code (commit abc" in lines[-1]
    assert not cache.reuse_file(tmp_path / "missing.npz", lines.append)
    assert "recomputing" in cache.stale_unit_line(tmp_path / "u.json", {"key": "old"}, "new")


def test_a_finished_unit_of_an_old_key_is_recomputed_with_a_line(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = swap_cfg(tmp_path)
    out = tmp_path / "out"
    path = es.unit_path(out, "none", 0)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"key": "0123456789ab"}))
    monkeypatch.setattr(es.stages, "make_env", lambda data: (_ for _ in ()).throw(_Captured()))
    with pytest.raises(_Captured):
        es.downstream_one(cfg.to_dict(), str(out), "none", 0)
    assert "none-s0.json was made under key 0123456789ab" in capsys.readouterr().out
