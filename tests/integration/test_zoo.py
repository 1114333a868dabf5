"""rl_zoo3 runs of the offline learners: train / enjoy / plots through rl_zoo3's own scripts, recipes, errors."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from sb3_icvf.zoo import RECIPES, Recipe, ZooConfigError, ZooDataNotFoundError, load_offline_dataset, main
from sb3_icvf.zoo.algos import ZooIQL, algorithm_keys, representation_settings
from sb3_icvf.zoo.datasets import CACHE_ENV, parse_data_spec

SWEEP = "SweepToTop-Gripper-State-Allo-TestLayout-v0"
TINY_SWEEP = "recipe:sweep/gripper-state-mixed?expert=2&noisy=2"


def write_conf(path: Path, env_id: str, **section) -> str:
    path.write_text(yaml.safe_dump({env_id: section}))
    return str(path)


def iql_section(**extra) -> dict:
    return {"n_timesteps": 50, "policy": "MlpPolicy", "dataset": TINY_SWEEP, "batch_size": 32,
            "policy_kwargs": "dict(net_arch=[32, 32])", **extra}


@pytest.fixture(scope="module")
def zoo(tmp_path_factory):
    """A private data cache, a headless matplotlib, and one tiny IQL zoo run with evaluations."""
    pytest.importorskip("rl_zoo3")
    pytest.importorskip("pymunk")
    import matplotlib

    matplotlib.use("Agg")
    root = tmp_path_factory.mktemp("zoo")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(CACHE_ENV, str(root / "cache"))
        conf = write_conf(root / "iql.yml", SWEEP, **iql_section())
        logs = root / "logs"
        main(["train", "--algo", "iql", "--env", SWEEP, "-conf", conf, "-n", "50", "-f", str(logs),
              "--eval-freq", "25", "--eval-episodes", "2", "--seed", "0", "--verbose", "0"])
        yield {"root": root, "logs": logs, "conf": conf, "run": logs / "iql" / f"{SWEEP}_1"}


def test_train_writes_a_zoo_run(zoo):
    run = zoo["run"]
    assert (run / f"{SWEEP}.zip").is_file()
    assert (run / "best_model.zip").is_file()
    evals = np.load(run / "evaluations.npz")
    assert list(evals["timesteps"]) == [25, 50] and evals["results"].shape == (2, 2)
    saved = yaml.load((run / SWEEP / "config.yml").read_text(), Loader=yaml.UnsafeLoader)  # as rl_zoo3 reads it
    assert saved["dataset"] == TINY_SWEEP and saved["n_timesteps"] == 50
    rows = (run / "evaluation_0.monitor.csv").read_text().strip().splitlines()
    assert len(rows) == 2 + 4  # header, column names, 2 evaluations x 2 episodes
    assert len(list(Path(zoo["root"], "cache").glob("*.npz"))) == 1


def test_zip_loads_without_the_dataset(zoo):
    from sb3_icvf.algos import IQL

    model = IQL.load(zoo["run"] / f"{SWEEP}.zip")
    assert model.dataset is None
    action, _ = model.predict(np.zeros(model.observation_space.shape, dtype=np.float32), deterministic=True)
    assert action.shape == model.action_space.shape


def test_enjoy_and_plots(zoo, capsys):
    logs = str(zoo["logs"])
    main(["enjoy", "--algo", "iql", "--env", SWEEP, "-f", logs, "--no-render", "-n", "20"])
    out = zoo["root"] / "plots"
    main(["all_plots", "-a", "iql", "-e", SWEEP, "-f", logs, "--no-display", "-o", str(out)])
    results = pickle.loads(out.with_suffix(".pkl").read_bytes())
    curve = results[SWEEP][f"IQL-{logs}"]
    assert list(curve["timesteps"]) == [25, 50]
    main(["plot_train", "-a", "iql", "-e", SWEEP, "-f", logs, "-x", "episodes", "-w", "1"])
    assert "evaluation episodes" in capsys.readouterr().out


def test_continue_training_reattaches_the_dataset(zoo):
    main(["train", "--algo", "iql", "--env", SWEEP, "-conf", zoo["conf"], "-n", "10", "-f", str(zoo["logs"]),
          "-i", str(zoo["run"] / f"{SWEEP}.zip"), "--eval-freq", "-1", "--verbose", "0"])
    assert (zoo["logs"] / "iql" / f"{SWEEP}_2" / f"{SWEEP}.zip").is_file()


def test_cql_qrdqn_on_cartpole(zoo):
    conf = write_conf(zoo["root"] / "cql.yml", "CartPole-v1", n_timesteps=30, policy="MlpPolicy",
                      dataset="recipe:cartpole/scripted?transitions=300", batch_size=32, target_update_interval=10,
                      policy_kwargs="dict(n_quantiles=5, net_arch=[16])")
    main(["train", "--algo", "cql_qrdqn", "--env", "CartPole-v1", "-conf", conf, "-f", str(zoo["logs"]),
          "--eval-freq", "15", "--eval-episodes", "1", "--seed", "0", "--verbose", "0"])
    run = zoo["logs"] / "cql_qrdqn" / "CartPole-v1_1"
    assert (run / "CartPole-v1.zip").is_file() and (run / "evaluations.npz").is_file()
    main(["enjoy", "--algo", "cql_qrdqn", "--env", "CartPole-v1", "-f", str(zoo["logs"]), "--no-render", "-n", "10"])


def test_pretrain_then_iql_on_the_checkpoint(zoo):
    from sb3_icvf.algos import IQL
    from sb3_icvf.extractor import PretrainedFeaturesExtractor

    icvf_conf = write_conf(zoo["root"] / "icvf.yml", SWEEP, n_timesteps=20, dataset=TINY_SWEEP, hidden_dims=[16, 16],
                           batch_size=32, ensemble_size=1)
    main(["pretrain", "--env", SWEEP, "-conf", icvf_conf, "-f", str(zoo["logs"]), "--verbose", "0"])
    ckpt = zoo["logs"] / "icvf" / f"{SWEEP}_1" / "icvf.pt"
    assert ckpt.is_file() and (ckpt.parent / "config.yml").is_file()
    conf = write_conf(zoo["root"] / "iql_icvf.yml", SWEEP,
                      **iql_section(checkpoint=str(ckpt), representation_mode="regularised", alpha=1.0))
    main(["train", "--algo", "iql", "--env", SWEEP, "-conf", conf, "-n", "5", "-f", str(zoo["root"] / "logs_icvf"),
          "--eval-freq", "-1", "--verbose", "0"])
    ckpt.unlink()  # the zip records the extractor's architecture: it loads without the checkpoint
    model = IQL.load(zoo["root"] / "logs_icvf" / "iql" / f"{SWEEP}_1" / f"{SWEEP}.zip")
    assert isinstance(model.policy.vf_features_extractor, PretrainedFeaturesExtractor)
    assert model.representation_alpha == 1.0 and not model.policy.vf_features_extractor.freeze


def test_pretrain_another_method_then_iql_regularised_on_it(zoo):
    from sb3_icvf.algos import IQL
    from sb3_icvf.baselines import load_pretrainer
    from sb3_icvf.zoo.pretrain import check_pretrain_section

    conf = write_conf(zoo["root"] / "vip.yml", SWEEP, method="vip", n_timesteps=10, dataset=TINY_SWEEP,
                      hidden_dims=[16, 16], batch_size=32)
    main(["pretrain", "--env", SWEEP, "-conf", conf, "-f", str(zoo["logs"]), "--verbose", "0"])
    ckpt = zoo["logs"] / "vip" / f"{SWEEP}_1" / "vip.pt"
    loaded = load_pretrainer(ckpt, device="cpu")
    assert loaded.METHOD == "vip"
    iql_conf = write_conf(zoo["root"] / "iql_vip.yml", SWEEP,
                          **iql_section(checkpoint=str(ckpt), representation_mode="regularised", alpha=1.0))
    main(["train", "--algo", "iql", "--env", SWEEP, "-conf", iql_conf, "-n", "4", "-f", str(zoo["root"] / "logs_vip"),
          "--eval-freq", "-1", "--verbose", "0"])
    model = IQL.load(zoo["root"] / "logs_vip" / "iql" / f"{SWEEP}_1" / f"{SWEEP}.zip")
    assert model.num_timesteps == 4 and model.representation_alpha == 1.0
    with pytest.raises(ZooConfigError, match=r"unknown method 'byol'; valid methods: \['apv', 'cpc'"):
        check_pretrain_section({"method": "byol", "dataset": TINY_SWEEP}, "x")
    with pytest.raises(ZooConfigError, match=r"unknown key\(s\) \['goal_mode'\].*\(VIPConfig\)"):
        check_pretrain_section({"method": "vip", "dataset": TINY_SWEEP, "goal_mode": "atari"}, "x")


@pytest.mark.parametrize(
    ("section", "error", "match"),
    [
        ({"learning_rat": 1e-3}, ZooConfigError, r"unknown key\(s\) \['learning_rat'\].*valid keys: \[.*'learning_rate'"),
        ({"dataset": "recipe:sweep/nope"}, ZooConfigError, r"unknown recipe 'sweep/nope'; valid recipes: \[.*'cartpole/scripted'"),
        ({"dataset": "recipe:cartpole/scripted?episodes=3"}, ZooConfigError, r"unknown parameter.*valid: \['epsilon'"),
        ({"dataset": "no/such/data.npz"}, ZooDataNotFoundError, r"dataset file no/such/data.npz not found"),
        ({"alpha": 3.0}, ZooConfigError, r"\['alpha'\] need a checkpoint"),
        ({"checkpoint": "x.pt", "representation_mode": "melted"}, ZooConfigError, r"unknown representation_mode 'melted'; valid"),
        ({"normalize": True}, ZooConfigError, r"normalize is not supported"),
        ({"seed": 3}, ZooConfigError, r"\['seed'\] come from rl_zoo3's command line"),
    ],
)
def test_bad_config_fails_before_the_run(zoo, tmp_path, section, error, match):
    conf = write_conf(tmp_path / "bad.yml", SWEEP, **iql_section(**section))
    logs = tmp_path / "logs"
    with pytest.raises(error, match=match):
        main(["train", "--algo", "iql", "--env", SWEEP, "-conf", conf, "-n", "5", "-f", str(logs)])
    assert not logs.exists()  # checked before rl_zoo3 made a run folder


def test_missing_checkpoint_and_section(zoo, tmp_path):
    conf = write_conf(tmp_path / "c.yml", SWEEP, **iql_section(checkpoint=str(tmp_path / "none.pt")))
    with pytest.raises(ZooDataNotFoundError, match=r"checkpoint .*none.pt not found.*sb3_icvf.zoo pretrain"):
        main(["train", "--algo", "iql", "--env", SWEEP, "-conf", conf, "-n", "5", "-f", str(tmp_path)])
    with pytest.raises(ZooConfigError, match=r"no section for CartPole-v1.*sections: \['SweepToTop"):
        main(["train", "--algo", "iql", "--env", "CartPole-v1", "-conf", conf, "-n", "5", "-f", str(tmp_path)])


def test_missing_rl_zoo3_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "rl_zoo3", None)  # import rl_zoo3 now raises ImportError
    with pytest.raises(ImportError, match=r"pip install sb3-icvf\[zoo\]"):
        main(["train", "--algo", "iql", "--env", SWEEP])


def test_module_entry_point_reports_errors_in_one_line():
    proc = subprocess.run([sys.executable, "-m", "sb3_icvf.zoo", "trian"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "error: unknown command 'trian'; valid: ['train', 'enjoy', 'plot_train', 'all_plots', 'plot_from_file', "
        "'pretrain', 'recipes']"
    ]


def test_representation_modes(tmp_path):
    ckpt = tmp_path / "icvf.pt"
    ckpt.write_bytes(b"")
    unchecked = {"check_files": False}  # the structure alone; with check_files the spec is read from the file
    frozen, a0 = representation_settings(str(ckpt), None, None, None, {"net_arch": [8]}, **unchecked)
    assert frozen["features_extractor_kwargs"] == {"checkpoint": str(ckpt), "freeze": True} and a0 == 0.0
    assert frozen["net_arch"] == [8]
    tuned, a1 = representation_settings(str(ckpt), "finetuned", None, None, {}, **unchecked)
    assert tuned["features_extractor_kwargs"]["freeze"] is False and a1 == 0.0
    _, a2 = representation_settings(str(ckpt), "regularized", None, None, {}, **unchecked)
    assert a2 == 10.0
    with pytest.raises(ValueError, match="icvf.pt"):  # an empty file is no checkpoint
        representation_settings(str(ckpt), None, None, None, {})
    with pytest.raises(ZooConfigError, match="apply only to representation_mode: regularised"):
        representation_settings(str(ckpt), "frozen", 5.0, None, {})
    with pytest.raises(ZooConfigError, match="remove features_extractor_class"):
        representation_settings(str(ckpt), "frozen", None, None, {"features_extractor_class": object})


def test_algorithm_keys():
    keys = algorithm_keys(ZooIQL)
    assert {"policy", "learning_rate", "expectile", "policy_kwargs"} <= set(keys)
    assert not {"dataset", "seed", "buffer_size", "representation_alpha"} & set(keys)


def test_recipes_are_keyed_cached_and_made_once(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    calls = []

    def build(transitions: int, seed: int):
        from sb3_icvf.experiments.offline_sanity import cartpole_controller, collect

        calls.append(transitions)
        return collect("CartPole-v1", cartpole_controller(0.5), transitions, seed)[0]

    monkeypatch.setitem(RECIPES, "test/tiny", Recipe("test/tiny", "CartPole-v1", "tiny", build, {"transitions": 50, "seed": 0}))
    a = load_offline_dataset("recipe:test/tiny", verbose=0)
    b = load_offline_dataset({"recipe": "test/tiny", "transitions": 50}, verbose=0)
    c = load_offline_dataset("recipe:test/tiny?transitions=60", verbose=0)
    assert calls == [50, 60] and len(a) == len(b) and len(c) >= 60
    assert a.metadata["recipe"] == "test/tiny" and a.metadata["recipe_params"] == {"transitions": 50, "seed": 0}
    assert len(list(tmp_path.glob("test__tiny-v1-*.npz"))) == 2 and not list(tmp_path.glob(".*tmp"))
    with pytest.raises(ZooConfigError, match="parameter 'transitions' must be a int"):
        parse_data_spec("recipe:test/tiny?transitions=1.5")


def test_recipe_env_ids_are_registered(capsys):
    pytest.importorskip("pymunk")
    import gymnasium as gym

    import envs  # noqa: F401

    assert {r.env_id for r in RECIPES.values()} <= set(gym.envs.registry)
    assert main(["recipes"]) == 0
    assert f"recipe:sweep/gripper-state-mixed  [{SWEEP}]  expert=30 noisy=60" in capsys.readouterr().out


# ----------------------------------------------------------------------------- rl_zoo3's own algorithms
@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory) -> dict[int, Path]:
    """Tiny ICVF checkpoints (2 steps, phi of 8 features) on random 3- and 4-vectors (Pendulum, CartPole)."""
    pytest.importorskip("rl_zoo3")
    from sb3_icvf.data import PassiveDataset
    from sb3_icvf.icvf import ICVF

    root = tmp_path_factory.mktemp("ckpt")
    out = {}
    for dim in (3, 4):
        obs = np.random.default_rng(dim).standard_normal((200, dim)).astype(np.float32)
        data = PassiveDataset.from_arrays(obs, np.arange(200) % 50 == 49)
        out[dim] = root / f"icvf{dim}.pt"
        ICVF(data, {"hidden_dims": [16, 8], "ensemble_size": 1, "batch_size": 16}).fit(2, checkpoint_path=out[dim], log_interval=0)
    return out


def _capture_script(monkeypatch, module: str, function: str) -> list[list[str]]:
    """Replace rl_zoo3's script ``module.function`` by one that records ``sys.argv``."""
    import importlib

    seen: list[list[str]] = []
    monkeypatch.setattr(importlib.import_module(module), function, lambda: seen.append(sys.argv[1:]))
    return seen


