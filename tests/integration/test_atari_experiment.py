"""The Atari experiment (scripts/atari_from_videos.py): the smoke config runs every stage (videos made and
ingested, labelled and oracle data, pre-training, CQL QR-DQN in each mode, the action probe, V(s, z, z)),
resumes from its cache, and bad input (an unknown game or arm, a video folder without the manifest's
videos, a replay folder without the checkpoints asked for) is a clear error."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch as th

pytest.importorskip("ale_py")
pytest.importorskip("cv2")

from sb3_icvf.data.offline import OfflineDataset  # noqa: E402
from sb3_icvf.data.passive import PassiveDataset  # noqa: E402
from sb3_icvf.experiments import atari as ax  # noqa: E402
from sb3_icvf.experiments.common import read_metrics  # noqa: E402
from sb3_icvf.probes import feature_spread  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "zoo_configs" / "experiments" / "atari_smoke.yml"


def _smoke(cache: Path, **over: object) -> ax.AtariConfig:
    values = ax.AtariConfig.from_yaml(SMOKE).to_dict()
    values.update(cache_dir=str(cache), **over)
    return ax.AtariConfig.from_dict(values)


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[ax.AtariConfig, Path, dict]:
    root = tmp_path_factory.mktemp("atari")
    cfg = _smoke(root / "cache")
    out = root / "out"
    return cfg, out, ax.run_atari(cfg, out, log=lambda _: None)


def test_smoke_writes_every_output(smoke_run: tuple[ax.AtariConfig, Path, dict]) -> None:
    cfg, out, result = smoke_run
    for name in ("config.yaml", "metrics.csv", "table.md", "learning_curves.png", "vzz_probe_episode.png",
                 "summary.json", "probes.json"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    for arm in cfg.arms:
        assert summary[f"pong/{arm}/n_seeds"] == 1
        assert np.isfinite(summary[f"pong/{arm}/mean"]) and summary[f"pong/{arm}/std"] == 0.0
    rows = read_metrics(out / "metrics.csv")
    assert {r["arm"] for r in rows} == set(cfg.arms)
    assert sorted({int(r["step"]) for r in rows}) == [2, 4]  # learning curves: every eval_interval
    probes = json.loads((out / "probes.json").read_text())
    for name in ("icvf", "random", "none"):  # the keys the action probe promises, in [0, 1]
        assert 0.0 <= probes[f"{name}_action_probe_accuracy"] <= 1.0
        assert probes[f"pong/{name}_action_probe_accuracy"] == probes[f"{name}_action_probe_accuracy"]
    assert result["probes"] == probes
    table = result["table"]
    assert table.splitlines()[0] == "| arm | Pong | Pong (mean over evaluations) |"
    assert "Action probe" in table and "| majority_class |" in table and "Feature spread" in table
    assert probes["pong/icvf_feature_spread"] >= 0.0
    # The bar to clear: the labelled data's own mean return over its whole episodes (those that end in a
    # termination, not cut by the transition budget), from its metadata, in the table and summary.
    labelled = OfflineDataset.from_npz(ax.labelled_path(cfg, "Pong"))
    ends = np.flatnonzero(labelled.terminations | labelled.truncations)
    returns = [labelled.rewards[a + 1 : b + 1].sum() for a, b in zip([-1, *ends[:-1]], ends, strict=True)
               if labelled.terminations[b]]
    row = f"| labelled data's player (epsilon {cfg.labelled.epsilon}) |"
    if returns:
        assert summary["pong/behaviour/mean"] == pytest.approx(np.mean(returns)) and row in table
    else:  # the smoke data's 300 transitions hold no whole Pong episode: nothing to report, nothing made up
        assert "pong/behaviour/mean" not in summary and row not in table
    units = {r["arm"]: r for r in ax.finished_units(cfg, out)}
    assert units["icvf"]["setting"]["mode"] == "regularised" and units["icvf"]["setting"]["alpha"] == 10.0
    assert units["icvf_frozen"]["setting"]["mode"] == "frozen"
    assert units["none"]["setting"]["mode"] == "finetuned"
    assert units["oracle"]["labelled"] == 200 and units["none"]["labelled"] == 300


def test_the_labelled_players_return_is_reported_from_the_data_metadata(tmp_path: Path) -> None:
    cfg = _smoke(tmp_path / "cache")
    assert ax.behaviour_return(tmp_path / "missing.npz") is None
    path = ax.labelled_path(cfg, "Pong")
    path.parent.mkdir(parents=True)
    np.savez(path, metadata=np.array(json.dumps({"mean_return": -12.5})))
    summary, table = ax.summarise(cfg, [], {})
    assert summary["pong/behaviour/mean"] == -12.5
    assert f"| labelled data's player (epsilon {cfg.labelled.epsilon}) | -12.5 |" in table
    np.savez(path, metadata=np.array(json.dumps({"mean_return": None})))  # no whole episode collected
    summary, table = ax.summarise(cfg, [], {})
    assert "pong/behaviour/mean" not in summary and "labelled data's player" not in table


def test_a_shared_pretraining_seed_serves_other_downstream_seeds(tmp_path: Path) -> None:
    base = _smoke(tmp_path)
    other = _smoke(tmp_path, seeds=[100], pretrain={**base.to_dict()["pretrain"], "seed": base.seeds[0]})
    for steps in (0, None):  # the random init and the pre-trained checkpoint
        assert ax.pretrain_path(other, "Pong", "icvf", 100, steps) == ax.pretrain_path(base, "Pong", "icvf",
                                                                                       base.seeds[0], steps)
    alone = _smoke(tmp_path, seeds=[100])
    assert ax.pretrain_path(alone, "Pong", "icvf", 100) != ax.pretrain_path(base, "Pong", "icvf", base.seeds[0])
    with pytest.raises(ValueError, match="pretrain.seed"):
        _smoke(tmp_path, pretrain={"seed": "zero"})


def test_standardized_features_unit(smoke_run: tuple[ax.AtariConfig, Path, dict], tmp_path: Path) -> None:
    """downstream.standardize_features: phi enters the head standardised by labelled-frame statistics; the
    option's default keeps the unit keys that runs made before it had."""
    from sb3_icvf.algos import CQLQRDQN

    cfg, _, _ = smoke_run
    values = cfg.to_dict()
    values["downstream"] = {**values["downstream"], "standardize_features": True, "standardize_frames": 50}
    on = ax.AtariConfig.from_dict(values)
    assert ax.unit_key(on, "Pong", "icvf_frozen", 0) != ax.unit_key(cfg, "Pong", "icvf_frozen", 0)
    plain = {k: v for k, v in cfg.to_dict()["downstream"].items() if not k.startswith("standardize")}
    assert ax.unit_key(ax.AtariConfig.from_dict({**cfg.to_dict(), "downstream": plain}), "Pong", "icvf_frozen",
                       0) == ax.unit_key(cfg, "Pong", "icvf_frozen", 0)
    result = ax.downstream_one(on.to_dict(), str(tmp_path), "Pong", "icvf_frozen", 0)
    model = CQLQRDQN.load(result["model"], device="cpu")
    extractor = model.policy.quantile_net.features_extractor
    assert extractor.feature_mean is not None and th.isfinite(extractor.feature_inv_std).all()
    with pytest.raises(ValueError, match="standardize_features must be true or false"):
        ax.AtariConfig.from_dict({**values, "downstream": {**values["downstream"], "standardize_features": "yes"}})


