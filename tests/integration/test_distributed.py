"""Distributed pre-training on CPU: 2 gloo ranks forked by the test with torchrun's environment variables.

Identical parameters and targets on both ranks, 2 ranks x b = 1 process x 2b on the same samples, resume
across world sizes, a dead or hung rank failing the run, bad input, and the sharded goal distribution.
"""

from __future__ import annotations

import contextlib
import io
import multiprocessing as mp
import os
import socket
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.preprocessing import preprocess_obs

from sb3_icvf import distributed
from sb3_icvf.checkpoint import atomic_save, load_checkpoint
from sb3_icvf.data import GoalSampler, PassiveDataset
from sb3_icvf.data.sharding import ShardedGoalSampler, ShardPlan
from sb3_icvf.icvf import ICVF

SMALL = {"hidden_dims": (16, 8), "batch_size": 16}
_CTX = mp.get_context("fork")  # no re-import in the children: a 2-rank run starts in well under a second


def _dataset(dim: int = 3, uneven: bool = False) -> PassiveDataset:
    """240 rows of a random walk; episodes of 40 rows, or of uneven lengths."""
    rng = np.random.default_rng(0)
    obs = np.cumsum(rng.standard_normal((240, dim)).astype(np.float32) * 0.1, axis=0)
    ends = np.zeros(240, dtype=bool)
    if uneven:
        ends[[9, 29, 59, 69, 139, 149, 199, 239]] = True
    else:
        ends[39::40] = True
    return PassiveDataset.from_arrays(obs, ends)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _worker(fn: Callable[..., Any], rank: int, world: int, port: int, timeout: float, queue: Any, args: tuple) -> None:
    """One rank: torchrun's environment, the process group, ``fn(rank, *args)``; reports to ``queue``."""
    os.environ.update(
        MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank), WORLD_SIZE=str(world),
        LOCAL_RANK=str(rank), LOCAL_WORLD_SIZE=str(world),
    )
    th.set_num_threads(1)
    try:
        distributed.init_from_env(timeout=timeout)
        queue.put((rank, "ok", fn(rank, *args)))
    except BaseException as exc:  # reported to the test, which asserts on it
        queue.put((rank, "error", f"{type(exc).__name__}: {exc}"))
    finally:
        with contextlib.suppress(Exception):
            distributed.shutdown()
        os._exit(0)  # skip the forked copy of pytest's exit handlers


def run_ranks(
    fn: Callable[..., Any], *args: Any, world: int = 2, timeout: float = 20.0, wait: float = 60.0, need: tuple[int, ...] | None = None
) -> dict[int, tuple[str, Any]]:
    """Run ``fn(rank, *args)`` on ``world`` forked gloo ranks; returns ``{rank: (status, result)}``.

    Stops once the ranks in ``need`` (default all) have reported, or every process has exited, or
    after ``wait`` seconds; leftover processes are killed.
    """
    queue = _CTX.SimpleQueue()
    port = _free_port()
    procs = [_CTX.Process(target=_worker, args=(fn, r, world, port, timeout, queue, args)) for r in range(world)]
    for p in procs:
        p.start()
    need = tuple(range(world)) if need is None else need
    results: dict[int, tuple[str, Any]] = {}
    deadline = time.monotonic() + wait
    try:
        while time.monotonic() < deadline and not all(r in results for r in need):
            if not queue.empty():
                rank, status, value = queue.get()
                results[rank] = (status, value)
            elif not any(p.is_alive() for p in procs) and queue.empty():
                break
            else:
                time.sleep(0.02)
    finally:
        for p in procs:
            if p.is_alive():
                p.kill()
            p.join()
    return results


def _ok(results: dict[int, tuple[str, Any]], world: int = 2) -> list[Any]:
    """The results of every rank, failing the test with the ranks' errors otherwise."""
    assert sorted(results) == list(range(world)), results
    bad = {r: v for r, (s, v) in results.items() if s != "ok"}
    assert not bad, bad
    return [results[r][1] for r in range(world)]


