"""The maze experiment's probes. Of the frozen representations (the paper's appendix on AntMaze), for every
arm of a maze config:

- **value probe**: a ridge head on phi(s) fitted to the exact V*_g (the planner's geodesic distance, the
  ``r - 1`` reward, gamma 0.99) of ``goals`` random goal cells; held-out mean |V* - V| and the gradient
  alignment, the share of states where grad_xy V* . grad_xy V > 0, overall and within two cells of the goal;
- **state decoding**: a small MLP reads the state back from phi(s); relative error (RMSE / std) of x, y,
  the joint angles and the joint velocities (the point mass: x, y and velocities);
- **V(s, z, z) heatmaps** over the maze for several intentions (the arm's own value network).

Baselines beside the arms: ``raw_state`` (the observation itself) and ``random_init`` (an untrained ICVF
of the same shape). Pre-training is the experiment's own cached stage, so probes reuse its checkpoints.

Of a trained IQL unit: :func:`actor_probe` (why its actor does or does not move).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sb3_icvf.data.io import atomic_write, write_json
from sb3_icvf.data.offline import OfflineDataset
from sb3_icvf.experiments.framework.report import feature_scale, write_text
from sb3_icvf.experiments.framework.units import freeze_code
from sb3_icvf.experiments.maze.arms import ARMS, TASKS
from sb3_icvf.experiments.maze.config import MazeConfig, goal_cell, grid_of, start_cell
from sb3_icvf.experiments.maze.stages import collect_one, load_dataset, make_eval_env, pretrain_one

#: State slots read back by the decoder (D4RL's flat layouts: ant qpos 15 + qvel 14; point x, y, vx, vy).
DECODE_GROUPS: dict[str, dict[str, slice]] = {
    "ant": {"xy": slice(0, 2), "joint_angles": slice(7, 15), "joint_velocities": slice(21, 29)},
    "point": {"xy": slice(0, 2), "velocities": slice(2, 4)},
}
GAMMA = 0.99
NEAR_CELLS = 2.0  # "near the goal": geodesic distance within this many cells


def _feature_fn(kind: str, ckpt: str | None, space: Any, seed: int = 12345) -> tuple[Callable, Any]:
    """A differentiable torch map obs -> features, and the ICVF behind it (None for raw_state)."""
    import torch as th

    from sb3_icvf.methods import load_pretrainer

    if kind == "raw_state":
        return (lambda x: x), None
    model = load_pretrainer(ckpt, device="cpu")
    if kind == "random_init":
        model = type(model)(None, model.config, observation_space=space, seed=seed, device="cpu")
    net = model.network.eval()

    def fn(x: th.Tensor) -> th.Tensor:
        return net.representation(x, 0)

    return fn, model


def value_probe(
    feat: Callable, obs: np.ndarray, grid: Any, goals: np.ndarray, test: np.ndarray, *, speed: float,
    radius: float, lam: float = 1e-3,
) -> dict[str, float]:
    """Held-out |V* - V| and gradient alignment of ridge heads on ``feat(obs)``, averaged over goals."""
    import torch as th

    x = th.as_tensor(obs, dtype=th.float32).requires_grad_(True)
    f = feat(x)
    fd = f.detach().double().numpy()
    mu, sd = feature_scale(fd[~test])
    design = np.c_[(fd - mu) / sd, np.ones(len(fd))]
    a = design[~test]
    gram = a.T @ a + lam * len(a) * np.eye(a.shape[1])
    xy = obs[:, :2].astype(np.float64)
    eps = 0.05 * grid.cell_size
    err, align, near_err, near_align = [], [], [], []
    for g in goals:
        v_star = grid.optimal_value(xy, g, speed=speed, gamma=GAMMA, radius=radius)
        coef = np.linalg.solve(gram, a.T @ v_star[~test])
        pred = design @ coef
        # grad_xy of the fitted V through the features (autograd), and of V* by central differences
        w = th.as_tensor(coef[:-1] / sd, dtype=th.float32)
        (gv,) = th.autograd.grad((f * w).sum(), x, retain_graph=True)
        g_hat = gv[:, :2].double().numpy()
        g_star = np.stack([
            grid.optimal_value(xy + d, g, speed=speed, gamma=GAMMA, radius=radius)
            - grid.optimal_value(xy - d, g, speed=speed, gamma=GAMMA, radius=radius)
            for d in (np.array([eps, 0.0]), np.array([0.0, eps]))
        ], axis=1) / (2 * eps)
        dots = (g_hat * g_star).sum(1)
        moving = np.linalg.norm(g_star, axis=1) > 1e-6  # V* is flat at the goal itself
        near = grid.geodesic_distance(xy, g) <= NEAR_CELLS * grid.cell_size
        sel, sel_near = test & moving, test & moving & near
        err.append(np.abs(pred - v_star)[test].mean())
        align.append((dots[sel] > 0).mean())
        if (test & near).any():
            near_err.append(np.abs(pred - v_star)[test & near].mean())
        if sel_near.any():
            near_align.append((dots[sel_near] > 0).mean())
    return {
        "value_abs_error": float(np.mean(err)), "grad_alignment": float(np.mean(align)),
        "value_abs_error_near_goal": float(np.mean(near_err)) if near_err else float("nan"),
        "grad_alignment_near_goal": float(np.mean(near_align)) if near_align else float("nan"),
    }


def decode_probe(feats: np.ndarray, obs: np.ndarray, test: np.ndarray, body: str, *, steps: int, seed: int = 0) -> dict[str, float]:
    """Relative error (RMSE / std, held out) of each state group decoded from phi by a 1 x 256 MLP."""
    import torch as th
    from torch import nn

    th.manual_seed(seed)
    mu, sd = feature_scale(np.asarray(feats, dtype=np.float64)[~test])
    f = th.as_tensor((feats - mu) / sd, dtype=th.float32)
    y = th.as_tensor(obs, dtype=th.float32)
    ymu, ysd = y[~test].mean(0), y[~test].std(0) + 1e-6
    yn = (y - ymu) / ysd
    net = nn.Sequential(nn.Linear(f.shape[1], 256), nn.ReLU(), nn.Linear(256, y.shape[1]))
    opt = th.optim.Adam(net.parameters(), lr=1e-3)
    train = np.flatnonzero(~test)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        idx = th.as_tensor(rng.choice(train, size=min(256, len(train))))
        loss = ((net(f[idx]) - yn[idx]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with th.no_grad():
        pred = net(f[th.as_tensor(np.flatnonzero(test))])
    rmse = ((pred - yn[th.as_tensor(np.flatnonzero(test))]) ** 2).mean(0).sqrt().numpy()
    return {f"decode_{name}_rel_error": float(rmse[sl].mean()) for name, sl in DECODE_GROUPS[body].items()}


def plot_vzz_heatmaps(model: Any, obs: np.ndarray, grid: Any, path: Path, title: str, n_intents: int = 4,
                      seed: int = 0) -> None:
    """V(s, z, z) over the maze's free area (other state slots from one reference state) for a few z."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed)
    lo, hi = obs[:, :2].min(0), obs[:, :2].max(0)
    n = 48
    xs, ys = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.c_[gx.ravel(), gy.ravel()]
    free = grid.is_free(grid.xy_to_cell(pts)).astype(bool)
    states = np.repeat(obs[:1], len(pts), axis=0).astype(np.float32)
    states[:, :2] = pts
    intents = obs[rng.choice(len(obs), size=n_intents, replace=False)]
    fig, axes = plt.subplots(1, n_intents, figsize=(3.3 * n_intents, 3.2), squeeze=False)
    for ax, z in zip(axes[0], intents, strict=True):
        zz = np.repeat(z[None].astype(np.float32), len(pts), axis=0)
        v = model.value(states, zz, zz)
        img = np.where(free, v, np.nan).reshape(n, n)
        ax.imshow(img, origin="lower", extent=(lo[0], hi[0], lo[1], hi[1]), cmap="viridis")
        ax.plot(z[0], z[1], "r*", ms=12)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)