def test_every_algo_trains_on_one_thread_unless_told(monkeypatch):
    pytest.importorskip("rl_zoo3")
    train = _capture_script(monkeypatch, "rl_zoo3.train", "train")
    enjoy = _capture_script(monkeypatch, "rl_zoo3.enjoy", "enjoy")
    main(["train", "--algo", "sac", "--env", "Pendulum-v1"])
    main(["train", "--algo", "ppo", "--env", "CartPole-v1", "--num-threads", "4"])
    main(["train", "--algo", "dqn", "--env", "CartPole-v1", "--num-threads=-1"])
    main(["enjoy", "--algo", "td3", "--env", "Pendulum-v1"])
    assert train == [["--algo", "sac", "--env", "Pendulum-v1", "--num-threads", "1"],
                     ["--algo", "ppo", "--env", "CartPole-v1", "--num-threads", "4"],
                     ["--algo", "dqn", "--env", "CartPole-v1", "--num-threads=-1"]]
    assert enjoy == [["--algo", "td3", "--env", "Pendulum-v1", "--num-threads", "1"]]


ONLINE_RUNS = {  # rl_zoo3's own hyperparameters for the env, shrunk by -params to a few updates
    "sac": ("Pendulum-v1", 3, ["learning_starts:0", "batch_size:8", "buffer_size:100"], "20"),
    "td3": ("Pendulum-v1", 3, ["learning_starts:0", "batch_size:8", "buffer_size:100", "train_freq:1",
                               "gradient_steps:1"], "20"),
    "ppo": ("CartPole-v1", 4, ["n_envs:1", "n_steps:32", "batch_size:16", "n_epochs:1"], "32"),
    "dqn": ("CartPole-v1", 4, ["learning_starts:0", "batch_size:8", "buffer_size:100", "train_freq:4",
                               "gradient_steps:1"], "20"),
}