# ------------------------------------------------------------------------------------- workers


def _train(rank: int, steps: int, kw: dict) -> dict[str, Any]:
    model = ICVF(_dataset(), {**SMALL, **kw})
    first = model._indices(0)[0].copy()
    model.fit(steps, log_interval=0)
    net = distributed.gather_flat(distributed.flat_parameters(model.network))
    target = distributed.gather_flat(distributed.flat_parameters(model.target_network))
    return {"net": [t.numpy() for t in net], "target": [t.numpy() for t in target], "first": first}


def _same_samples(world: int, rank: int, batch: int) -> Callable[[int], tuple[np.ndarray, np.ndarray, None]]:
    """Batch ``step`` of rank ``rank`` as the ``rank``-th slice of one global batch (same samples at any world size)."""
    sampler = GoalSampler(_dataset())

    def step_chunk(step: int) -> tuple[np.ndarray, np.ndarray, None]:
        gb = sampler.sample(world * batch, np.random.default_rng([123, step]))
        part = slice(rank * batch, (rank + 1) * batch)
        idx = np.stack([gb.obs_idx, gb.goal_idx, gb.intent_idx, gb.next_idx])[:, part]
        rew = np.stack([gb.rewards, gb.masks, gb.intent_rewards, gb.intent_masks])[:, part]
        return idx.reshape(-1), rew, None

    return step_chunk


def _train_same_samples(rank: int, world: int, batch: int, steps: int) -> dict[str, np.ndarray]:
    model = ICVF(_dataset(), SMALL, batch_size=batch)
    model._step_chunk = _same_samples(world, rank, batch)  # type: ignore[method-assign]
    model.fit(steps, log_interval=0)
    return {
        "net": distributed.flat_parameters(model.network).numpy(),
        "target": distributed.flat_parameters(model.target_network).numpy(),
    }


def _fit_checkpoint(rank: int, path: str, steps: int, batch: int) -> dict[str, Any]:
    model = ICVF(_dataset(), SMALL, batch_size=batch)
    model.fit(steps, log_interval=0, checkpoint_path=path, checkpoint_interval=2)
    return {"steps": model.num_timesteps, "net": distributed.flat_parameters(model.network).numpy()}


def _die_at(rank: int, step: int, how: str) -> str:
    def stop(locals_: dict, globals_: dict) -> bool:
        if rank == 1 and locals_["self"].num_timesteps == step:
            if how == "die":
                os._exit(3)
            time.sleep(30)
        return True

    ICVF(_dataset(), SMALL).fit(50, callback=stop, log_interval=0)
    return "finished"


def _bad_inputs(rank: int, tmp: str) -> dict[str, str]:
    out: dict[str, str] = {}
    good = f"{tmp}/data.npz"
    try:  # a dataset path that rank 1 cannot read
        distributed.on_every_rank(
            lambda: PassiveDataset.from_npz(good if rank == 0 else f"{tmp}/missing.npz"), "cannot read the dataset"
        )
    except ValueError as exc:
        out["unreadable"] = str(exc)
    for name, ckpt_path, data in (
        ("method", f"{tmp}/other_method.pt", _dataset()),
        ("space", f"{tmp}/icvf3.pt", _dataset(dim=4)),
    ):
        try:
            ICVF(data, SMALL).fit(4, checkpoint_path=ckpt_path, log_interval=0)
        except ValueError as exc:
            out[name] = str(exc)
    from sb3_icvf import cli

    err = io.StringIO()
    with contextlib.redirect_stderr(err):  # last: the CLI leaves the process group when it returns
        rc = cli.main(["pretrain", "--data", good, "--out", f"{tmp}/cli.pt", "--steps", "2", "--global-batch-size", "33"])
    out["cli"] = f"{rc} {err.getvalue()}"
    return out