def test_smoke_data_is_what_the_config_asks(smoke_run: tuple[ax.AtariConfig, Path, dict]) -> None:
    cfg, _, _ = smoke_run
    passive = PassiveDataset.from_npz(ax.passive_path(cfg, "Pong"))
    assert passive.obs_shape == (4, 84, 84) and passive.observations.dtype == np.uint8
    assert passive.metadata["source"] == "videos"  # ingested from the generated, corrupted video
    assert 100 <= len(passive) <= 130  # 240 frames at 30 fps, frame skip 2
    video = passive.metadata["videos"][0]
    assert video["frame_skip"] == 2
    manifest = ax.passive_path(cfg, "Pong").with_suffix("") / "manifest.yaml"
    assert manifest.is_file()
    labelled = OfflineDataset.from_npz(ax.labelled_path(cfg, "Pong"))
    assert len(labelled) == 300 and labelled.metadata["epsilon"] == 0.3
    oracle = OfflineDataset.from_npz(ax.oracle_path(cfg, "Pong"))
    assert oracle.metadata["epsilon"] == cfg.videos.epsilon  # the videos' player, not the labelled data's


def test_rerun_reuses_the_cache_and_report_only_matches(smoke_run: tuple[ax.AtariConfig, Path, dict]) -> None:
    cfg, out, result = smoke_run
    stamps = {p: p.stat().st_mtime_ns for p in Path(cfg.cache_dir).rglob("*.npz")}
    again = ax.run_atari(ax.AtariConfig.from_dict({**cfg.to_dict(), "code": {}}), out, log=lambda _: None)
    assert again["table"] == result["table"]
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps  # no dataset was remade
    run_seconds = json.loads((out / "summary.json").read_text())["seconds"]
    report = ax.run_atari(ax.AtariConfig.from_dict({**cfg.to_dict(), "code": {}}),
                          out, log=lambda _: None, report_only=True)
    assert report["table"] == result["table"]
    rebuilt = json.loads((out / "summary.json").read_text())  # the run's wall time stays, the report's beside it
    assert rebuilt["seconds"] == run_seconds and rebuilt["report_seconds"] >= 0
    with pytest.raises(FileNotFoundError, match="have not run yet"):
        ax.run_atari(ax.AtariConfig.from_dict({**cfg.to_dict(), "seeds": [0, 5]}), out, log=lambda _: None,
                     report_only=True)