@pytest.mark.parametrize("algo", sorted(ONLINE_RUNS))
def test_online_algos_take_a_checkpoint(tmp_path, checkpoints, algo):
    import shutil

    import rl_zoo3
    import torch as th

    from sb3_icvf.extractor import PretrainedFeaturesExtractor

    env_id, dim, params, steps = ONLINE_RUNS[algo]
    ckpt = tmp_path / "icvf.pt"
    shutil.copy(checkpoints[dim], ckpt)
    mode = ["representation_mode:'finetuned'"] if algo == "ppo" else []  # frozen is the default
    main(["train", "--algo", algo, "--env", env_id, "-n", steps, "-f", str(tmp_path / "logs"), "--eval-freq", "-1",
          "--verbose", "0", "--seed", "0", "-params", f"checkpoint:'{ckpt}'", *mode, *params])
    zip_path = tmp_path / "logs" / algo / f"{env_id}_1" / f"{env_id}.zip"
    trained = th.load(ckpt, weights_only=True)["network"]
    ckpt.unlink()  # the zip records the extractor's architecture: SB3's own class loads it without the file
    base = rl_zoo3.ALGOS[algo]._base()
    model = base.load(zip_path, device="cpu")
    extractors = [m for m in model.policy.modules() if isinstance(m, PretrainedFeaturesExtractor)]
    assert extractors and all(e.freeze is (algo != "ppo") for e in extractors)
    if algo != "ppo":  # frozen: the weights are still the checkpoint's after the updates (a target copy's
        for extractor in extractors:  # Polyak average of two equal tensors may move by rounding)
            for key, value in extractor.state_dict().items():
                assert th.allclose(value, trained[key], rtol=1e-5, atol=1e-7), key
    else:
        assert all(p.requires_grad for p in extractors[0].parameters())