def run_maze_probes(
    cfg: MazeConfig, out: str | Path, *, goals: int = 10, states: int = 20_000, decode_steps: int = 3000,
    seed: int = 0, log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Probe every representation arm of ``cfg`` (the first seed's, ``pretrain.seed`` if set) on each dataset; write a table,
    heatmaps and ``probes.json``; returns the probe values."""
    import torch as th

    from envs.maze import GOAL_RADIUS

    th.set_num_threads(1)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cfg_dict = freeze_code(cfg).to_dict()  # a run's config.yaml carries its code hashes: its checkpoints
    reps = [a for a in cfg.arms if ARMS[a].representation is not None]
    if not reps:
        raise ValueError(f"the config's arms {cfg.arms} pre-train no representation to probe")
    results: dict[str, Any] = {}
    lines: list[str] = []
    for d_i, name in enumerate(cfg.datasets):
        task = TASKS[name]
        collect_one(cfg_dict, name)
        ckpts = {a: pretrain_one(cfg_dict, name, a, cfg.seeds[0]) for a in reps}
        data = load_dataset(cfg, name)
        grid = grid_of(task)
        rng = np.random.default_rng(seed)
        frames = data.passive()
        rows = rng.choice(len(frames), size=min(states, len(frames)), replace=False)
        obs = np.asarray(frames.get(np.sort(rows)), dtype=np.float32)
        test = rng.random(len(obs)) < 0.2
        free = grid.free_cell_list()
        goal_xy = np.stack([grid.cell_to_xy(free[i]) for i in rng.choice(len(free), size=goals, replace=len(free) < goals)])
        step = np.linalg.norm(np.diff(np.asarray(frames.get(np.arange(min(len(frames), 200_000))))[:, :2], axis=0), axis=1)
        speed = float(np.quantile(step[step < grid.cell_size], 0.95))  # the body's fast pace, world units per step
        log(f"[probes] {name}: {len(obs)} states, {goals} goals, speed {speed:.3f}/step")
        kinds = ["raw_state", "random_init", *reps]
        table = {}
        for kind in kinds:
            ref = ckpts.get("icvf", ckpts[reps[0]])  # random_init: an untrained network of the ICVF's shape
            fn, model = _feature_fn(kind, ref if kind == "random_init" else ckpts.get(kind), frames.observation_space)
            vals = value_probe(fn, obs, grid, goal_xy, test, speed=speed, radius=GOAL_RADIUS)
            with th.no_grad():
                feats = fn(th.as_tensor(obs)).numpy()
            vals.update(decode_probe(feats, obs, test, task.body, steps=decode_steps, seed=seed))
            table[kind] = vals
            for key, value in vals.items():
                results[f"{name}/{kind}_{key}"] = value
                if d_i == 0:
                    results[f"{kind}_{key}"] = value
            if model is not None and kind != "random_init" and hasattr(model, "value"):
                plot_vzz_heatmaps(model, obs, grid, out / f"vzz_{name}_{kind}.png", f"{name} {kind}: V(s, z, z)", seed=seed)
        cols = list(next(iter(table.values())))
        lines += [f"\n{name} (seed-{cfg.pretrain.run_seed(cfg.seeds[0], cfg.seeds)} representations, {goals} goals, {len(obs)} states, a fifth held out)\n",
                  "| features | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
        lines += [f"| {k} | " + " | ".join(f"{v[c]:.3f}" for c in cols) + " |" for k, v in table.items()]
    text = "\n".join(lines) + "\n"
    write_text(out / "probes.md", text)
    write_json(out / "probes.json", results)
    return {"probes": results, "table": text}


def actor_probe(model: Any, cfg: MazeConfig, name: str, data: OfflineDataset, *, batch: int = 8192,
                episodes: int = 4, steps: int = 300, seed: int = 0) -> dict[str, float]:
    """Why an IQL actor does or does not move: its advantage weights on ``data`` and its walk from the start.

    The weights exp(beta (Q - V)) (clipped) say which transitions the actor imitates: their mean, median, the
    share above 1 and at the clip, and the xy speed per step of the transitions they favour (top tenth)
    against all. The walk: ``episodes`` evaluation episodes of ``steps`` mean actions (and, for a Gaussian
    actor, as many of sampled ones: ``*_sampled``) from the start cell, with the xy distance travelled and
    the torso's up-axis z at the end (1 upright, < 0 flipped), which tells an ant standing still from one
    lying on its back.
    """
    import torch as th

    from envs.maze.ant_direction import torso_up_z

    if len(data) < 1:
        raise ValueError("actor_probe needs a non-empty dataset")
    rng = np.random.default_rng(seed)
    got = data.get(rng.integers(0, len(data), int(batch)))
    p = model.policy
    with th.no_grad():
        obs = th.as_tensor(got["observations"], device=model.device)
        act = th.as_tensor(got["actions"], device=model.device)
        adv = (p.q_values(p.q_features(obs), act, target=True).min(0).values - p.value(obs)).cpu().numpy()
        mean = p.actor_mean(obs).cpu().numpy()
    w = np.minimum(np.exp(model.temperature * adv), model.max_weight)
    speed = np.linalg.norm(got["next_observations"][:, :2] - got["observations"][:, :2], axis=1)
    top = w >= np.quantile(w, 0.9)
    out = {"advantage_mean": float(adv.mean()), "weight_mean": float(w.mean()), "weight_median": float(np.median(w)),
           "weight_share_above_1": float((w > 1).mean()), "weight_share_clipped": float((w >= model.max_weight).mean()),
           "speed_all": float(speed.mean()), "speed_top_weights": float(speed[top].mean()),
           "actor_abs_action": float(np.abs(mean).mean()), "data_abs_action": float(np.abs(got["actions"]).mean())}
    task = TASKS[name]
    env = make_eval_env(cfg, task)
    options = {"reset_cell": np.array(start_cell(cfg, task.maze)), "goal_cell": np.array(goal_cell(cfg, task.maze))}
    gaussian = getattr(model.policy, "actor_type", "deterministic") == "gaussian"  # else sampled = mean
    for deterministic, tag in ((True, ""), (False, "_sampled"))[: 2 if gaussian else 1]:
        travel, up = [], []
        for ep in range(int(episodes)):
            o, _ = env.reset(seed=cfg.downstream.eval_seed + ep, options=options)
            start = o[:2].copy()
            for _ in range(int(steps)):
                a, _ = model.predict(o, deterministic=deterministic)
                o, _, term, trunc, _ = env.step(a)
                if term or trunc:
                    break
            travel.append(float(np.linalg.norm(o[:2] - start)))
            if task.body == "ant":
                up.append(float(torso_up_z(o[3:7])))
        out[f"travel{tag}_mean"] = float(np.mean(travel))
        if up:
            out[f"torso_up_z{tag}_mean"] = float(np.mean(up))
    env.close()
    return out


__all__ = [
    "DECODE_GROUPS", "GAMMA", "NEAR_CELLS", "actor_probe", "decode_probe", "plot_vzz_heatmaps", "run_maze_probes",
    "value_probe"
]