def _sharded(rank: int, steps: int) -> dict[str, Any]:
    ds = _dataset(uneven=True)
    model = ICVF(ds, SMALL, shard=True)
    exchanged, worst = 0, 0.0
    for step in range(steps):
        obs, _ = model.sample_batch(step)
        idx, _, rows = model._step_chunk(step)
        expected = preprocess_obs(th.as_tensor(ds.get(idx)), model.observation_space)
        worst = max(worst, float((obs - expected).abs().max()))
        exchanged += len(model.sharded_sampler.exchange_plan(rows)[0])
    model.fit(steps, log_interval=0)
    net = distributed.gather_flat(distributed.flat_parameters(model.network))
    return {
        "worst": worst,
        "exchanged": exchanged,
        "weight": model.sharded_sampler.plan.loss_weight(rank),
        "same": bool(th.equal(net[0], net[1])),
        "shard": (model.sharded_sampler.lo, model.sharded_sampler.hi),
    }


# --------------------------------------------------------------------------------------- tests


def test_a_single_process_sets_up_nothing(monkeypatch) -> None:
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    info = distributed.init_from_env()
    assert info == distributed.DistInfo() and not info.enabled and info.is_main
    assert not th.distributed.is_initialized()
    model = ICVF(_dataset(), SMALL)
    assert model.dist == info and model.global_batch_size == SMALL["batch_size"]


def test_parameters_and_targets_identical_on_both_ranks_after_k_steps() -> None:
    rank0, rank1 = _ok(run_ranks(_train, 6, {}))
    init = distributed.flat_parameters(ICVF(_dataset(), SMALL).network).numpy()
    for out in (rank0, rank1):
        np.testing.assert_array_equal(out["net"][0], out["net"][1])
        np.testing.assert_array_equal(out["target"][0], out["target"][1])  # Polyak update identical on every rank
        assert not np.allclose(out["net"][0], init)
        assert not np.array_equal(out["target"][0], out["net"][0])
    assert not np.array_equal(rank0["first"], rank1["first"])  # each rank draws its own batches


def test_two_ranks_of_batch_b_match_one_process_of_batch_2b_on_the_same_samples() -> None:
    steps, b = 5, 8
    ranks = _ok(run_ranks(_train_same_samples, 2, b, steps))
    one = _train_same_samples(0, 1, 2 * b, steps)
    np.testing.assert_array_equal(ranks[0]["net"], ranks[1]["net"])
    np.testing.assert_allclose(ranks[0]["net"], one["net"], rtol=1e-4, atol=2e-6)
    np.testing.assert_allclose(ranks[0]["target"], one["target"], rtol=1e-4, atol=2e-6)


def test_a_checkpoint_resumes_across_world_sizes(tmp_path) -> None:
    path = str(tmp_path / "icvf.pt")
    first = _ok(run_ranks(_fit_checkpoint, path, 6, 16))  # world 2, global batch 32
    ckpt = load_checkpoint(path, "icvf")
    assert ckpt["num_timesteps"] == 6 and ckpt["distributed"] == {"world_size": 2, "global_batch_size": 32, "sharded": False}
    np.testing.assert_array_equal(distributed.flat_parameters(ICVF.load(path).network).numpy(), first[0]["net"])
    with pytest.raises(ValueError, match=r"global batch of 32 \(2 x 16\).*16 \(1 x 16\)"):
        ICVF(_dataset(), SMALL, batch_size=16).fit(8, checkpoint_path=path)
    single = ICVF(_dataset(), SMALL, batch_size=32).fit(10, checkpoint_path=path, log_interval=0)  # world 1
    assert single.num_timesteps == 10 and len(single.loss_history) == 10
    again = _ok(run_ranks(_fit_checkpoint, path, 12, 16))  # back to world 2
    assert [r["steps"] for r in again] == [12, 12]
    np.testing.assert_array_equal(again[0]["net"], again[1]["net"])
    assert load_checkpoint(path, "icvf")["num_timesteps"] == 12