def test_online_checkpoint_errors_are_one_line(tmp_path, checkpoints):
    from stable_baselines3 import PPO

    logs = tmp_path / "logs"
    train = ["train", "--algo", "sac", "--env", "Pendulum-v1", "-n", "5", "-f", str(logs), "--eval-freq", "-1"]
    with pytest.raises(ZooDataNotFoundError, match=r"checkpoint .*none.pt not found.*sb3_icvf.zoo pretrain"):
        main([*train, "-params", f"checkpoint:'{tmp_path / 'none.pt'}'"])
    model_zip = tmp_path / "ppo.zip"
    PPO("MlpPolicy", "CartPole-v1", n_steps=16, batch_size=16).save(model_zip)
    with pytest.raises(ZooConfigError, match=r"checkpoint: .*ppo.zip is not an sb3-icvf checkpoint \(it is an SB3 model zip"):
        main([*train, "-params", f"checkpoint:'{model_zip}'"])
    with pytest.raises(ZooConfigError, match=r"regularised .* is the offline learners'"):
        main([*train, "-params", f"checkpoint:'{checkpoints[3]}'", "representation_mode:'regularised'"])
    with pytest.raises(ZooConfigError, match=r"\['representation_mode'\] need a checkpoint"):
        main([*train, "-params", "representation_mode:'frozen'"])
    assert not logs.exists()  # all checked before rl_zoo3 made a run folder
    with pytest.raises(ZooConfigError, match=r"zoo SAC: \['alpha'\] are keys of the offline learners"):
        main([*train, "-params", f"checkpoint:'{checkpoints[3]}'", "alpha:1.0"])
    with pytest.raises(ZooConfigError, match=r"zoo SAC: unknown key\(s\) \['learning_rat'\]; valid keys: \[.*'learning_rate'"):
        main([*train, "-params", "learning_rat:1.0"])