def test_feature_spread_tells_a_constant_phi_from_a_moving_one() -> None:
    rng = np.random.default_rng(0)
    constant = np.ones((50, 8)) * 0.1 + rng.normal(0, 1e-6, (50, 8))
    moving = rng.normal(0, 1, (50, 8))
    assert feature_spread(constant) < 1e-4 < 0.5 < feature_spread(moving)
    assert feature_spread(np.zeros((5, 3))) == 0.0
    with pytest.raises(ValueError, match="N >= 2"):
        feature_spread(np.ones((1, 3)))
    with pytest.raises(ValueError, match="finite"):
        feature_spread(np.full((3, 3), np.nan))


def test_linear_probe_reads_a_linear_rule() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, 5))
    actions = (x[:, 0] > 0).astype(np.int64) + 2 * (x[:, 1] > 0)
    test = np.arange(400) >= 300
    assert ax.linear_probe_accuracy(x, actions, test, 4) > 0.8
    assert ax.linear_probe_accuracy(rng.normal(size=(400, 5)), actions, test, 4) < 0.5


def test_bad_config_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown game"):
        _smoke(tmp_path, games=["Pacman"])
    with pytest.raises(ValueError, match="unknown arm 'icvf_magic'"):
        _smoke(tmp_path, arms=["none", "icvf_magic"])
    with pytest.raises(ValueError, match="unknown experiment config keys"):
        ax.AtariConfig.from_dict({"gmaes": ["Pong"]})
    with pytest.raises(ValueError, match="unknown downstream keys"):
        ax.AtariConfig.from_dict({"downstream": {"stepz": 3}})
    with pytest.raises(ValueError, match="oracle arm needs videos made here"):
        _smoke(tmp_path, videos={"video_dir": str(tmp_path)})
    with pytest.raises(ValueError, match="no pre-training to regularise"):
        ax.arm_setting(ax.DownstreamConfig(arm_settings={"none": {"mode": "regularised"}}), "none")
    with pytest.raises(ValueError, match="sets \\['policy_kwargs'\\], which the experiment sets itself"):
        ax.DownstreamConfig(cql={"policy_kwargs": {}})
    with pytest.raises(ValueError, match=r"unknown downstream.cql keys \['learning_rate:1e-3'\]: CQLQRDQN"):
        ax.DownstreamConfig(cql={"learning_rate:1e-3": None})  # a --set without the space YAML needs
    with pytest.raises(ValueError, match="downstream.cql .*cql_alpha"):
        ax.DownstreamConfig(cql={"cql_alpha": -1.0})


def test_video_folder_without_the_manifests_videos(tmp_path: Path) -> None:
    folder = tmp_path / "videos"
    folder.mkdir()
    (folder / "manifest.yaml").write_text(
        "videos:\n  - {game: Pong, video_id: abc, clip_window: [0, 0, 160, 120], start_frame: 0, frame_skip: 1}\n")
    cfg = _smoke(tmp_path / "cache", arms=["none", "icvf"], videos={"video_dir": str(folder)})
    with pytest.raises(FileNotFoundError, match=r"holds none of the manifest's 1 Pong videos \(e.g. abc.mp4\)"):
        ax.make_passive(cfg.to_dict(), "Pong")
    cfg = _smoke(tmp_path / "cache", games=["Breakout"], arms=["none"], videos={"video_dir": str(folder)})
    with pytest.raises(ValueError, match="has no Breakout videos"):
        ax.make_passive(cfg.to_dict(), "Breakout")
    cfg = _smoke(tmp_path / "cache", arms=["none"], videos={"video_dir": str(tmp_path / "nowhere")})
    with pytest.raises(FileNotFoundError, match="is not a folder"):
        ax.make_passive(cfg.to_dict(), "Pong")


