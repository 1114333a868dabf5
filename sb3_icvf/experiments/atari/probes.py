"""The Atari experiment's probes: the action probe (a linear head on frozen features predicting the
controller's action at epsilon 0: ICVF features, the random initialisation, the none arm's trained encoder)
and V(s, z, z) along a probe episode."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.experiments.atari.arms import ARMS
from sb3_icvf.experiments.atari.config import AtariConfig
from sb3_icvf.experiments.atari.stages import make_eval_env, pretrain_path, probe_path
from sb3_icvf.experiments.framework.report import feature_scale, plot_vzz_panels
from sb3_icvf.probes import feature_spread


def probe_split(data: OfflineDataset, test_fraction: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Observations, the controller's actions and a held-out mask (the last ``test_fraction`` of the
    transitions, in recording order: later episodes than the training part)."""
    batch = data.get(np.arange(len(data)))
    test = np.zeros(len(data), dtype=bool)
    test[int(round((1.0 - test_fraction) * len(data))):] = True
    return batch["observations"], batch["actions"].astype(np.int64), test


def linear_probe_accuracy(features: np.ndarray, actions: np.ndarray, test: np.ndarray, n_actions: int,
                          ridge: float = 1.0) -> float:
    """Held-out accuracy of a linear head (ridge regression onto one-hot actions, standardised features)."""
    x = np.asarray(features, dtype=np.float64)
    mu, sd = feature_scale(x[~test])
    design = np.c_[(x - mu) / sd, np.ones(len(x))]
    onehot = np.eye(n_actions)[actions]
    a = design[~test]
    coef = np.linalg.solve(a.T @ a + ridge * np.eye(a.shape[1]), a.T @ onehot[~test])
    return float(np.mean((design[test] @ coef).argmax(1) == actions[test]))


def _learner_features(model_path: str, obs: np.ndarray, env: Any) -> np.ndarray:
    """phi(s) of a trained CQL QR-DQN's own features extractor (the none arm's encoder after training)."""
    import torch as th

    from sb3_icvf.algos import CQLQRDQN

    model = CQLQRDQN.load(model_path, env=env, device="cpu")
    net = model.policy.quantile_net
    out = []
    with th.no_grad():
        for chunk in np.array_split(obs, max(1, len(obs) // 256)):
            out.append(net.extract_features(th.as_tensor(chunk), net.features_extractor).numpy())
    return np.concatenate(out)


def action_probes(cfg: AtariConfig, results: list[dict[str, Any]]) -> dict[str, Any]:
    """The action probe per game: ICVF features, the random initialisation, and the none arm's trained encoder."""
    from sb3_icvf.methods import load_pretrainer

    probes: dict[str, Any] = {}
    per_arm: dict[str, list[float]] = {}
    for game in cfg.games:
        data = OfflineDataset.from_npz(probe_path(cfg, game))
        obs, actions, test = probe_split(data, float(cfg.probe.test_fraction))
        n_actions = int(data.action_space.n)
        feats: dict[str, np.ndarray] = {}
        seed = cfg.seeds[0]
        feats["random"] = load_pretrainer(pretrain_path(cfg, game, "icvf", seed, 0), device="cpu").representation(obs)
        for arm in cfg.arms:
            method = ARMS[arm].method
            if method is not None and method not in feats:
                feats[method] = load_pretrainer(pretrain_path(cfg, game, method, seed), device="cpu").representation(obs)
        none = [r for r in results if r["game"] == game and r["arm"] == "none" and r["seed"] == seed]
        if none:
            env = make_eval_env(cfg, game)
            feats["none"] = _learner_features(none[0]["model"], obs, env)
            env.close()
        majority = float(np.mean(actions[test] == np.bincount(actions[~test], minlength=n_actions).argmax()))
        probes[f"{game.lower()}/majority_class_accuracy"] = majority
        for name, x in feats.items():
            acc = linear_probe_accuracy(x, actions, test, n_actions, float(cfg.probe.ridge))
            probes[f"{game.lower()}/{name}_action_probe_accuracy"] = acc
            probes[f"{game.lower()}/{name}_feature_spread"] = feature_spread(x)
            per_arm.setdefault(name, []).append(acc)
        probes[f"{game.lower()}/probe_frames"] = {"train": int((~test).sum()), "test": int(test.sum())}
    for name, accs in per_arm.items():  # the mean over games: the keys the issue names
        probes[f"{name}_action_probe_accuracy"] = float(np.mean(accs))
    return probes


def plot_vzz(cfg: AtariConfig, path: Path) -> None:
    """V(s_t, z, z) along the first probe episode for three intentions z, one panel per game."""
    from sb3_icvf.icvf import ICVF

    panels = []
    for game in cfg.games:
        data = OfflineDataset.from_npz(probe_path(cfg, game))
        ends = np.flatnonzero(data.terminations | data.truncations)
        stop = int(ends[0]) + 1 if len(ends) else len(data)
        traj = data.get(np.arange(min(stop, 600)))["observations"]
        model = ICVF.load(pretrain_path(cfg, game, "icvf", cfg.seeds[0]), device="cpu")
        picks = sorted({len(traj) // 4, len(traj) // 2, 3 * len(traj) // 4})
        panels.append((f"{game}: V(s_t, z, z), ICVF", model, traj, picks))
    plot_vzz_panels(panels, path, xlabel="step t of a held-out episode (controller, epsilon 0)", width=5.2,
                    height=3.4, grid=True)


__all__ = [
    "action_probes", "linear_probe_accuracy", "plot_vzz", "probe_split"
]
