"""The embodiment swap's probes of the representations and the trained units: ridge probes of the Gripper
data's returns and state slots, the value-head probe (can V's head read the value from a frozen phi?), the
trained-unit probe (V against returns, advantage weights) and V(s, z, z) along an expert episode."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.experiments.embodiment_swap.arms import ARMS, TARGET, unit_algo
from sb3_icvf.experiments.embodiment_swap.config import SwapConfig
from sb3_icvf.experiments.embodiment_swap.stages import labelled_data, load_embodiment, make_env, unit_partial
from sb3_icvf.experiments.framework.report import plot_vzz_panels, ridge_r2
from sb3_icvf.experiments.framework.units import final_model_path


def discounted_returns(data: OfflineDataset, gamma: float) -> np.ndarray:
    """Monte-Carlo discounted return from each transition to its episode's end."""
    rewards, ends = data.rewards, data.terminations | data.truncations
    out = np.zeros(len(rewards))
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + gamma * acc * (0.0 if ends[t] else 1.0)
        out[t] = acc
    return out


def probe_rows(cfg: SwapConfig) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
    """The probes' Gripper rows: about ``probe_episodes`` whole episodes, evenly spaced, every fifth held out.
    Returns the data set, the kept rows, their held-out mask and their observations."""
    _, mixed = load_embodiment(Path(cfg.cache_dir), cfg.data, TARGET)
    ep = np.cumsum(np.r_[0, (mixed.terminations | mixed.truncations)[:-1]])
    every = max(1, (int(ep[-1]) + 1) // max(1, cfg.probe_episodes))  # about probe_episodes episodes, evenly
    keep = np.flatnonzero(ep % every == 0)
    test = (ep[keep] // every) % 5 == 0  # every fifth kept episode is held out
    return mixed, keep, test, mixed.get(keep)["observations"]


def random_init_features(ckpts: dict[str, str], space: Any, raw: np.ndarray) -> np.ndarray:
    """phi(s) of an untrained network shaped like the first checkpoint's (icvf_cross's when there is one)."""
    from sb3_icvf.baselines import load_pretrainer

    ref = load_pretrainer(ckpts.get("icvf_cross", next(iter(ckpts.values()))), device="cpu")
    rand = type(ref)(None, ref.config, observation_space=space, seed=12345, device="cpu")
    return rand.representation(raw)


def state_targets(states: np.ndarray) -> dict[str, np.ndarray]:
    """The shared layout's slots (see SweepToTopEnv) a policy must read, as probe targets."""
    obs = np.asarray(states, dtype=np.float64)
    return {"debris_to_goal": obs[:, 13:16].sum(1), "robot_xy": obs[:, 0:2], "heading": obs[:, 8:10],
            "debris_xy": obs[:, 2:8]}


def state_twin(cfg: SwapConfig, mixed: OfflineDataset) -> OfflineDataset:
    """The Gripper's State data collected with the seeds and policies of ``cfg``'s frames (collected into the
    cache when absent): the same episodes row for row, so Pixels probes can target the true state. The
    actions are compared to ``mixed``'s; a mismatch is an error naming it."""
    import dataclasses

    from sb3_icvf.experiments.embodiment_swap.stages import collect_one, collect_specs

    if cfg.data.state_layout != "shared":
        raise ValueError(f"state probes read the shared state layout, got data.state_layout {cfg.data.state_layout!r}")
    data = dataclasses.replace(cfg.data, obs="State", view="Allo")  # (the state has no camera)
    for spec in collect_specs(data, TARGET):
        collect_one(Path(cfg.cache_dir), spec)
    _, twin = load_embodiment(Path(cfg.cache_dir), data, TARGET)
    if len(twin) != len(mixed) or not np.array_equal(np.asarray(twin.actions), np.asarray(mixed.actions)):
        raise ValueError("the State twin of the Gripper data has other episodes than its frames (lengths "
                         f"{len(twin)} and {len(mixed)}, or other actions): the collection is not reproducible")
    return twin


def run_probes(cfg: SwapConfig, ckpts: dict[str, str], *, pixel_state_targets: bool = False) -> dict[str, float]:
    """Held-out R^2 of ridge probes of the Gripper data's returns and (State; Pixels with
    ``pixel_state_targets``, from the State twin of its frames) the state a policy must read, from phi(s)."""

    from sb3_icvf.baselines import load_pretrainer

    mixed, keep, test, raw = probe_rows(cfg)
    targets = {"return": discounted_returns(mixed, 0.99)[keep]}
    if cfg.data.obs == "State":  # (frames are never copied to float: only State rows are)
        targets.update(state_targets(raw))
    elif pixel_state_targets:
        targets.update(state_targets(state_twin(cfg, mixed).get(keep)["observations"]))
    feats: dict[str, np.ndarray] = {}
    if cfg.data.obs == "State":
        feats["raw_state"] = raw.astype(np.float64)
    if ckpts:
        feats["random_init"] = random_init_features(ckpts, mixed.observation_space, raw)
    for arm, path in ckpts.items():
        feats[arm] = load_pretrainer(path, device="cpu").representation(raw)
    out: dict[str, float] = {}
    for fname, x in feats.items():  # R^2 per target column, averaged over columns
        for tname, r2 in ridge_r2(x, targets, test, lam=1.0).items():
            out[f"{fname}_{tname}_r2"] = r2
    return out


def value_head_layers(cfg: SwapConfig) -> tuple[int, ...]:
    """The hidden layers of V's head (``downstream.net_arch``'s ``vf``), which the value-head probe copies; a
    ValueError when the config has none (a CQLSAC net_arch of ``pi`` and ``qf`` only)."""
    arch = cfg.downstream.net_arch
    if isinstance(arch, dict) and "vf" not in arch:
        raise ValueError(f"the value-head probe copies V's head, but downstream.net_arch has no vf entry ({arch}); "
                         "set downstream.net_arch.vf (e.g. [256, 256])")
    return tuple(int(h) for h in (arch["vf"] if isinstance(arch, dict) else arch))


def value_head_probe(cfg: SwapConfig, ckpts: dict[str, str], *, steps: int | None = None,
                     end_to_end: bool = False) -> dict[str, float]:
    """Can V's head read the value from a frozen phi in IQL's budget? An MLP shaped like V's head (its
    ``net_arch`` ``vf``), trained with IQL's learning rate for IQL's step count on the Gripper data's discounted
    returns, from each representation at its own scale and standardised; with phi's scale (mean |phi|) and
    per-feature spread (mean std over states). A ridge probe standardises, so it cannot see a phi whose
    small scale slows the head that IQL trains on it. ``end_to_end`` (Pixels) adds ``cnn_end_to_end``: a Nature
    CNN trained with the head, as the from-scratch arm's V is, and ``{arm}_finetuned``: each phi trained with it."""
    from sb3_icvf.baselines import load_pretrainer
    from sb3_icvf.probes import mlp_probe_r2

    if end_to_end and cfg.data.obs != "Pixels":
        raise ValueError(f"end_to_end trains a CNN on frames: it needs data.obs Pixels, got {cfg.data.obs!r}")
    mixed, keep, test, raw = probe_rows(cfg)
    returns = discounted_returns(mixed, 0.99)[keep]
    feats: dict[str, np.ndarray] = {}
    if cfg.data.obs == "State":
        feats["raw_state"] = raw.astype(np.float32)
    if ckpts:
        feats["random_init"] = random_init_features(ckpts, mixed.observation_space, raw)
    for arm, path in ckpts.items():
        feats[arm] = load_pretrainer(path, device="cpu").representation(raw)
    hidden = value_head_layers(cfg)
    lr = float(cfg.downstream.iql.get("learning_rate", 3e-4))
    n = int(steps if steps is not None else cfg.downstream.steps)
    out: dict[str, float] = {}
    for name, x in feats.items():
        x = np.asarray(x, dtype=np.float32)
        out[f"{name}_abs_mean"] = float(np.abs(x).mean())
        out[f"{name}_feature_std"] = float(x.std(0).mean())
        for std in (False, True):
            key = f"{name}_mlp_return_r2" + ("_standardised" if std else "")
            out[key] = mlp_probe_r2(x, returns, test, hidden=hidden, steps=n, lr=lr, standardize=std)
    if end_to_end:
        import torch as th
        from stable_baselines3.common.torch_layers import NatureCNN

        th.manual_seed(0)
        cnn = NatureCNN(mixed.observation_space, features_dim=512)
        out["cnn_end_to_end_mlp_return_r2"] = mlp_probe_r2(raw, returns, test, hidden=hidden, steps=n, lr=lr,
                                                           encoder=cnn)
        from sb3_icvf.extractor import PretrainedFeaturesExtractor

        for arm, path in ckpts.items():  # the same, from the pre-trained CNN and phi: finetuned with the head
            ext = PretrainedFeaturesExtractor(mixed.observation_space, path, freeze=False)
            out[f"{arm}_finetuned_mlp_return_r2"] = mlp_probe_r2(raw, returns, test, hidden=hidden, steps=n, lr=lr,
                                                                 encoder=ext)
    out["steps"], out["rows"] = float(n), float(len(keep))
    return out


def _finished_unit(cfg: SwapConfig, arm: str, seed: int, latest: bool = False) -> Any:
    """A finished IQL, CQLSAC or behaviour-cloning (IQL) unit's kept model (``*.final.zip`` in the cache), loaded for
    inspection; with ``latest``, an unfinished unit's model as saved at its last evaluation (running or stopped)."""
    from sb3_icvf.algos import CQLSAC, IQL

    if arm not in ARMS:
        raise ValueError(f"trained_unit_probe reads an IQL, CQLSAC or behaviour-cloning unit; {arm!r} is not an arm "
                         f"(arms: {sorted(ARMS)})")
    partial = unit_partial(cfg, arm, seed)
    final = final_model_path(partial)
    if not final.is_file() and latest and partial.is_file():
        final = partial
    if not final.is_file():
        where = f"{final} (nor a saved unfinished one at {partial})" if latest else str(final)
        raise FileNotFoundError(f"no finished model of {arm!r} seed {seed} for this config at {where}; "
                                "run the experiment first")
    env = make_env(cfg.data)
    model = (IQL if unit_algo(cfg.downstream, arm) == "iql" else CQLSAC).load(final, env=env, device="cpu")
    env.close()
    model.policy.set_training_mode(False)
    return model


def _batched(policy: Any, fn: Callable[..., Any], obs: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
    """``fn`` of a policy's heads over ``obs`` (and ``actions``) in chunks of 512, without gradients."""
    import torch as th

    out = []
    with th.no_grad():
        for i in range(0, len(obs), 512):
            args = [policy.obs_to_tensor(obs[i : i + 512])[0]]
            if actions is not None:
                args.append(th.as_tensor(actions[i : i + 512]))
            out.append(fn(*args).numpy())
    return np.concatenate(out)


def trained_unit_probe(cfg: SwapConfig, arm: str, seed: int, *, rows: int = 4096,
                       against: str | None = None, latest: bool = False) -> dict[str, float]:
    """What a finished unit learned, link by link. IQL: how its V(s) tracks the Gripper data's held-out
    discounted returns (``v_return_r2``: squared correlation, since V is an expectile of Q, not the mean return),
    and the advantage weights its actor trained with on ``rows`` of its own labelled data
    (`probes.advantage_weight_stats`). CQLSAC (`cqlsac_unit_links`): the encoder's fit, the critic's ranking of
    the expert's actions and the actor's use of them. Behaviour cloning (no V or Q): its actor alone. All: whether
    the actor reacts to the frames at all, and how it follows the data's and the expert's actions
    (:func:`actor_responsiveness`). With ``against`` (another arm), ``actor_gap``: the mean
    |action difference| of the two arms' actors (same seed) on the held-out frames, left out where that arm has
    no kept model. It reads the units' kept models: the experiment must have run them (with ``latest``, a unit
    still training is read at its last evaluation's save). ``steps``: the gradient steps the model had taken."""
    model = _finished_unit(cfg, arm, seed, latest=latest)
    mixed, keep, test, raw = probe_rows(cfg)
    returns = discounted_returns(mixed, model.gamma)[keep]
    data = labelled_data(cfg, arm, seed, mixed=mixed)
    idx = np.sort(np.random.default_rng(seed).choice(len(data), size=min(rows, len(data)), replace=False))
    expert = _expert_transitions(data, idx)  # does the learner prefer the expert's rows?
    if unit_algo(cfg.downstream, arm) == "cqlsac":
        probe_actions = mixed.actions[keep[test]]  # (not get(): that would read the frames again)
        stats = cqlsac_unit_links(model, raw, returns, test, probe_actions, data.get(idx), expert, seed=seed)
        actor_mean = _cqlsac_actor
    elif ARMS[arm].learner == "bc":  # behaviour cloning trains no V or Q: only its actor says anything
        stats, actor_mean = {}, _iql_actor
    else:
        stats = _iql_unit_links(model, raw[test], returns[test], data.get(idx), expert)
        actor_mean = _iql_actor
    held_expert = _expert_transitions(mixed, keep[test])  # the held-out rows the expert acted in
    stats.update(actor_responsiveness(model, raw[test], mixed.actions[keep[test]], mixed.action_space,
                                      cqlsac=unit_algo(cfg.downstream, arm) == "cqlsac", expert=held_expert))
    if against is not None and against != arm:
        try:
            other = _finished_unit(cfg, against, seed)
        except FileNotFoundError:  # the reference unit has no kept model: the rest still says something
            other = None
        if other is not None:
            other_mean = _cqlsac_actor if unit_algo(cfg.downstream, against) == "cqlsac" else _iql_actor
            gap = actor_mean(model, raw[test]) - other_mean(other, raw[test])
            stats["actor_gap"] = float(np.abs(gap).mean())
    stats["steps"] = float(model.num_timesteps)
    return stats


def _expert_transitions(data: Any, transitions: np.ndarray) -> np.ndarray | None:
    """Which of ``transitions`` the expert acted in (load_embodiment puts its data first: source 0); None when the
    data has one source."""
    frames = data.passive()
    if frames.sources is None or len(frames.source_names or ()) < 2:
        return None
    return frames.sources[data.transition_rows[transitions]] == 0


def actor_responsiveness(model: Any, obs: np.ndarray, data_actions: np.ndarray, action_space: Any,
                         cqlsac: bool = False, expert: np.ndarray | None = None) -> dict[str, float]:
    """Does the actor act on what it sees? On the held-out frames ``obs``: ``actor_action_std``, the std of its
    deterministic action over frames (mean over action dimensions, in [-1, 1] units), beside
    ``data_action_std``, the data's on the same rows; ``actor_data_corr_<d>``, the correlation of action dimension
    d with the data's (where both vary), and with ``expert`` (a mask of the rows the expert acted in, whose labels
    carry no action noise) ``actor_expert_corr_<d>`` on those rows alone (``expert_rows``: how many); and
    ``actor_features_varying``, the share of its
    encoder's features that vary over those frames (a ReLU encoder whose units all died reads every frame the
    same, and its actor plays one constant action, whatever it scores)."""
    policy = model.policy
    if cqlsac:
        actor = _cqlsac_actor(model, obs)
        features = _batched(policy, lambda o: policy.actor.extract_features(o, policy.actor.features_extractor), obs)
    else:
        actor = _iql_actor(model, obs)
        features = _batched(policy, lambda o: policy.extract_features(o, policy.pi_features_extractor), obs)
    act = np.asarray(data_actions, dtype=np.float64).reshape(len(obs), -1)
    low, high = np.asarray(action_space.low, np.float64), np.asarray(action_space.high, np.float64)
    act = 2.0 * (act - low) / (high - low) - 1.0
    features = np.asarray(features, dtype=np.float64).reshape(len(obs), -1)
    actor = np.asarray(actor, np.float64).reshape(len(obs), -1)
    out = {"actor_action_std": float(actor.std(0).mean()), "data_action_std": float(act.std(0).mean()),
           "actor_features_varying": float(np.mean(features.std(0) > 1e-6))}
    for d in range(act.shape[1]):  # how closely each action dimension follows the data's (where both vary)
        if act[:, d].std() > 1e-8 and actor[:, d].std() > 1e-8:
            out[f"actor_data_corr_{d}"] = float(np.corrcoef(actor[:, d], act[:, d])[0, 1])
    if expert is not None:
        expert = np.asarray(expert, dtype=bool).reshape(len(obs))
        out["expert_rows"] = float(expert.sum())
        for d in range(act.shape[1]):  # the clean labels: is it the noise that hides a dimension's signal?
            a, b = actor[expert, d], act[expert, d]
            if len(a) > 2 and a.std() > 1e-8 and b.std() > 1e-8:
                out[f"actor_expert_corr_{d}"] = float(np.corrcoef(a, b)[0, 1])
    return out


def _iql_actor(model: Any, obs: np.ndarray) -> np.ndarray:
    return _batched(model.policy, model.policy.actor_mean, obs)


def _cqlsac_actor(model: Any, obs: np.ndarray) -> np.ndarray:
    return _batched(model.policy, lambda o: model.policy.actor(o, deterministic=True), obs)


def _iql_unit_links(model: Any, held_out: np.ndarray, returns: np.ndarray, batch: dict[str, np.ndarray],
                    expert: np.ndarray | None) -> dict[str, float]:
    """IQL: V against the held-out returns, and the advantage weights on the labelled ``batch``."""
    from sb3_icvf.probes import advantage_weight_stats

    policy = model.policy
    v = _batched(policy, policy.value, held_out)
    obs, act = batch["observations"], batch["actions"].astype(np.float32)
    q = _batched(policy, lambda o, a: policy.q_values(policy.q_features(o), a, target=True).min(0).values, obs, act)
    adv = q - _batched(policy, policy.value, obs)
    # a V constant over the frames (a dead encoder) up to float rounding has no correlation: 0, not NaN
    r = float(np.corrcoef(v, returns)[0, 1]) if v.std() > 1e-6 * max(1.0, abs(float(v.mean()))) else 0.0
    stats = advantage_weight_stats(adv, model.temperature, model.max_weight, marked=expert)
    if expert is not None:
        stats["expert_share"] = stats.pop("marked_share")
        stats["expert_weight_share"] = stats.pop("marked_weight_share")
    return {"v_return_r2": r * r, "v_mean": float(v.mean()), "v_std": float(v.std()),
            "return_mean": float(returns.mean()), **stats}


def cqlsac_unit_links(model: Any, raw: np.ndarray, returns: np.ndarray, test: np.ndarray, probe_actions: np.ndarray,
                      batch: dict[str, np.ndarray], expert: np.ndarray | None, seed: int = 0) -> dict[str, float]:
    """Which link of a CQLSAC unit fails, measured on its own data:

    - the encoder's fit: ``encoder_return_r2``, a ridge probe of the critic's encoder features (the shared
      one, which the actor reads) from the probe rows ``raw`` onto their ``returns`` (held out: ``test``), and
      ``q_return_r2``, the squared correlation of min-Q of the held-out rows' data actions (``probe_actions``)
      with their returns;
    - the critic's ranking: on the labelled ``batch`` (its expert rows, marked by ``expert``, when there are
      any), ``data_over_random``, the share of frames whose data action the critic values above a uniform
      random action, and ``data_over_actor``, above the actor's own action;
    - the actor's use of it: ``actor_q_gain``, the mean Q(s, actor(s)) - Q(s, a_data) (positive: the actor found
      actions its critic prefers), and ``actor_gap_data``, the mean |actor(s) - a_data| against
      ``zero_gap_data``, the gap of acting 0 everywhere.
    """
    policy = model.policy
    critic = policy.critic

    def encode(o: Any) -> Any:
        return critic.extract_features(o, critic.features_extractor)

    def min_q(o: Any, a: Any) -> Any:
        return policy.q_heads(encode(o), a).min(0).values

    feats = np.asarray(_batched(policy, encode, raw), dtype=np.float64)
    enc_r2 = ridge_r2(feats, {"return": returns}, test, lam=1.0)["return"]
    q_held = _batched(policy, min_q, raw[test], probe_actions.astype(np.float32))
    r = float(np.corrcoef(q_held, returns[test])[0, 1]) if q_held.std() > 0 else 0.0
    obs, act = batch["observations"], batch["actions"].astype(np.float32)
    if expert is not None and expert.any():
        obs, act = obs[expert], act[expert]
    rand = np.random.default_rng(seed).uniform(-1.0, 1.0, size=act.shape).astype(np.float32)
    actor = _cqlsac_actor(model, obs).astype(np.float32)
    q_data, q_rand, q_actor = (_batched(policy, min_q, obs, a) for a in (act, rand, actor))
    return {"encoder_return_r2": float(enc_r2), "q_return_r2": r * r, "rows_ranked": float(len(obs)),
            "data_over_random": float(np.mean(q_data > q_rand)), "data_over_actor": float(np.mean(q_data > q_actor)),
            "actor_q_gain": float(np.mean(q_actor - q_data)), "actor_gap_data": float(np.abs(actor - act).mean()),
            "zero_gap_data": float(np.abs(act).mean())}


def plot_vzz(cfg: SwapConfig, ckpts: dict[str, str], path: Path) -> None:
    """V(s_t, z, z) along one expert Gripper episode for a few intentions z, one panel per ICVF arm."""
    from envs.sweep.experts import ReactiveExpert, SweepExpert
    from sb3_icvf.icvf import ICVF

    env = make_env(cfg.data)
    obs, _ = env.reset(seed=cfg.downstream.eval_seed - 1)
    expert = ReactiveExpert(env) if cfg.data.experts.get(TARGET) == "reactive" else SweepExpert(env)
    frames, scores, done = [obs], [0.0], False
    while not done:
        obs, _, term, trunc, info = env.step(expert(obs))
        frames.append(obs)
        scores.append(info["eval_score"])
        done = term or trunc
    env.close()
    traj = np.stack(frames)
    if traj.ndim == 4:  # HWC frames from the env; the networks read CHW
        traj = np.ascontiguousarray(traj.transpose(0, 3, 1, 2))
    picks = sorted({len(traj) // 3, 2 * len(traj) // 3, len(traj) - 1})

    def episode_score(ax: Any) -> None:
        ax.plot(scores, color="k")
        ax.set_title("episode eval_score")
        ax.set_xlabel("t")

    panels = [(f"{arm}: V(s_t, z, z)", ICVF.load(ckpt, device="cpu"), traj, picks) for arm, ckpt in ckpts.items()]
    plot_vzz_panels(panels, path, xlabel="t", width=4.2, height=3.2, extra=episode_score, legend=7)


__all__ = [
    "actor_responsiveness", "cqlsac_unit_links", "discounted_returns", "plot_vzz", "probe_rows", "random_init_features", "run_probes",
    "state_targets", "state_twin", "trained_unit_probe", "value_head_layers", "value_head_probe"
]