def test_replay_folder_without_the_checkpoints(tmp_path: Path) -> None:
    folder = tmp_path / "Pong" / "replay_logs"
    folder.mkdir(parents=True)
    cfg = _smoke(tmp_path / "cache", labelled={"replay_dir": str(tmp_path / "{game}" / "replay_logs"),
                                               "replay_checkpoints": [3, 4], "transitions": 100})
    with pytest.raises(FileNotFoundError, match=r"lacks the replay checkpoints \[3, 4\]"):
        ax.make_labelled(cfg.to_dict(), "Pong")
    cfg = _smoke(tmp_path / "cache", labelled={"replay_dir": str(tmp_path / "missing"), "transitions": 100})
    with pytest.raises(FileNotFoundError, match="is not a folder"):
        ax.make_labelled(cfg.to_dict(), "Pong")


def test_script_writes_the_probe_json(smoke_run: tuple[ax.AtariConfig, Path, dict], tmp_path: Path) -> None:
    from scripts.atari_from_videos import main

    cfg, out, result = smoke_run  # the smoke run's cache: every stage is reused
    path = tmp_path / "probes.json"
    assert main(["--config", str(SMOKE), "--out", str(out), "--json", str(path),
                 "--set", f"cache_dir={cfg.cache_dir}"]) == 0
    assert json.loads(path.read_text()) == result["probes"]


@pytest.mark.parametrize("name", ["atari_smoke", "atari_cpu", "atari_paper"])
def test_shipped_configs_parse(name: str) -> None:
    cfg = ax.AtariConfig.from_yaml(ROOT / "zoo_configs" / "experiments" / f"{name}.yml")
    assert cfg.name == name and {"none", "icvf"} <= set(cfg.arms)
    for arm in cfg.arms:
        ax.arm_setting(cfg.downstream, arm)


def test_rlv_arm_labels_the_videos_with_rlv_models(smoke_run: tuple[ax.AtariConfig, Path, dict], tmp_path: Path) -> None:
    """The rlv arm: the videos' frames join the labelled transitions with actions from an inverse model and
    rewards from a reward model fitted on them; downstream.rlv sizes the models, and unknown keys fail."""
    cfg, _, _ = smoke_run
    values = cfg.to_dict()
    values["downstream"] = {**values["downstream"], "rlv": {"steps": 3, "batch_size": 8}}
    rlv_cfg = ax.AtariConfig.from_dict({**values, "arms": ["none", "rlv"]})
    assert ax.unit_key(rlv_cfg, "Pong", "none", 0) != ax.unit_key(cfg, "Pong", "none", 0)  # the models' sizes count
    result = ax.downstream_one(rlv_cfg.to_dict(), str(tmp_path), "Pong", "rlv", 0)
    passive = PassiveDataset.from_npz(ax.passive_path(cfg, "Pong"))
    assert result["labelled"] == cfg.labelled.transitions
    assert result["relabelled"] == len(passive.transition_indices) > 0
    assert np.isfinite(result["final"])
    with pytest.raises(ValueError, match="unknown downstream.rlv keys"):
        ax.AtariConfig.from_dict({**values, "downstream": {**values["downstream"], "rlv": {"stepz": 3}}})


def test_bc_and_random_frozen_arms(smoke_run: tuple[ax.AtariConfig, Path, dict]) -> None:
    """bc trains the same network by cross-entropy alone; random_frozen keeps the random initialisation fixed."""
    from sb3_icvf.algos import CQLQRDQN
    from sb3_icvf.methods import load_pretrainer

    cfg, out, _ = smoke_run
    bc = json.loads(ax.unit_path(out, "Pong", "bc", 0).read_text())
    frozen = json.loads(ax.unit_path(out, "Pong", "random_frozen", 0).read_text())
    assert bc["setting"]["mode"] == "finetuned" and frozen["setting"]["mode"] == "frozen"
    model = CQLQRDQN.load(bc["model"], device="cpu")
    assert (model.td_weight, model.cql_alpha) == (0.0, 1.0)
    trained = CQLQRDQN.load(frozen["model"], device="cpu").policy.quantile_net.features_extractor
    init = load_pretrainer(ax.arm_checkpoint(cfg, "Pong", "random_frozen", 0), device="cpu").network.encoder
    for a, b in zip(trained.encoder.state_dict().values(), init.state_dict().values(), strict=True):
        assert th.equal(a, b)  # frozen: the encoder is the random initialisation, unchanged


def test_an_arm_with_an_unknown_learner_is_refused() -> None:
    with pytest.raises(ValueError, match=r"learner one of \('cql', 'bc'\)"):
        ax.register_arm("bc_typo", ax.ArmSpec(None, mode="frozen", learner="bcc"))
    assert "bc_typo" not in ax.ARMS
