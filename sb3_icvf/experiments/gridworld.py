"""The gridworld proof: a learned ICVF against the exact one on a four-rooms grid.

Trains the multilinear ICVF (and the no-intent ablation, in a second process) on passive
one-hot data, then compares V(s, s_z, z) with the exact value by rank correlation and probes
phi(s) linearly for held-out goal-reaching values, against SVD-optimal and random features.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from envs.gridworld import FOUR_ROOMS, GridLayout, collect_passive, goal_values, hitting_icvf, one_hot
from sb3_icvf.data.io import write_json
from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.experiments.framework.config import Sections
from sb3_icvf.icvf import ICVF
from sb3_icvf.probes import linear_probe_rel_error, spearman, svd_features


@dataclass
class GridworldConfig(Sections):
    """Settings of the gridworld check (defaults: the full run; ``smoke()`` for tests)."""

    steps: int = 40_000  # gradient steps per trained variant
    n_transitions: int = 200_000  # passive transitions
    noise: float = 0.3  # behaviour policy's random-action probability
    gamma: float = 0.95
    hidden_dims: tuple[int, ...] = (64, 16)  # d = 16, well below the 104 states
    batch_size: int = 256
    learning_rate: float = 2e-3
    tau: float = 0.05
    expectile: float = 0.9
    final_activation: bool = False
    n_probe_goals: int = 20
    seed: int = 0
    workers: int = 2  # train the intent and no-intent variants side by side
    plot: bool = True
    #: a second behaviour that pursues no goal, where only the ICVF's intentions can show goal-reaching values
    random_walk: bool = True

    def __post_init__(self) -> None:
        self.hidden_dims = tuple(int(h) for h in self.hidden_dims)  # (a YAML list)

    @classmethod
    def smoke(cls) -> GridworldConfig:
        return cls(steps=1500, n_transitions=20_000, workers=1, plot=True)

    def icvf_kwargs(self, variant: str) -> dict[str, Any]:
        return dict(
            variant=variant,
            hidden_dims=tuple(self.hidden_dims),
            batch_size=self.batch_size,
            learning_rate=self.learning_rate,
            tau=self.tau,
            gamma=self.gamma,
            expectile=self.expectile,
            final_activation=self.final_activation,
            seed=self.seed,
        )


def _all_pairs_values(model: ICVF, n: int) -> np.ndarray:
    """Learned ``V(s, s_z, z)`` for every (z, s): ``(n_z, n_s)``."""
    eye = np.eye(n, dtype=np.float32)
    z = np.repeat(np.arange(n), n)
    s = np.tile(np.arange(n), n)
    return model.value(eye[s], eye[z], eye[z]).reshape(n, n)


def _outcome_values(model: ICVF, n: int, s0: int, intents: np.ndarray) -> np.ndarray:
    """Learned ``V(s0, s+ = ., z)`` for a few intentions: ``(len(intents), n)``."""
    eye = np.eye(n, dtype=np.float32)
    k = len(intents)
    g = np.tile(np.arange(n), k)
    z = np.repeat(intents, n)
    s = np.full(k * n, s0)
    return model.value(eye[s], eye[g], eye[z]).reshape(k, n)


def train_variant(
    variant: str, cfg: GridworldConfig, states: np.ndarray, ends: np.ndarray, n: int, s0: int, intents: np.ndarray
) -> dict[str, Any]:
    """Train one variant and return its features and values (runs in a worker process)."""
    th.set_num_threads(1)  # tiny networks: one thread is fastest, and a second one only contends
    dataset = PassiveDataset.from_arrays(one_hot(states, n), ends)
    model = ICVF(dataset, **cfg.icvf_kwargs(variant))
    t0 = time.perf_counter()
    model.fit(cfg.steps, log_interval=0)
    seconds = time.perf_counter() - t0
    eye = np.eye(n, dtype=np.float32)
    return {
        "phi": model.representation(eye),
        "vzz": _all_pairs_values(model, n),
        "v_outcome": _outcome_values(model, n, s0, intents),
        "seconds": seconds,
        "final_loss": float(np.mean(model.loss_history[-100:])),
    }


def random_features(cfg: GridworldConfig, n: int) -> np.ndarray:
    """phi(s) of a randomly initialised network of the same architecture."""
    space_data = PassiveDataset.from_arrays(np.eye(n, dtype=np.float32), np.ones(n, dtype=bool))
    model = ICVF(None, observation_space=space_data.observation_space, **cfg.icvf_kwargs("multilinear"))
    return model.representation(np.eye(n, dtype=np.float32))


def plot_values(
    path: Path, layout: GridLayout, exact_vzz: np.ndarray, learned_vzz: np.ndarray, exact_out: np.ndarray,
    learned_out: np.ndarray, s0: int, intents: np.ndarray,
) -> None:
    """Four rows of grids: exact and learned V(s, z, z), exact and learned V(s0, s+ = ., z)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def grid(values: np.ndarray) -> np.ndarray:
        img = np.full((layout.height, layout.width), np.nan)
        img[layout.cells[:, 0], layout.cells[:, 1]] = values
        return img

    rows = [
        ("exact V(s, z, z)", exact_vzz[intents]),
        ("learned V(s, z, z)", learned_vzz[intents]),
        ("exact V(s0, s+, z)", exact_out),
        ("learned V(s0, s+, z)", learned_out),
    ]
    fig, axes = plt.subplots(4, len(intents), figsize=(3 * len(intents), 12))
    for r, (title, vals) in enumerate(rows):
        for c, z in enumerate(intents):
            ax = axes[r, c]
            ax.imshow(grid(vals[c]), cmap="viridis")
            zr, zc = layout.cells[z]
            ax.plot(zc, zr, "r*", markersize=12)
            if r >= 2:
                sr, sc = layout.cells[s0]
                ax.plot(sc, sr, "wo", markersize=8)
            ax.set_title(f"{title}\nz = cell {tuple(int(v) for v in layout.cells[z])}", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle("ICVF on four rooms: exact (hitting form) vs learned; red star = intention, white dot = s0")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def run_gridworld(cfg: GridworldConfig, out_dir: str | Path | None = None) -> dict[str, Any]:
    """Run the whole check and return the metrics dict (also written to ``out_dir``)."""
    t_start = time.perf_counter()
    layout = GridLayout(FOUR_ROOMS)
    n = layout.n_states
    states, ends = collect_passive(layout, cfg.n_transitions, noise=cfg.noise, seed=cfg.seed)
    exact = hitting_icvf(layout, cfg.gamma, method="successor")  # (z, s, s+)
    exact_vzz = np.einsum("zsz->zs", exact)  # V(s, s_z, z) = V*_z(s)
    rng = np.random.default_rng(cfg.seed + 1)
    probe_goals = rng.choice(n, size=cfg.n_probe_goals, replace=False)
    intents = rng.choice(n, size=4, replace=False)
    s0 = int(rng.integers(n))
    targets = goal_values(layout, cfg.gamma, probe_goals).T  # (n_states, n_goals)
    d = cfg.hidden_dims[-1]

    args = (cfg, states, ends, n, s0, intents)
    jobs = [("multilinear", args), ("no_intent", args)]
    if cfg.random_walk:  # the same number of transitions from a walker that pursues no goal
        rw_states, rw_ends = collect_passive(layout, cfg.n_transitions, seed=cfg.seed, behaviour="random_walk")
        rw_args = (cfg, rw_states, rw_ends, n, s0, intents)
        jobs += [("multilinear", rw_args), ("no_intent", rw_args)]
    if cfg.workers > 1:
        with ProcessPoolExecutor(max_workers=cfg.workers) as pool:
            futures = [pool.submit(train_variant, v, *a) for v, a in jobs]
            trained = [f.result() for f in futures]
    else:
        trained = [train_variant(v, *a) for v, a in jobs]
    main, no_intent = trained[0], trained[1]

    results = {
        "spearman_vzz": spearman(main["vzz"], exact_vzz),
        "probe_rel_error": linear_probe_rel_error(main["phi"], targets),
        "probe_rel_error_svd": linear_probe_rel_error(svd_features(goal_values(layout, cfg.gamma), d), targets),
        "probe_rel_error_random": linear_probe_rel_error(random_features(cfg, n), targets),
        "probe_rel_error_no_intent": linear_probe_rel_error(no_intent["phi"], targets),
        "spearman_vzz_no_intent": spearman(no_intent["vzz"], exact_vzz),
        **({
            "probe_rel_error_random_walk": linear_probe_rel_error(trained[2]["phi"], targets),
            "probe_rel_error_no_intent_random_walk": linear_probe_rel_error(trained[3]["phi"], targets),
            "spearman_vzz_random_walk": spearman(trained[2]["vzz"], exact_vzz),
            "spearman_vzz_no_intent_random_walk": spearman(trained[3]["vzz"], exact_vzz),
        } if cfg.random_walk else {}),
        "final_loss": main["final_loss"],
        "train_seconds": main["seconds"],
        "steps_per_s": cfg.steps / main["seconds"],
        "n_states": n,
        "d": d,
        "steps": cfg.steps,
        "seconds": 0.0,
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        if cfg.plot:
            exact_out = exact[intents, s0, :]
            plot_values(out / "gridworld_icvf.png", layout, exact_vzz, main["vzz"], exact_out, main["v_outcome"], s0,
                        intents)
        write_json(out / "config.json", dataclasses.asdict(cfg))
    results["seconds"] = time.perf_counter() - t_start
    if out_dir is not None:
        write_json(Path(out_dir) / "metrics.json", results)
    return results


def run_gridworld_experiment(cfg: GridworldConfig, out: str | Path, log: Callable[[str], None] = print, *,
                             report_only: bool = False) -> dict[str, Any]:
    """:func:`run_gridworld` as an experiment: its metrics also as ``out/summary.json``; returns
    ``{"summary": metrics, "table": the headline numbers}``."""
    if report_only:
        raise ValueError("the gridworld check has no report-only mode")
    results = run_gridworld(cfg, out)
    write_json(Path(out) / "summary.json", results)
    head = ("spearman_vzz", "probe_rel_error", "probe_rel_error_svd", "probe_rel_error_random",
            "probe_rel_error_no_intent")
    table = "| metric | value |\n|---|---|\n" + "".join(f"| {k} | {results[k]:.3f} |\n" for k in head)
    log(f"[gridworld] {results['seconds']:.0f} s")
    return {"summary": results, "table": table}


__all__ = ["GridworldConfig", "plot_values", "random_features", "run_gridworld", "run_gridworld_experiment",
           "train_variant"]