def test_online_space_mismatch_exits_2_in_one_line(tmp_path, checkpoints):
    """End to end: a checkpoint of 3-vectors on CartPole's 4-vectors names both spaces, exit status 2."""
    proc = subprocess.run(
        [sys.executable, "-m", "sb3_icvf.zoo", "train", "--algo", "dqn", "--env", "CartPole-v1", "-n", "5",
         "-f", str(tmp_path / "logs"), "--eval-freq", "-1", "-params", f"checkpoint:'{checkpoints[3]}'"],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (
        f"error: zoo DQN: observation space mismatch: the checkpoint {checkpoints[3]} was trained on vector (3,) "
        "float32 observations, but this one is vector (4,) float32"
    )


def test_register_wraps_rl_zoo3s_algorithms():
    rl_zoo3 = pytest.importorskip("rl_zoo3")
    from stable_baselines3 import SAC

    from sb3_icvf.zoo import register
    from sb3_icvf.zoo.algos import ONLINE_ALGOS, ZooSAC

    register()
    register()  # idempotent
    assert rl_zoo3.ALGOS["sac"] is ZooSAC and issubclass(ZooSAC, SAC) and ZooSAC._base() is SAC
    assert {name for name, cls in rl_zoo3.ALGOS.items() if cls in ONLINE_ALGOS.values()} == set(ONLINE_ALGOS)
    assert rl_zoo3.ALGOS["ars"].__name__ == "ARS"  # its policies take no features extractor


def test_default_configs_are_package_data(monkeypatch, tmp_path):
    """Without -conf, train and pretrain read the configs shipped in sb3_icvf/zoo/configs/ (importlib.resources),
    wherever the working directory is; every shipped section passes its learner's key check."""
    pytest.importorskip("rl_zoo3")
    from sb3_icvf.zoo.cli import default_conf, prepare_train
    from sb3_icvf.zoo.pretrain import check_pretrain_section, read_section

    monkeypatch.chdir(tmp_path)
    shipped = Path(__file__).resolve().parents[2] / "sb3_icvf" / "zoo" / "configs"
    for algo in ("iql", "cql_qrdqn", "icvf"):
        assert Path(default_conf(algo)) == shipped / f"{algo}.yml"
    for algo in ("iql", "cql_qrdqn"):
        for env_id in yaml.safe_load((shipped / f"{algo}.yml").read_text()):
            args = prepare_train(["--algo", algo, "--env", env_id])
            assert args[-2:] == ["-conf", str(shipped / f"{algo}.yml")]
    for env_id in yaml.safe_load((shipped / "icvf.yml").read_text()):
        check_pretrain_section(read_section(default_conf("icvf"), env_id), env_id)
    with pytest.raises(ZooConfigError, match="no default config sac.yml"):
        default_conf("sac")


def test_train_help_needs_no_env_section(monkeypatch):
    """``train --algo iql --help`` prints rl_zoo3's help (the default env, CartPole-v1, has no IQL section)."""
    pytest.importorskip("rl_zoo3")
    train = _capture_script(monkeypatch, "rl_zoo3.train", "train")
    main(["train", "--algo", "iql", "--help"])
    assert train == [["--algo", "iql", "--help", "--num-threads", "1"]]
