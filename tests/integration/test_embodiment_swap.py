"""The embodiment-swap experiment: the smoke config end to end, caching and resume, bad input."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from sb3_icvf.experiments import embodiment_swap as es

SMOKE = Path(__file__).resolve().parents[2] / "zoo_configs" / "experiments" / "embodiment_swap_smoke.yml"


def _smoke(tmp_path: Path) -> es.SwapConfig:
    values = yaml.safe_load(SMOKE.read_text())
    values["cache_dir"] = str(tmp_path / "cache")
    return es.SwapConfig.from_dict(values)


def test_smoke_config_runs_writes_results_and_resumes(tmp_path: Path) -> None:
    cfg = _smoke(tmp_path)
    out = tmp_path / "out"
    result = es.run_embodiment_swap(cfg, out, log=lambda _: None)
    for name in ("config.yaml", "metrics.csv", "table.md", "summary.json", "learning_curves.png",
                 "vzz_expert_episode.png", "probes.json", "final_scores.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    for arm in cfg.arms:
        assert summary[f"gripper/{arm}/n_seeds"] == len(cfg.seeds)
        assert 0.0 <= summary[f"gripper/{arm}/mean"] <= 1.0
        assert summary[f"gripper/{arm}/std"] >= 0.0
    rows = es.read_metrics(out / "metrics.csv")
    evals = sum(es.arm_setting(cfg.downstream, a)["steps"] // cfg.downstream.eval_interval for a in cfg.arms)
    assert len(rows) == len(cfg.seeds) * evals
    assert max(int(r["step"]) for r in rows if r["arm"] == "bc_expert") == 600  # a per-arm step count
    # a variant arm reuses its source's pre-training and gets its own setting
    assert es.pretrain_path(cfg, "icvf_cross_frozen", 0) == es.pretrain_path(cfg, "icvf_cross", 0)
    assert {r["arm"] for r in rows} == set(cfg.arms)
    assert "| icvf_cross |" in result["table"] and "raw_state" in result["table"]
    # the labelled subsample has the configured size; the oracle uses every Gripper transition
    runs = {p.stem: json.loads(p.read_text()) for p in (out / "runs").glob("*.json")}
    assert runs["none-s0"]["labelled"] == cfg.downstream.transitions
    assert runs["oracle-s0"]["labelled"] > cfg.downstream.transitions
    assert runs["icvf_cross_frozen-s0"]["setting"]["mode"] == "frozen"
    assert runs["icvf_cross-s0"]["setting"]["mode"] == "regularised"
    assert runs["icvf_cross_raw-s0"]["setting"]["raw_state"] is True
    assert "frozen, shared, [s, phi(s)]" in result["table"]
    # the value-head probe reads the run's checkpoints (the script, as a user runs it after the experiment)
    from scripts import value_head_probe

    conf = tmp_path / "smoke.yml"
    conf.write_text(yaml.safe_dump(cfg.to_dict()))
    probe = value_head_probe.main(["--config", str(conf), "--steps", "30", "--json", str(tmp_path / "vh.json")])
    assert json.loads((tmp_path / "vh.json").read_text()) == pytest.approx(probe)
    for name in ("raw_state", "random_init", "icvf_cross", "icvf_same"):
        assert -10 < probe[f"{name}_mlp_return_r2"] <= 1 and probe[f"{name}_abs_mean"] > 0
    assert probe["steps"] == 30
    # so does the trained-unit probe: V against held-out returns, the actor's weights on its labelled rows
    from scripts import trained_unit_probe

    units = trained_unit_probe.main(["--config", str(conf), "--arms", "none", "icvf_cross", "--seeds", "0",
                                     "--rows", "64", "--against", "none", "--json", str(tmp_path / "units.json")])
    assert set(units) == {"none-s0", "icvf_cross-s0"}
    assert "actor_gap" not in units["none-s0"] and units["icvf_cross-s0"]["actor_gap"] > 0
    assert json.loads((tmp_path / "units.json").read_text())["none-s0"] == pytest.approx(units["none-s0"])
    for v in units.values():
        assert 0 <= v["v_return_r2"] <= 1 and 0 < v["ess_fraction"] <= 1
        assert v["actor_action_std"] >= 0 and v["data_action_std"] > 0 and 0 <= v["actor_features_varying"] <= 1
        assert 0 < v["expert_share"] < 1 and 0 <= v["expert_weight_share"] <= 1
    with pytest.raises(SystemExit):  # a unit the run did not train
        trained_unit_probe.main(["--config", str(conf), "--arms", "vip_cross"])
    with pytest.raises(SystemExit):
        trained_unit_probe.main(["--config", str(conf), "--against", "nope"])
    # behaviour cloning trains no V or Q: its actor alone, against the data's and the expert's clean actions
    bc = es.trained_unit_probe(cfg, "bc_expert", 0)
    assert "v_return_r2" not in bc and "ess_fraction" not in bc and bc["expert_rows"] > 0
    assert 0 <= bc["actor_features_varying"] <= 1 and bc["actor_action_std"] >= 0
    assert all(-1 <= v <= 1 for k, v in bc.items() if k.startswith("actor_expert_corr_"))
    assert all(-1 <= units["none-s0"][k] <= 1 for k in units["none-s0"] if k.startswith("actor_expert_corr_"))
    with pytest.raises(ValueError, match="not an arm"):
        es.trained_unit_probe(cfg, "nope", 0)
    # a reference arm without a kept model drops only the gap, not the unit
    from sb3_icvf.experiments.common import final_model_path

    kept = final_model_path(Path(cfg.cache_dir) / "iql" / f"none-s0-{es.unit_key(cfg, 'none', 0)}.zip")
    kept.rename(kept.with_suffix(".moved"))
    alone = trained_unit_probe.main(["--config", str(conf), "--arms", "icvf_cross", "--seeds", "0", "--rows", "64",
                                     "--against", "none"])
    assert "actor_gap" not in alone["icvf_cross-s0"] and alone["icvf_cross-s0"]["ess_fraction"] > 0
    # --latest reads a unit still training (or stopped) at its last evaluation's save; without it, that is missing
    import shutil

    shutil.copy(kept.with_suffix(".moved"), es.unit_partial(cfg, "none", 0))
    with pytest.raises(FileNotFoundError, match="no finished model"):
        es.trained_unit_probe(cfg, "none", 0)
    latest = trained_unit_probe.main(["--config", str(conf), "--arms", "none", "--seeds", "0", "--rows", "64",
                                      "--latest"])
    assert latest["none-s0"]["steps"] == units["none-s0"]["steps"] > 0
    assert latest["none-s0"]["ess_fraction"] == pytest.approx(units["none-s0"]["ess_fraction"])
    es.unit_partial(cfg, "none", 0).unlink()
    with pytest.raises(SystemExit):  # before the experiment: its representations are not there
        value_head_probe.main(["--config", str(conf), "--set", f"cache_dir={tmp_path / 'empty'}"])
    with pytest.raises(SystemExit):  # a CNN end to end needs frames
        value_head_probe.main(["--config", str(conf), "--end-to-end"])
    with pytest.raises(ValueError, match="needs data.obs Pixels"):
        es.value_head_probe(cfg, {}, end_to_end=True)
    # a second run recomputes nothing: the unit files and checkpoints stay as they were
    stamps = {p: p.stat().st_mtime_ns for p in [*(out / "runs").glob("*.json"), *(tmp_path / "cache").rglob("*.pt")]}
    es.run_embodiment_swap(cfg, out, log=lambda _: None)
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())
    # an interrupted run (one unit lost) recomputes only that unit
    (out / "runs" / "none-s1.json").unlink()
    es.run_embodiment_swap(cfg, out, log=lambda _: None)
    assert (out / "runs" / "none-s1.json").is_file()
    assert (out / "runs" / "none-s0.json").stat().st_mtime_ns == stamps[out / "runs" / "none-s0.json"]
    # another run folder reuses the cache's finished units (their kept models and rows), training none again
    finals = {p: p.stat().st_mtime_ns for p in (tmp_path / "cache").rglob("*.final.zip")}
    assert finals and all(p.with_suffix(".json").is_file() for p in finals)
    es.run_embodiment_swap(cfg, tmp_path / "other_out", log=lambda _: None)
    assert all(p.stat().st_mtime_ns == t for p, t in finals.items())
    for unit in (out / "runs").glob("*.json"):
        if (tmp_path / "other_out" / "runs" / unit.name).is_file() and unit.name.startswith("icvf"):
            again = json.loads((tmp_path / "other_out" / "runs" / unit.name).read_text())
            assert again["rows"] == json.loads(unit.read_text())["rows"]


def test_cache_keys_follow_the_config(tmp_path: Path) -> None:
    cfg = _smoke(tmp_path)
    other = _smoke(tmp_path)
    other.downstream.alpha = 1.0
    assert es.unit_key(cfg, "icvf_cross", 0) != es.unit_key(other, "icvf_cross", 0)
    assert es.unit_key(cfg, "none", 0) != es.unit_key(cfg, "none", 1)
    other.pretrain.steps += 1
    assert es.pretrain_path(cfg, "icvf_same", 0) != es.pretrain_path(other, "icvf_same", 0)
    # pretrain.seed picks which run serves a subset of seeds; a run's key holds only its own seed, so
    # checkpoints made before the key existed stay valid
    pinned = _smoke(tmp_path)
    pinned.seeds, pinned.pretrain.per_seed, pinned.pretrain.seed = [1], False, 0
    unpinned = _smoke(tmp_path)
    unpinned.seeds, unpinned.pretrain.per_seed = [0, 1], False
    assert es.pretrain_path(pinned, "icvf_same", 1) == es.pretrain_path(unpinned, "icvf_same", 1)
    assert es.pretrain_key(pinned, "icvf_same", 0) == es.pretrain_key(unpinned, "icvf_same", 0)
    spec = es.collect_specs(cfg.data, "Gripper")[0]
    changed = dict(spec, noise_std=0.5)
    assert es.data_path(tmp_path, spec) != es.data_path(tmp_path, changed)


def test_collect_specs_split_frames_by_fraction() -> None:
    cfg = es.DataConfig(frames=3000, expert_fraction=1 / 3)
    expert, noisy = es.collect_specs(cfg, "Gripper")
    assert (expert["policy"], noisy["policy"]) == ("reactive", "reactive_noisy")
    assert expert["episodes"] * 100 == 1000 and noisy["episodes"] * 100 == 2000
    long_expert, long_noisy = es.collect_specs(cfg, "Longstick")  # 50-step episodes: twice as many
    assert (long_expert["policy"], long_expert["episodes"]) == ("expert", 20)
    assert len({s["seed"] for s in es.collect_specs(cfg, "Gripper") + es.collect_specs(cfg, "Longstick")}) == 4


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"arms": ["none", "vip_typo"]}, "unknown arm 'vip_typo'; valid: none, icvf_same"),
        ({"colour": 1}, "unknown experiment config keys ['colour']"),
        ({"downstream": {"mode": "melted"}}, "unknown mode 'melted'"),
        ({"downstream": {"lr": 1}}, "unknown downstream keys ['lr']"),
        ({"downstream": {"arm_settings": {"icvf_cross": {"modes": "frozen"}}}}, "unknown arm_settings keys"),
        ({"data": {"experts": {"Robot": "reactive"}}}, "unknown embodiment in data.experts 'Robot'"),
        ({"seeds": []}, "seeds must name at least one seed"),
        ({"data": {"obs": "Depth"}}, "unknown obs 'Depth'; valid: Pixels, State"),
        ({"data": {"variant": "Hard"}}, "unknown variant 'Hard'"),
        ({"data": {"state_layout": "padded"}}, "unknown state_layout 'padded'; valid: native, shared"),
    ],
)
def test_bad_config_is_a_clear_error(values: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]").replace("(", r"\(")):
        es.SwapConfig.from_dict(values)


def test_missing_config_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="does not exist"):
        es.SwapConfig.from_yaml(tmp_path / "nope.yml")


def test_dataset_layout_must_match_the_env() -> None:
    from sb3_icvf.collect import SweepCollectConfig, collect_sweep_episodes, episodes_to_offline

    cfg = SweepCollectConfig(embodiment="Gripper", policy="random", episodes=1, state_layout="native")
    eps, meta, env = collect_sweep_episodes(cfg)
    data = episodes_to_offline(eps, env.action_space, meta)
    stick = es.make_env(es.DataConfig(state_layout="native"))  # the Gripper's native 17 floats fit
    es.check_layout(data, stick, "ok")
    cfg = SweepCollectConfig(embodiment="Shortstick", policy="random", episodes=1, state_layout="native")
    eps, meta, env = collect_sweep_episodes(cfg)
    sticks = episodes_to_offline(eps, env.action_space, meta)
    with pytest.raises(ValueError, match=r"(?s)do not fit the env.*\(16,\), float32"):
        es.check_layout(sticks, stick, "labelled data")


def test_register_arm_rejects_duplicates_and_bad_specs() -> None:
    with pytest.raises(ValueError, match="already registered"):
        es.register_arm("none", es.ArmSpec(None, "subsample"))
    with pytest.raises(ValueError, match="bad arm spec"):
        es.register_arm("new_arm", es.ArmSpec(None, "everything"))
    with pytest.raises(ValueError, match="RLV needs passive frames"):
        es.register_arm("rlv_nothing", es.ArmSpec(None, "subsample", learner="rlv"))


def test_discounted_returns_restart_at_episode_ends() -> None:
    from sb3_icvf.data.offline import OfflineDataset

    obs = np.zeros((7, 2), np.float32)
    ends = np.zeros(7, bool)
    ends[[2, 6]] = True
    data = OfflineDataset.from_arrays(obs, np.zeros((5, 1), np.float32), np.array([0, 1, 1, 0, 1], np.float32),
                                      np.zeros(5, bool), np.array([0, 1, 0, 0, 1], bool), episode_ends=ends)
    np.testing.assert_allclose(es.discounted_returns(data, 0.5), [0.5, 1.0, 1.25, 0.5, 1.0])


@pytest.mark.parametrize("algo", ["iql", "cqlsac"])
def test_pixels_config_first_steps_run_on_cpu(tmp_path: Path, algo: str) -> None:
    """The GPU-sized Pixels config, shrunk to a few steps: frames, IMPALA ICVF, a CNN IQL (or CQLSAC: the
    paper's XMagical learner, one CNN shared by critic and actor) and the report run."""
    values = yaml.safe_load((SMOKE.parent / "embodiment_swap_pixels.yml").read_text())
    values.update(cache_dir=str(tmp_path / "cache"), seeds=[0], arms=["none", "icvf_cross"], workers=1)
    values["data"].update(frames=300)
    values["pretrain"].update(steps=3, icvf={"augmentation": {"pad": 4}, "batch_size": 8})
    values["downstream"].update(transitions=100, steps=4, eval_interval=2, eval_episodes=1,
                                net_arch=[16], iql={"batch_size": 8, "augmentation": {"pad": 4}})
    if algo == "cqlsac":  # the config's learner
        values["downstream"].update(algo="cqlsac", cqlsac={"batch_size": 8, "cql_n_actions": 2,
                                                           "augmentation": {"pad": 4}})
    else:
        values["downstream"].update(algo="iql", cqlsac={})
    cfg = es.SwapConfig.from_dict(values)
    assert cfg.downstream.algo == algo
    out = tmp_path / "out"
    es.run_embodiment_swap(cfg, out, log=lambda _: None)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["gripper/icvf_cross/n_seeds"] == 1 and summary["gripper/none/n_seeds"] == 1
    data = es.load_embodiment(tmp_path / "cache", cfg.data, "Gripper")[1]
    assert data.observations.dtype == np.uint8  # frames stored once, as uint8
    if algo == "cqlsac":
        from stable_baselines3.common.torch_layers import NatureCNN

        from sb3_icvf.algos import CQLSAC
        from sb3_icvf.experiments.common import final_model_path
        from sb3_icvf.extractor import PretrainedFeaturesExtractor
        from sb3_icvf.nets.encoders import ImpalaEncoder

        for arm, kind in (("none", NatureCNN), ("icvf_cross", PretrainedFeaturesExtractor)):
            model = CQLSAC.load(final_model_path(es.unit_partial(cfg, arm, 0)), device="cpu")
            assert isinstance(model.critic.features_extractor, kind)
            assert model.actor.features_extractor is model.critic.features_extractor and model.actor.detach_features
            assert model.augmentation.pad == 4  # the learner's batches were shifted
        assert isinstance(model.critic.features_extractor.encoder, ImpalaEncoder)  # phi's IMPALA, from pre-training
    else:
        from sb3_icvf.algos import IQL
        from sb3_icvf.experiments.common import final_model_path

        assert IQL.load(final_model_path(es.unit_partial(cfg, "none", 0)), device="cpu").augmentation.pad == 4


def test_script_overrides_and_missing_config(tmp_path: Path) -> None:
    from sb3_icvf.experiments.common import apply_overrides
    from scripts import embodiment_swap as script

    values = apply_overrides({"downstream": {"alpha": 10}}, ["downstream.alpha=1", "seeds=[100, 101]",
                                                                    "downstream.arm_settings.icvf_cross.mode=frozen"])
    cfg = es.SwapConfig.from_dict(values)
    assert cfg.downstream.alpha == 1 and cfg.seeds == [100, 101]
    assert es.arm_setting(cfg.downstream, "icvf_cross")["mode"] == "frozen"
    with pytest.raises(ValueError, match="KEY=VALUE"):
        apply_overrides({}, ["alpha"])
    with pytest.raises(ValueError, match="unknown downstream keys"):
        es.SwapConfig.from_dict(apply_overrides({}, ["downstream.alfa=1"]))
    with pytest.raises(SystemExit):
        script.main(["--config", str(tmp_path / "missing.yml")])


def test_a_stopped_unit_resumes_from_its_last_evaluation(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    values = yaml.safe_load(SMOKE.read_text())
    values.update(cache_dir=str(tmp_path / "cache"), seeds=[0], arms=["icvf_cross"])
    values["data"].update(frames=1000)
    values["downstream"].update(steps=40, eval_interval=20, eval_episodes=1, transitions=200)
    cfg = es.SwapConfig.from_dict(values)
    cfg_dict = cfg.to_dict()
    es.collect_one(tmp_path / "cache", es.collect_specs(cfg.data, "Gripper")[0])
    for body in es.ARMS["icvf_cross"].passive + ("Gripper",):
        for spec in es.collect_specs(cfg.data, body):
            es.collect_one(tmp_path / "cache", spec)
    es.pretrain_one(cfg_dict, "icvf_cross", 0)
    calls = []
    real = es.evaluate

    def stop_after_first(model, c):  # the first evaluation works; the second "kills" the run
        calls.append(model.num_timesteps)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(model, c)

    monkeypatch.setattr(es.stages, "evaluate", stop_after_first)
    with pytest.raises(KeyboardInterrupt):
        es.downstream_one(cfg_dict, str(tmp_path / "out"), "icvf_cross", 0)
    assert list((tmp_path / "cache" / "iql").glob("*.zip"))  # the checkpoint of step 20
    monkeypatch.setattr(es.stages, "evaluate", real)
    result = es.downstream_one(cfg_dict, str(tmp_path / "out"), "icvf_cross", 0)
    assert [r["step"] for r in result["rows"]] == [20, 40]
    # the partial checkpoint is removed once the unit finished; the final model is kept
    assert [p.name.endswith(".final.zip") for p in (tmp_path / "cache" / "iql").glob("*.zip")] == [True]


def test_comparison_methods_run_as_arms(tmp_path: Path) -> None:
    """A comparison method is one name in ``arms``: it pre-trains on the same frames, is plugged in the
    same way, gets the paper's XMagical alpha, and the report and probes take it."""
    values = yaml.safe_load(SMOKE.read_text())
    values.update(cache_dir=str(tmp_path / "cache"), seeds=[0], arms=["vip_cross", "cpc_same"], workers=1)
    values["pretrain"].update(steps=5, icvf={})
    values["downstream"].update(transitions=100, steps=4, eval_interval=2, eval_episodes=1, arm_settings={})
    values["probe_episodes"] = 5
    cfg = es.SwapConfig.from_dict(values)
    assert es.arm_setting(cfg.downstream, "vip_cross")["alpha"] == 10.0
    assert es.arm_setting(cfg.downstream, "cpc_same")["alpha"] == 1.0
    out = tmp_path / "out"
    es.run_embodiment_swap(cfg, out, log=lambda _: None)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["gripper/vip_cross/n_seeds"] == 1 and summary["gripper/cpc_same/n_seeds"] == 1
    from sb3_icvf.checkpoint import load_checkpoint

    assert load_checkpoint(es.pretrain_path(cfg, "vip_cross", 0))["method"] == "vip"
    assert "vip_cross_return_r2" in json.loads((out / "probes.json").read_text())


def test_rlv_arm_relabels_the_passive_frames_and_pretrains_nothing(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """RLV is an arm like the others: no pre-training, the passive frames join the labelled data with the
    inverse model's actions; a stopped run's report is rebuilt from the units that finished."""
    _quick_rlv(monkeypatch)
    values = yaml.safe_load(SMOKE.read_text())
    values.update(cache_dir=str(tmp_path / "cache"), seeds=[0, 1], arms=["none", "rlv_cross"], workers=1)
    values["downstream"].update(transitions=200, steps=4, eval_interval=2, eval_episodes=1, arm_settings={})
    cfg = es.SwapConfig.from_dict(values)
    assert not es.pretrains("rlv_cross") and es.pretrains("icvf_cross") and not es.pretrains("none")
    out = tmp_path / "out"
    es.run_embodiment_swap(cfg, out, log=lambda _: None)
    assert not (tmp_path / "cache" / "icvf").exists()  # RLV trains no representation
    run = json.loads((out / "runs" / "rlv_cross-s0.json").read_text())
    sticks = sum(len(es.load_embodiment(tmp_path / "cache", cfg.data, b)[1]) for b in es._STICKS)
    assert run["labelled"] == 200 and run["relabelled"] == sticks  # every passive transition of the sticks
    table = (out / "table.md").read_text()
    assert "| rlv_cross |" in table and "relabelled" in table
    # report-only after a lost unit: the rest are reported, the lost one named and left out
    (out / "runs" / "rlv_cross-s1.json").unlink()
    logs: list[str] = []
    run_seconds = json.loads((out / "summary.json").read_text())["seconds"]
    result = es.run_embodiment_swap(cfg, out, log=logs.append, report_only=True)
    assert result["summary"]["seconds"] == run_seconds and "report_seconds" in result["summary"]
    assert result["summary"]["gripper/rlv_cross/n_seeds"] == 1 and result["summary"]["gripper/none/n_seeds"] == 2
    assert any("rlv_cross-s1" in line for line in logs)
    for f in (out / "runs").glob("*.json"):
        f.unlink()
    with pytest.raises(FileNotFoundError, match="no finished units"):
        es.run_embodiment_swap(cfg, out, log=lambda _: None, report_only=True)


@pytest.mark.parametrize("name", sorted(p.stem for p in SMOKE.parent.glob("embodiment_swap_*.yml")))
def test_shipped_configs_parse(name: str) -> None:
    cfg = es.SwapConfig.from_yaml(SMOKE.parent / f"{name}.yml")
    assert cfg.arms and all(a in es.ARMS for a in cfg.arms)


def test_selection_scouts_reuse_the_runs_checkpoints() -> None:
    """A scout on a selection seed reads the evaluation run's seed-0 pre-training, not a second one."""
    pixels = es.SwapConfig.from_yaml(SMOKE.parent / "embodiment_swap_pixels_cpu.yml")
    scout = es.SwapConfig.from_yaml(SMOKE.parent / "embodiment_swap_pixels_ft_scout.yml")
    assert es.pretrain_path(scout, "icvf_cross_ft", 100) == es.pretrain_path(pixels, "icvf_cross", 0)
    assert es.arm_setting(scout.downstream, "icvf_cross_ft")["mode"] == "finetuned"
    assert es.pretrain_path(scout, "icvf_cross_reg", 100) == es.pretrain_path(pixels, "icvf_cross", 0)
    assert es.arm_setting(scout.downstream, "icvf_cross_reg")["mode"] == "regularised"
    assert not set(scout.seeds) & set(pixels.seeds)
    state = es.SwapConfig.from_yaml(SMOKE.parent / "embodiment_swap_state.yml")
    raw = es.SwapConfig.from_yaml(SMOKE.parent / "embodiment_swap_raw_scout.yml")
    assert es.pretrain_path(raw, "icvf_cross_raw", 100) == es.pretrain_path(state, "icvf_cross", 0)


def test_raw_state_setting_is_checked_and_keeps_old_keys(tmp_path: Path) -> None:
    cfg = _smoke(tmp_path)
    before = es.unit_key(cfg, "icvf_cross", 0)
    cfg.downstream.arm_settings["icvf_cross_raw"] = {"raw_state": True, "placement": "shared"}
    assert es.unit_key(cfg, "icvf_cross", 0) == before  # another arm's setting leaves this unit's key alone
    assert es.arm_setting(cfg.downstream, "icvf_cross_raw")["raw_state"] is True
    assert "raw_state" not in es.arm_setting(cfg.downstream, "icvf_cross")
    assert es.pretrain_path(cfg, "icvf_cross_raw", 0) == es.pretrain_path(cfg, "icvf_cross", 0)
    assert es.unit_key(cfg, "icvf_cross_raw", 0) != es.unit_key(
        es.SwapConfig.from_dict({**cfg.to_dict(), "downstream": {**cfg.to_dict()["downstream"], "arm_settings": {}}}),
        "icvf_cross_raw", 0)
    values = yaml.safe_load(SMOKE.read_text())
    values["downstream"]["arm_settings"] = {"icvf_cross": {"raw_state": "yes"}}
    with pytest.raises(ValueError, match="raw_state of icvf_cross"):
        es.SwapConfig.from_dict(values)
    values["downstream"]["arm_settings"] = {"icvf_cross": {"raw": True}}
    with pytest.raises(ValueError, match="raw_state"):  # the valid keys are listed
        es.SwapConfig.from_dict(values)
    values["downstream"]["arm_settings"] = {"icvf_cross_raw": {"raw_state": True}}
    values["data"]["obs"] = "Pixels"
    with pytest.raises(ValueError, match="needs State observations"):  # at load, before any stage runs
        es.SwapConfig.from_dict(values)


# ------------------------------------------------------------------------------------------ CQLSAC downstream
CQLSAC_SMOKE = SMOKE.parent / "embodiment_swap_cqlsac_smoke.yml"


def _quick_rlv(monkeypatch: pytest.MonkeyPatch, steps: int = 20) -> None:
    """RLV's inverse and reward models fitted in ``steps`` steps (5000 by default, a minute on a CPU core)."""
    import sb3_icvf.rlv as rlv

    real = rlv.rlv_dataset

    def quick(*args: object, inverse_kwargs: dict, reward_kwargs: dict, **kwargs: object) -> object:
        return real(*args, inverse_kwargs={**inverse_kwargs, "steps": steps},
                    reward_kwargs={**reward_kwargs, "steps": steps}, **kwargs)

    monkeypatch.setattr(rlv, "rlv_dataset", quick)


def _cqlsac_values(tmp_path: Path, *more: str) -> dict:
    """The State smoke config with ``downstream.algo=cqlsac``, shrunk to a few steps (plus ``more`` overrides)."""
    from sb3_icvf.experiments.common import apply_overrides

    values = yaml.safe_load(SMOKE.read_text())
    values.update(cache_dir=str(tmp_path / "cache"), seeds=[0], probe_episodes=5,
                  arms=["none", "icvf_cross", "icvf_cross_frozen", "icvf_cross_ft", "oracle", "bc_expert", "rlv_cross"])
    values["data"].update(frames=1000)
    values["pretrain"].update(steps=20)
    values["downstream"].update(transitions=200, steps=40, eval_interval=20, eval_episodes=1,
                                cqlsac={"batch_size": 32, "cql_n_actions": 2},
                                arm_settings={"icvf_cross_frozen": {"mode": "frozen"},
                                              "icvf_cross_ft": {"mode": "finetuned"}})
    return apply_overrides(values, ["downstream.algo=cqlsac", *more])


def test_cqlsac_smoke_runs_shares_one_encoder_and_resumes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """downstream.algo cqlsac end to end: CQLSAC units (bc: IQL's actor), one encoder from phi in critic and
    actor that the actor's loss leaves alone, a second run that reuses every unit, a stopped unit that resumes."""
    import torch as th

    from sb3_icvf.algos import CQLSAC, IQL
    from sb3_icvf.experiments.common import final_model_path
    from sb3_icvf.extractor import PretrainedFeaturesExtractor

    _quick_rlv(monkeypatch)
    cfg = es.SwapConfig.from_dict(_cqlsac_values(tmp_path))
    out = tmp_path / "out"
    result = es.run_embodiment_swap(cfg, out, log=lambda _: None)
    summary = json.loads((out / "summary.json").read_text())
    for arm in cfg.arms:
        assert summary[f"gripper/{arm}/n_seeds"] == 1 and 0.0 <= summary[f"gripper/{arm}/mean"] <= 1.0
    runs = {p.stem: json.loads(p.read_text()) for p in (out / "runs").glob("*.json")}
    assert {r["algo"] for n, r in runs.items() if n != "bc_expert-s0"} == {"cqlsac"}
    assert runs["bc_expert-s0"]["algo"] == "iql"  # behaviour cloning stays IQL's temperature-0 actor
    assert runs["rlv_cross-s0"]["relabelled"] > 0 and [r["step"] for r in runs["none-s0"]["rows"]] == [20, 40]
    assert "| icvf_cross | " in result["table"] and "CQLSAC; regularised, shared" in result["table"]
    assert "CQLSAC; frozen, shared" in result["table"] and "CQLSAC; finetuned, shared" in result["table"]
    for arm in cfg.arms:  # each finished model is kept, in its algorithm's folder
        algo = "iql" if arm == "bc_expert" else "cqlsac"
        assert es.unit_partial(cfg, arm, 0).parent.name == algo
        assert final_model_path(es.unit_partial(cfg, arm, 0)).is_file()
    kept = CQLSAC.load(final_model_path(es.unit_partial(cfg, "icvf_cross", 0)), device="cpu")
    assert kept.actor.features_extractor is kept.critic.features_extractor and kept.actor.detach_features
    assert isinstance(IQL.load(final_model_path(es.unit_partial(cfg, "bc_expert", 0)), device="cpu"), IQL)
    # a fresh unit: the one encoder is phi of the arm's checkpoint, in the critic and the actor (not the target)
    env = es.make_env(cfg.data)
    data = es.labelled_data(cfg, "icvf_cross", 0)
    model = es.build_unit(cfg, "icvf_cross", 0, env, data)
    encoder = model.critic.features_extractor
    assert isinstance(model, CQLSAC) and isinstance(encoder, PretrainedFeaturesExtractor)
    assert model.actor.features_extractor is encoder and model.critic_target.features_extractor is not encoder
    assert model.regularizer is not None  # regularised: the ICVF loss goes through the same encoder
    phi = PretrainedFeaturesExtractor(model.observation_space, es.pretrain_path(cfg, "icvf_cross", 0), freeze=False)
    assert all(th.equal(v, phi.state_dict()[k]) for k, v in encoder.state_dict().items())
    batch = model.replay_buffer.sample(32)
    mean, log_std, _ = model.actor.get_action_dist_params(batch.observations)
    actions, log_prob = model.actor.action_dist.log_prob_from_params(mean, log_std)
    model.actor_loss(batch.observations, actions, log_prob.reshape(-1, 1), th.tensor([0.1])).backward()
    assert all(p.grad is None or not p.grad.any() for p in encoder.parameters())
    assert any(p.grad is not None and p.grad.any() for p in model.actor.mu.parameters())
    before = {k: v.clone() for k, v in encoder.state_dict().items()}
    model.learn(2)  # the critic's loss (and the regulariser) train it
    assert any(not th.equal(v, encoder.state_dict()[k]) for k, v in before.items())
    frozen = es.build_unit(cfg, "icvf_cross_frozen", 0, env, data)
    assert frozen.actor.features_extractor is frozen.critic.features_extractor
    assert not any(p.requires_grad for p in frozen.critic.features_extractor.parameters())
    env.close()
    # a second run recomputes nothing
    stamps = {p: p.stat().st_mtime_ns for p in [*(out / "runs").glob("*.json"), *(tmp_path / "cache").rglob("*.zip")]}
    es.run_embodiment_swap(cfg, out, log=lambda _: None)
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())
    # a stopped CQLSAC unit (regularised: its passive data re-attached) resumes from its last evaluation
    calls: list[int] = []
    real = es.evaluate

    def stop_after_first(model: object, c: es.SwapConfig) -> tuple[float, float]:
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(model, c)

    final_model_path(es.unit_partial(cfg, "icvf_cross", 0)).unlink()
    monkeypatch.setattr(es.stages, "evaluate", stop_after_first)
    with pytest.raises(KeyboardInterrupt):
        es.downstream_one(cfg.to_dict(), str(tmp_path / "again"), "icvf_cross", 0)
    assert es.unit_partial(cfg, "icvf_cross", 0).is_file()
    monkeypatch.setattr(es.stages, "evaluate", real)
    resumed = es.downstream_one(cfg.to_dict(), str(tmp_path / "again"), "icvf_cross", 0)
    assert [r["step"] for r in resumed["rows"]] == [20, 40] and resumed["algo"] == "cqlsac"
    assert not es.unit_partial(cfg, "icvf_cross", 0).exists()
    # the trained-unit probe reads a CQLSAC unit link by link: the encoder's fit, the critic's ranking, the actor
    from scripts import trained_unit_probe

    conf = tmp_path / "cqlsac.yml"
    conf.write_text(yaml.safe_dump(cfg.to_dict()))
    units = trained_unit_probe.main(["--config", str(conf), "--arms", "none", "icvf_cross", "--rows", "64",
                                     "--against", "none"])
    assert set(units) == {"none-s0", "icvf_cross-s0"}
    for v in units.values():
        assert "v_return_r2" not in v and v["encoder_return_r2"] <= 1 and 0 <= v["q_return_r2"] <= 1
        assert 0 <= v["data_over_random"] <= 1 and 0 <= v["data_over_actor"] <= 1 and 0 < v["rows_ranked"] <= 64
        assert np.isfinite(v["actor_q_gain"]) and v["actor_gap_data"] >= 0 and v["zero_gap_data"] > 0
        assert v["actor_action_std"] >= 0 and 0 <= v["actor_features_varying"] <= 1
    assert units["icvf_cross-s0"]["actor_gap"] > 0 and "actor_gap" not in units["none-s0"]
    bc = es.trained_unit_probe(cfg, "bc_expert", 0)  # behaviour cloning's IQL actor: the actor's links alone
    assert "encoder_return_r2" not in bc and "v_return_r2" not in bc and "actor_features_varying" in bc


@pytest.mark.parametrize(
    ("more", "message"),
    [
        (["downstream.algo=sac"], "unknown downstream.algo 'sac'; valid: iql, cqlsac"),
        (["downstream.placement=v_only"], "downstream.placement is 'v_only'.*valid placements for cqlsac: shared, each"),
        (["downstream.arm_settings.icvf_cross.placement=v_only"],
         "placement of arm icvf_cross is 'v_only'.*valid placements for cqlsac: shared, each"),
        (["downstream.cqlsac={cql_alpah: 1}"], r"unknown downstream.cqlsac keys \['cql_alpah'\].*cql_alpha"),
        (["downstream.cqlsac={policy_kwargs: {}}"], "sets \\['policy_kwargs'\\], which the experiment sets itself"),
        (["downstream.cqlsac={representation_alpha: 1}"], "which the experiment sets itself"),
        (["downstream.cqlsac={dataset: null}"], "which the experiment sets itself"),
        (["downstream.cqlsac={cql_alpha: -1}"], "downstream.cqlsac .*cql_alpha must be >= 0"),
        (["downstream.cqlsac={with_lagrange: true}"], "with_lagrange=True needs cql_target_action_gap"),
        (["downstream.cqlsac=[1]"], "must be mappings"),
        (["downstream.net_arch={pi: [8], vf: [8]}"], "net_arch for cqlsac needs keys pi and qf"),
        (["downstream.net_arch={pi: [8], qf: [8]}"], r"IQL units \(arms \['bc_expert'\]\) needs keys pi, qf and vf"),
        # the IQL section (the bc arm's learner here) is checked alike, whatever algo is
        (["downstream.iql={learning_rate:0.001}"], r"unknown downstream.iql keys \['learning_rate:0.001'\].*learning_rate"),
        (["downstream.iql={seed: 3}"], r"downstream.iql sets \['seed'\], which the experiment sets itself"),
        (["downstream.iql={expectile: 1.5}"], "downstream.iql .*expectile"),
        (["downstream.iql={augmentation: {pda: 4}}"], r"downstream.iql .*unknown augmentation keys \['pda'\]"),
        (["downstream.cqlsac={augmentation: {pad: 4}}"], "downstream.cqlsac set augmentation, which is for Pixels"),
    ],
)
def test_bad_cqlsac_config_is_an_error_at_load(tmp_path: Path, more: list[str], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        es.SwapConfig.from_dict(_cqlsac_values(tmp_path, *more))


def test_cqlsac_config_check_leaves_torch_rng_alone(tmp_path: Path) -> None:
    import torch as th

    th.manual_seed(3)
    expected = th.rand(4)
    th.manual_seed(3)
    cfg = es.SwapConfig.from_dict(_cqlsac_values(tmp_path))  # builds a stand-in CQLSAC to check its keywords
    assert th.equal(th.rand(4), expected) and cfg.downstream.algo == "cqlsac"


@pytest.mark.parametrize(
    ("size", "pretrain", "arms", "message"),
    [
        (32, {"preset": "image"}, ["none", "icvf_cross"], r"downstream Nature CNN of arms \['none'\] does not fit 32x32"),
        (32, {"preset": "image", "icvf": {"encoder": "nature"}}, ["icvf_cross"],
         "pre-training encoder 'nature' of method 'icvf' does not fit 32x32"),
        (16, {"preset": "image", "methods": {"vip": {"encoder": "nature_release"}}}, ["vip_cross"],
         "encoder 'nature_release' of method 'vip' does not fit 16x16 frames.*at least 36x36"),
    ],
)
def test_an_encoder_too_big_for_the_frames_is_an_error_at_load(size: int, pretrain: dict, arms: list[str],
                                                                message: str) -> None:
    values = {"arms": arms, "data": {"obs": "Pixels", "render_size": size}, "pretrain": pretrain}
    with pytest.raises(ValueError, match=message):
        es.SwapConfig.from_dict(values)
    values["data"]["render_size"] = 64  # the same settings fit larger frames
    es.SwapConfig.from_dict(values)
    es.SwapConfig.from_dict({"arms": ["icvf_cross"], "data": {"obs": "Pixels", "render_size": 32},
                             "pretrain": {"preset": "image"}})  # IMPALA takes 32x32 frames


def test_the_algo_option_keeps_iql_keys(tmp_path: Path) -> None:
    """``downstream.algo`` (default iql) and ``downstream.cqlsac`` leave every IQL unit's key as it was; a bc
    unit (IQL's actor under either algo) keeps its key under cqlsac; the CQLSAC units get keys of their own."""
    values = yaml.safe_load(SMOKE.read_text())
    implicit = es.SwapConfig.from_dict(values)
    explicit = es.SwapConfig.from_dict({**values, "downstream": {**values["downstream"], "algo": "iql"}})
    unused = es.SwapConfig.from_dict({**values, "downstream": {**values["downstream"], "algo": "iql",
                                                                "cqlsac": {"cql_alpha": 1.0}}})
    cql = es.SwapConfig.from_dict({**values, "downstream": {**values["downstream"], "algo": "cqlsac"}})
    for arm in implicit.arms:
        for seed in implicit.seeds:
            key = es.unit_key(implicit, arm, seed)
            assert es.unit_key(explicit, arm, seed) == key == es.unit_key(unused, arm, seed), arm
            assert (es.unit_key(cql, arm, seed) == key) == (arm == "bc_expert"), arm
    assert es.unit_partial(implicit, "none", 0) == Path(implicit.cache_dir) / "iql" / (
        f"none-s0-{es.unit_key(implicit, 'none', 0)}.zip")
    assert es.unit_partial(cql, "none", 0).parent.name == "cqlsac"
    # CQLSAC's heads have no V: a vf entry in net_arch (for the bc arm's IQL) does not change their keys
    no_vf = es.SwapConfig.from_dict({**values, "arms": ["none"], "downstream": {
        **values["downstream"], "algo": "cqlsac", "net_arch": {"pi": [64, 64], "qf": [64, 64]}}})
    assert es.unit_key(no_vf, "none", 0) == es.unit_key(cql, "none", 0)


def _pixels_values(tmp_path: Path, **downstream: Any) -> dict:
    """The smoke config on 36-pixel frames with tiny heads (plus ``downstream`` keys)."""
    values = yaml.safe_load(SMOKE.read_text())
    values.update(arms=["none", "bc_expert"], cache_dir=str(tmp_path / "cache"))
    values["data"].update(obs="Pixels", render_size=36)
    values["downstream"].update({"net_arch": {"pi": [8], "qf": [8], "vf": [8]}, "arm_settings": {}, **downstream})
    return values


def test_downstream_encoder_builds_every_network_of_the_arms_without_phi(tmp_path: Path) -> None:
    """``downstream.encoder`` gives V, Q and the actor (IQL), the actor and the critic (CQLSAC), and behaviour
    cloning's actor each an untrained encoder of that kind; unset, the keys are as before it existed."""
    from sb3_icvf.nets.encoders import EncoderFeaturesExtractor, SpatialSoftmaxEncoder

    kp = {"encoder": "spatial_softmax", "encoder_kwargs": {"keypoints": 4}}
    cfg = es.SwapConfig.from_dict(_pixels_values(tmp_path, placement="v_only", **kp))
    plain = es.SwapConfig.from_dict(_pixels_values(tmp_path, placement="v_only"))
    env = es.make_env(cfg.data)
    for arm in ("none", "bc_expert"):
        algo_cls, policy, kwargs, _ = es.unit_learner(cfg, arm, 0)
        p = algo_cls(policy, env, seed=0, device="cpu", **kwargs).policy
        for ext in (p.vf_features_extractor, p.qf_features_extractor, p.pi_features_extractor):
            assert isinstance(ext, EncoderFeaturesExtractor) and isinstance(ext.encoder, SpatialSoftmaxEncoder)
            assert ext.features_dim == 8  # (x, y) of 4 keypoints
        assert len({id(e) for e in (p.vf_features_extractor, p.qf_features_extractor, p.pi_features_extractor)}) == 3
        assert es.unit_key(cfg, arm, 0) != es.unit_key(plain, arm, 0)
        assert "features_extractor_class" not in es.unit_learner(plain, arm, 0)[2]["policy_kwargs"]
    shared = es.SwapConfig.from_dict(_pixels_values(tmp_path, placement="shared", **kp))
    algo_cls, policy, kwargs, _ = es.unit_learner(shared, "none", 0)  # placement shared: one such encoder
    p = algo_cls(policy, env, seed=0, device="cpu", **kwargs).policy
    assert p.vf_features_extractor is p.pi_features_extractor and isinstance(p.vf_features_extractor.encoder,
                                                                             SpatialSoftmaxEncoder)
    sac = es.SwapConfig.from_dict(_pixels_values(tmp_path, algo="cqlsac", placement="each", **kp))
    algo_cls, policy, kwargs, _ = es.unit_learner(sac, "none", 0)
    p = algo_cls(policy, env, seed=0, device="cpu", **kwargs).policy
    assert isinstance(p.actor.features_extractor.encoder, SpatialSoftmaxEncoder)
    assert isinstance(p.critic.features_extractor.encoder, SpatialSoftmaxEncoder)
    assert p.actor.features_extractor is not p.critic.features_extractor
    env.close()


@pytest.mark.parametrize(
    ("downstream", "more", "message"),
    [
        ({"encoder": "resnet"}, {}, "unknown downstream.encoder 'resnet'"),
        ({"encoder_kwargs": {"keypoints": 4}}, {}, "encoder_kwargs must be a mapping and needs downstream.encoder"),
        ({"encoder": "spatial_softmax", "encoder_kwargs": {"keypoint": 4}}, {}, "bad encoder keywords.*unexpected keyword"),
        ({"encoder": "spatial_softmax", "encoder_kwargs": {"keypoints": 0}}, {}, "keypoints > 0"),
        ({"encoder": "nature"}, {"arms": ["none", "icvf_cross"], "pretrain": {"preset": "image"}},
         "downstream.encoder 'nature' .*differs from the pre-training encoder 'impala'"),
        ({"encoder": "impala"}, {"data": {"obs": "State"}}, "downstream.encoder 'impala' is for Pixels frames"),
    ],
)
def test_bad_downstream_encoder_is_an_error_at_load(tmp_path: Path, downstream: dict, more: dict, message: str) -> None:
    values = _pixels_values(tmp_path, **downstream)
    for key, value in more.items():
        values[key] = {**values[key], **value} if isinstance(value, dict) else value
    with pytest.raises(ValueError, match=message):
        es.SwapConfig.from_dict(values)


def test_shared_placement_lays_out_every_iql_arm_alike() -> None:
    """Placement shared gives IQL's arms without phi (none, oracle) one encoder for V, Q and the actor, as the phi
    arms have, under a key of their own (such units once had three); v_only and behaviour cloning keep three."""
    values = yaml.safe_load(SMOKE.read_text())
    values["arms"] = ["none", "oracle", "bc_expert", "icvf_cross"]
    shared = es.SwapConfig.from_dict({**values, "downstream": {**values["downstream"], "placement": "shared"}})
    v_only = es.SwapConfig.from_dict({**values, "downstream": {**values["downstream"], "placement": "v_only"}})
    for arm in ("none", "oracle"):
        assert es.shares_untrained_encoder(shared, arm) and not es.shares_untrained_encoder(v_only, arm)
        assert es.unit_learner(shared, arm, 0)[2]["policy_kwargs"]["share_features_extractor"] is True
        assert "share_features_extractor" not in es.unit_learner(v_only, arm, 0)[2]["policy_kwargs"]
    for arm in ("bc_expert", "icvf_cross"):  # bc trains its own encoder; a phi arm's layout comes with phi
        assert not es.shares_untrained_encoder(shared, arm)
    assert "share_features_extractor" not in es.unit_learner(shared, "bc_expert", 0)[2]["policy_kwargs"]
    assert es.unit_key(shared, "none", 0) != es.unit_key(v_only, "none", 0)


@pytest.mark.parametrize("algo", ["iql", "cqlsac"])
def test_each_placement_gives_every_network_its_own_copy_of_phi(tmp_path: Path, algo: str) -> None:
    """Placement each: every network's encoder (IQL's V, Q and actor; CQLSAC's critic and actor) starts from
    its own copy of phi and is trained by its own loss; end to end, then resumed with nothing recomputed. Arms
    without phi: IQL's are v_only's units (the same three random encoders, the same key); CQLSAC's get two."""
    import torch as th

    from sb3_icvf.algos import IQL
    from sb3_icvf.experiments.common import apply_overrides, final_model_path
    from sb3_icvf.extractor import PretrainedFeaturesExtractor

    values = _cqlsac_values(tmp_path, f"downstream.algo={algo}", "downstream.placement=each",
                            "downstream.mode=regularised", "downstream.steps=4", "downstream.eval_interval=2")
    values["arms"] = ["none", "icvf_cross"]
    cfg = es.SwapConfig.from_dict(values)
    out = tmp_path / "out"
    result = es.run_embodiment_swap(cfg, out, log=lambda _: None)
    assert "regularised, each" in result["table"]
    env = es.make_env(cfg.data)
    model = es.build_unit(cfg, "icvf_cross", 0, env, es.labelled_data(cfg, "icvf_cross", 0))
    phi = PretrainedFeaturesExtractor(model.observation_space, es.pretrain_path(cfg, "icvf_cross", 0), freeze=False)
    if algo == "iql":
        p = model.policy
        copies = [p.vf_features_extractor, p.qf_features_extractor, p.pi_features_extractor]
        loaded = IQL.load(final_model_path(es.unit_partial(cfg, "icvf_cross", 0)), device="cpu").policy
        assert isinstance(loaded.pi_features_extractor, PretrainedFeaturesExtractor)
    else:
        copies = [model.critic.features_extractor, model.actor.features_extractor]
        assert not model.actor.detach_features and model.critic_target.features_extractor is not copies[0]
    assert len({id(c) for c in copies}) == len(copies)
    assert all(isinstance(c, PretrainedFeaturesExtractor) for c in copies)
    assert model.regularizer is not None and model._representation_extractor() is copies[0]  # V's / the critic's
    assert all(th.equal(v, phi.state_dict()[k]) for c in copies for k, v in c.state_dict().items())
    before = [{k: v.clone() for k, v in c.state_dict().items()} for c in copies]
    model.learn(2)
    for copy, start in zip(copies, before, strict=True):  # every copy moves, each by its own loss
        assert any(not th.equal(v, copy.state_dict()[k]) for k, v in start.items())
    assert not th.equal(next(iter(copies[0].parameters())), next(iter(copies[-1].parameters())))
    env.close()
    stamps = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*.json")}
    es.run_embodiment_swap(cfg, out, log=lambda _: None)
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())
    v_only = es.SwapConfig.from_dict(apply_overrides(values, ["downstream.placement=v_only"]) if algo == "iql"
                                     else apply_overrides(values, ["downstream.placement=shared"]))
    assert (es.unit_key(v_only, "none", 0) == es.unit_key(cfg, "none", 0)) is (algo == "iql")
    assert es.unit_key(v_only, "icvf_cross", 0) != es.unit_key(cfg, "icvf_cross", 0)


def test_critic_placement_gives_v_and_q_one_encoder_and_the_actor_its_own(tmp_path: Path) -> None:
    """Placement critic (IQL): V and Q share one encoder (phi's, in the regulariser's reach; an untrained one for
    the arms without phi), the actor has its own (a copy of phi); end to end, keys of its own, behaviour cloning
    unchanged, and CQLSAC refuses it at load (its critic's one encoder is its 'each')."""
    import torch as th

    from sb3_icvf.experiments.common import apply_overrides
    from sb3_icvf.extractor import PretrainedFeaturesExtractor

    values = _cqlsac_values(tmp_path, "downstream.algo=iql", "downstream.placement=critic",
                            "downstream.mode=regularised", "downstream.steps=4", "downstream.eval_interval=2")
    values["arms"] = ["none", "icvf_cross", "bc_expert"]
    cfg = es.SwapConfig.from_dict(values)
    result = es.run_embodiment_swap(cfg, tmp_path / "out", log=lambda _: None)
    assert "regularised, critic" in result["table"]
    env = es.make_env(cfg.data)
    model = es.build_unit(cfg, "icvf_cross", 0, env, es.labelled_data(cfg, "icvf_cross", 0))
    p = model.policy
    assert p.qf_features_extractor is p.vf_features_extractor is model._representation_extractor()
    assert isinstance(p.pi_features_extractor, PretrainedFeaturesExtractor)
    assert p.pi_features_extractor is not p.vf_features_extractor
    assert all(th.equal(v, p.vf_features_extractor.state_dict()[k])
               for k, v in p.pi_features_extractor.state_dict().items())  # both start from phi
    none = es.build_unit(cfg, "none", 0, env, es.labelled_data(cfg, "none", 0)).policy
    assert none.qf_features_extractor is none.vf_features_extractor is not none.pi_features_extractor
    bc = es.build_unit(cfg, "bc_expert", 0, env, es.labelled_data(cfg, "bc_expert", 0)).policy
    assert bc.qf_features_extractor is not bc.vf_features_extractor  # the actor alone trains: nothing shared
    env.close()
    v_only = es.SwapConfig.from_dict(apply_overrides(values, ["downstream.placement=v_only"]))
    for arm in ("none", "icvf_cross"):
        assert es.unit_key(v_only, arm, 0) != es.unit_key(cfg, arm, 0)
    with pytest.raises(ValueError, match="does not support"):
        es.SwapConfig.from_dict(apply_overrides(values, ["downstream.algo=cqlsac"]))


def test_data_view_reaches_the_data_and_the_evaluation_env() -> None:
    """data.view Ego: the collection specs and the evaluation env use the robot's camera; the default Allo keeps
    every key; Ego with State data, or an unknown view, is an error at load."""
    pixels = {"arms": ["none"], "data": {"obs": "Pixels", "render_size": 36, "frames": 200}}
    ego = es.SwapConfig.from_dict({**pixels, "data": {**pixels["data"], "view": "Ego"}})
    allo = es.SwapConfig.from_dict({**pixels, "data": {**pixels["data"], "view": "Allo"}})
    default = es.SwapConfig.from_dict(pixels)
    assert {s["view"] for s in es.collect_specs(ego.data, "Gripper")} == {"Ego"}
    env = es.make_env(ego.data)
    assert "-Ego-" in env.spec.id and env.observation_space.shape == (36, 36, 3)
    env.close()
    assert es.unit_key(allo, "none", 0) == es.unit_key(default, "none", 0) != es.unit_key(ego, "none", 0)
    assert es.data_path(Path("c"), es.collect_specs(allo.data, "Gripper")[0]) == \
        es.data_path(Path("c"), es.collect_specs(default.data, "Gripper")[0])
    with pytest.raises(ValueError, match="camera setting of Pixels frames"):
        es.SwapConfig.from_dict({"arms": ["none"], "data": {"obs": "State", "view": "Ego"}})
    with pytest.raises(ValueError, match="unknown data.view 'ego2'"):
        es.SwapConfig.from_dict({**pixels, "data": {**pixels["data"], "view": "ego2"}})


def test_downstream_actor_reaches_iql_and_bc_units(tmp_path: Path) -> None:
    """downstream.actor mixture: IQL's and behaviour cloning's units get the mixture head with n_components, under
    keys of their own (the default keeps every key; n_components alone changes none); end to end; bad values and
    CQLSAC are errors at load."""
    from sb3_icvf.experiments.common import apply_overrides

    values = _cqlsac_values(tmp_path, "downstream.algo=iql", "downstream.steps=4", "downstream.eval_interval=2")
    values["arms"] = ["none", "bc_expert"]
    base = es.SwapConfig.from_dict(values)
    import copy

    mix = es.SwapConfig.from_dict(apply_overrides(copy.deepcopy(values), ["downstream.actor=mixture",
                                                                          "downstream.n_components=3"]))
    for arm in ("none", "bc_expert"):
        kwargs = es.unit_learner(mix, arm, 0)[2]["policy_kwargs"]
        assert (kwargs["actor"], kwargs["n_components"]) == ("mixture", 3)
        assert "actor" not in es.unit_learner(base, arm, 0)[2]["policy_kwargs"]
        assert es.unit_key(mix, arm, 0) != es.unit_key(base, arm, 0)
    only_k = es.SwapConfig.from_dict(apply_overrides(copy.deepcopy(values), ["downstream.n_components=3"]))
    assert es.unit_key(only_k, "none", 0) == es.unit_key(base, "none", 0)
    es.run_embodiment_swap(mix, tmp_path / "out", log=lambda _: None)
    env = es.make_env(mix.data)
    model = es.build_unit(mix, "none", 0, env, es.labelled_data(mix, "none", 0))
    assert model.policy.actor_type == "mixture" and model.policy.n_components == 3
    env.close()
    with pytest.raises(ValueError, match="unknown downstream.actor 'beta'"):
        es.SwapConfig.from_dict(apply_overrides(copy.deepcopy(values), ["downstream.actor=beta"]))
    with pytest.raises(ValueError, match="n_components must be a positive int"):
        es.SwapConfig.from_dict(apply_overrides(copy.deepcopy(values), ["downstream.n_components=0"]))
    with pytest.raises(ValueError, match="is IQL's actor head"):
        es.SwapConfig.from_dict(apply_overrides(copy.deepcopy(values), ["downstream.algo=cqlsac", "downstream.actor=mixture"]))


def test_shipped_cqlsac_smoke_is_the_smoke_config_under_cqlsac() -> None:
    smoke, cql = es.SwapConfig.from_yaml(SMOKE), es.SwapConfig.from_yaml(CQLSAC_SMOKE)
    assert cql.downstream.algo == "cqlsac" and smoke.downstream.algo == "iql"
    assert (cql.arms, cql.seeds, cql.data, cql.pretrain) == (smoke.arms, smoke.seeds, smoke.data, smoke.pretrain)
    assert es.pretrain_path(cql, "icvf_cross", 0) == es.pretrain_path(smoke, "icvf_cross", 0)  # one pre-training


def test_state_twin_is_the_frames_episodes_as_state(tmp_path: Path) -> None:
    """Pixels probes can target the true state: the State twin holds the same episodes row for row (the same
    actions), collected into the cache; other episodes are an error naming the problem."""
    cfg = es.SwapConfig.from_dict({"arms": ["none"], "cache_dir": str(tmp_path), "data": {
        "obs": "Pixels", "render_size": 36, "frames": 240}})
    for spec in es.collect_specs(cfg.data, "Gripper"):
        es.collect_one(tmp_path, spec)
    _, frames = es.load_embodiment(tmp_path, cfg.data, "Gripper")
    twin = es.state_twin(cfg, frames)
    assert len(twin) == len(frames) and twin.observation_space.shape == (17,)
    np.testing.assert_array_equal(np.asarray(twin.actions), np.asarray(frames.actions))
    targets = es.state_targets(twin.get(np.arange(5))["observations"])
    assert targets["robot_xy"].shape == (5, 2) and targets["debris_to_goal"].shape == (5,)
    other = es.SwapConfig.from_dict({"arms": ["none"], "cache_dir": str(tmp_path), "data": {
        "obs": "Pixels", "render_size": 36, "frames": 240, "seed": 7}})
    with pytest.raises(ValueError, match="other episodes than its frames"):
        es.state_twin(other, frames)