@pytest.mark.parametrize("how", ["die", "hang"])
def test_a_rank_that_dies_or_hangs_fails_the_run_with_a_clear_message(how: str) -> None:
    t0 = time.monotonic()
    results = run_ranks(_die_at, 3, how, timeout=2.0, wait=30.0, need=(0,))
    assert time.monotonic() - t0 < 25
    status, message = results[0]
    assert status == "error", message
    assert "CollectiveError" in message and "collective operation failed at step 3" in message
    assert "another rank probably died or hung (collectives wait 2 s" in message and distributed.TIMEOUT_ENV in message


def test_bad_input_fails_on_every_rank_with_a_clear_error(tmp_path) -> None:
    _dataset().save_npz(tmp_path / "data.npz")
    trained = ICVF(_dataset(), SMALL).fit(2)
    state = trained._state()
    atomic_save({**state, "method": "other"}, tmp_path / "other_method.pt")
    atomic_save(state, tmp_path / "icvf3.pt")
    for out in _ok(run_ranks(_bad_inputs, str(tmp_path))):
        assert "rank 1: cannot read the dataset: FileNotFoundError" in out["unreadable"]
        assert "rank 0" not in out["unreadable"]
        assert "holds method 'other', expected 'icvf'" in out["method"]
        assert "observation space mismatch" in out["space"]
        assert out["cli"].startswith("2 ") and "world size of 2 does not divide the global batch of 33" in out["cli"]


def test_per_rank_batch() -> None:
    assert distributed.per_rank_batch(256, 4) == 64
    with pytest.raises(ValueError, match="world size of 3 does not divide the global batch of 256"):
        distributed.per_rank_batch(256, 3)
    with pytest.raises(ValueError, match="positive integer"):
        distributed.per_rank_batch(0, 2)


def test_sharded_ranks_read_other_shards_rows_by_all_to_all() -> None:
    ranks = _ok(run_ranks(_sharded, 4))
    assert ranks[0]["shard"][0] == 0 and ranks[0]["shard"][1] == ranks[1]["shard"][0] and ranks[1]["shard"][1] == 240
    for out in ranks:
        assert out["worst"] == 0.0  # the exchanged observations are the dataset's rows
        assert out["same"]
    assert sum(r["exchanged"] for r in ranks) > 0
    assert sum(r["weight"] for r in ranks) == pytest.approx(2.0) and ranks[0]["weight"] != 1.0


# -------------------------------------------------- the goal distribution across shards (no processes)


def _stats(ds: PassiveDataset, plan: ShardPlan, idx: np.ndarray, goal: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted probabilities: goal = s, same episode (not s), each owner shard of an other-episode goal."""
    same_ep = ds.episode_last[goal] == ds.episode_last[idx]
    other = ~same_ep
    parts = [goal == idx, same_ep & (goal != idx)]
    parts += [other & (plan.owner(goal) == s) & (plan.owner(idx) == s) for s in range(plan.world_size)]
    parts += [other & (plan.owner(goal) != plan.owner(idx))]
    return np.array([np.sum(w * p) / np.sum(w) for p in parts])


def test_sharded_goal_sampler_keeps_the_whole_datasets_probabilities() -> None:
    ds = _dataset(uneven=True)
    plan = ShardPlan.by_episode(ds, 2)
    n = 40_000
    ref = GoalSampler(ds).sample(2 * n, np.random.default_rng(0))
    idx, goal, intent, weights = [], [], [], []
    for rank in range(2):
        sampler = ShardedGoalSampler(ds, plan, rank)
        gb = sampler.sample(n, np.random.default_rng([1, rank]), np.random.default_rng(7)).batch
        idx.append(gb.obs_idx)
        goal.append(gb.goal_idx)
        intent.append(gb.intent_idx)
        weights.append(np.full(n, plan.loss_weight(rank)))
    idx, goal, intent, w = (np.concatenate(a) for a in (idx, goal, intent, weights))
    ones = np.ones(2 * n)
    # the batch index: uniform over all transitions once each rank's loss is weighted
    valid = ds.transition_indices
    hist = np.bincount(idx, weights=w, minlength=len(ds))[valid] / w.sum()
    assert np.abs(hist - 1 / len(valid)).sum() / 2 < 0.05  # total variation, ~0.03 from sampling noise alone
    for got, want in ((goal, ref.goal_idx), (intent, ref.intent_idx)):
        np.testing.assert_allclose(_stats(ds, plan, idx, got, w), _stats(ds, plan, ref.obs_idx, want, ones), atol=0.012)
    np.testing.assert_allclose(np.mean(goal == intent), np.mean(ref.goal_idx == ref.intent_idx), atol=0.012)
    # a shard-local "random goal" never pairs a state with the other shard's rows
    cross_ref = _stats(ds, plan, ref.obs_idx, ref.goal_idx, ones)[-1]
    local = [GoalSampler(ds.rows(int(plan.bounds[r]), int(plan.bounds[r + 1]))) for r in range(2)]
    local_gb = [s.sample(n, np.random.default_rng(r)) for r, s in enumerate(local)]
    cross_local = [np.mean(plan.owner(gb.goal_idx + plan.bounds[r]) != r) for r, gb in enumerate(local_gb)]
    assert cross_ref > 0.1 and max(cross_local) == 0.0


def test_shard_plan_cuts_whole_episodes_and_names_impossible_splits() -> None:
    ds = _dataset(uneven=True)
    plan = ShardPlan.by_episode(ds, 3)
    assert plan.bounds[0] == 0 and plan.bounds[-1] == len(ds)
    assert all(ds.episode_ends[b - 1] for b in plan.bounds[1:])
    assert plan.transitions.sum() == len(ds.transition_indices)
    with pytest.raises(ValueError, match="cannot shard 8 episodes across 9 ranks"):
        ShardPlan.by_episode(ds, 9)
    with pytest.raises(ValueError, match="does not begin an episode"):
        ds.rows(5, 20)


def _train_method(rank: int, method: str, steps: int) -> dict[str, Any]:
    from sb3_icvf.methods import make_pretrainer

    model = make_pretrainer(method, _dataset(), {"hidden_dims": (16, 8), "batch_size": 16}, seed=0, device="cpu")
    first = model._indices(0)[0].copy() if hasattr(model, "_indices") else None
    model.fit(steps, log_interval=0)
    nets = [model.network] + ([model.target_network] if model.target_network is not None else [])
    flats = [distributed.gather_flat(distributed.flat_parameters(n)) for n in nets]
    return {"flats": [[t.numpy() for t in f] for f in flats], "first": first}


@pytest.mark.parametrize("method", ["vip", "cpc", "curl", "apv"])
def test_every_method_sharing_the_trainer_runs_under_torchrun(method: str) -> None:
    """The comparison methods share the ICVF's trainer, so they run distributed too: rank 0's start,
    gradients averaged over ranks, parameters (and targets) identical on both ranks after k steps."""
    from sb3_icvf.methods import make_pretrainer

    rank0, rank1 = _ok(run_ranks(_train_method, method, 4))
    init = distributed.flat_parameters(
        make_pretrainer(method, _dataset(), {"hidden_dims": (16, 8), "batch_size": 16}, seed=0, device="cpu").network
    ).numpy()
    for out in (rank0, rank1):
        for per_rank in out["flats"]:
            np.testing.assert_array_equal(per_rank[0], per_rank[1])
        assert not np.allclose(out["flats"][0][0], init)
    if rank0["first"] is not None:
        assert not np.array_equal(rank0["first"], rank1["first"])  # each rank draws its own batches
