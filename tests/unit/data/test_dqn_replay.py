"""DQN Replay loader: files written as Dopamine writes them (gzip + np.save), values and stacks round-trip."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces

from sb3_icvf.data.dqn_replay import list_replay_checkpoints, load_dqn_replay, replay_file
from sb3_icvf.errors import CorruptFileError

SHAPE = (6, 5)  # small frames keep the files tiny; the loader takes any (M, H, W) uint8


class DopamineBuffer:
    """The write side of Dopamine's OutOfGraphReplayBuffer: a circular store that adds ``stack - 1`` zero
    transitions before each episode, and its ``save`` (one gzipped ``np.save`` per array)."""

    def __init__(self, capacity: int, stack: int = 4) -> None:
        self.capacity, self.stack = capacity, stack
        self.store = {
            "observation": np.zeros((capacity, *SHAPE), np.uint8),
            "action": np.zeros(capacity, np.int32),
            "reward": np.zeros(capacity, np.float32),
            "terminal": np.zeros(capacity, np.uint8),
        }
        self.add_count = np.array(0)

    def _add(self, obs: np.ndarray, action: int, reward: float, terminal: int) -> None:
        cursor = int(self.add_count) % self.capacity
        for key, value in zip(self.store, (obs, action, reward, terminal), strict=True):
            self.store[key][cursor] = value
        self.add_count += 1

    def add(self, obs: np.ndarray, action: int, reward: float, terminal: int) -> None:
        if self.add_count == 0 or self.store["terminal"][int(self.add_count) % self.capacity - 1] == 1:
            for _ in range(self.stack - 1):
                self._add(np.zeros(SHAPE, np.uint8), 0, 0.0, 0)
        self._add(obs, action, reward, terminal)

    def invalid_range(self) -> np.ndarray:
        cursor = int(self.add_count) % self.capacity
        return np.array([(cursor - 1 + i) % self.capacity for i in range(self.stack + 1)])

    def save(self, directory: Path, checkpoint: int) -> None:
        arrays = {f"$store${'_'}{k}": v for k, v in self.store.items()}
        arrays |= {"add_count": self.add_count, "invalid_range": self.invalid_range()}
        for name, arr in arrays.items():
            with open(directory / f"{name}_ckpt.{checkpoint}.gz", "wb") as f, gzip.GzipFile(fileobj=f, mode="wb") as out:
                np.save(out, arr, allow_pickle=False)


def _play(buffer: DopamineBuffer, steps: int, seed: int, t0: int = 0) -> dict[int, dict]:
    """Add episodes of random length (the last step terminal); return every step by its id (= its reward)."""
    rng = np.random.default_rng(seed)
    steps_by_id: dict[int, dict] = {}
    t = t0
    while t < t0 + steps:
        length = int(rng.integers(1, 12))
        episode = [rng.integers(1, 256, size=SHAPE, dtype=np.uint8) for _ in range(length)]
        for j, frame in enumerate(episode):
            steps_by_id[t] = {"frames": episode[: j + 1], "action": t % 6, "terminal": j == length - 1,
                              "next": episode[j + 1] if j + 1 < length else None}
            buffer.add(frame, t % 6, float(t), int(j == length - 1))
            t += 1
    return steps_by_id


def _expected_stack(frames: list[np.ndarray], k: int = 4) -> np.ndarray:
    """The last k frames, the episode's first repeated before its start (Gymnasium's "reset" padding)."""
    padded = [frames[0]] * max(0, k - len(frames)) + frames[-k:]
    return np.stack(padded)


def _check(data, steps_by_id: dict[int, dict]) -> None:
    """Every transition matches the step it came from: stacked frames, next frames, action, flags."""
    batch = data.get(np.arange(len(data)))
    for i, t in enumerate(batch["rewards"].astype(int)):
        step = steps_by_id[t]
        np.testing.assert_array_equal(batch["observations"][i], _expected_stack(step["frames"]))
        assert batch["actions"][i] == step["action"] and batch["dones"][i] == float(step["terminal"])
        nxt = step["frames"] + [step["next"] if step["next"] is not None else step["frames"][-1]]
        np.testing.assert_array_equal(batch["next_observations"][i], _expected_stack(nxt))


def test_unwrapped_buffer_round_trips(tmp_path) -> None:
    buffer = DopamineBuffer(capacity=400)
    steps = _play(buffer, 200, seed=0)
    assert int(buffer.add_count) < 400
    buffer.save(tmp_path, 3)
    assert list_replay_checkpoints(tmp_path) == [3]
    data = load_dqn_replay(tmp_path, progress=False)
    assert data.observation_space == spaces.Box(0, 255, (4, *SHAPE), np.uint8)
    assert data.frame_stack == 4 and data.action_space == spaces.Discrete(6)
    # every step is a transition except the newest (no stored successor)
    assert sorted(data.rewards.astype(int)) == list(range(max(steps)))
    _check(data, steps)
    n_episodes = sum(s["terminal"] for s in steps.values())
    # one frame per step, plus a copy of each terminal step's frame as its episode's final row
    assert len(data.observations) == len(steps) + n_episodes
    np.testing.assert_array_equal(data.terminations, [steps[t]["terminal"] for t in data.rewards.astype(int)])


def test_buffers_without_padding(tmp_path) -> None:
    buffer = DopamineBuffer(capacity=90, stack=1)  # stack 1: no zero transitions before episodes
    steps = _play(buffer, 120, seed=8)
    buffer.save(tmp_path, 0)
    data = load_dqn_replay(tmp_path, 0, padding=0)
    _check(data, steps)
    assert len(data) >= 90 - 5


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_wrapped_buffers_keep_only_true_stacks(tmp_path, seed: int) -> None:
    buffer = DopamineBuffer(capacity=150)
    steps = _play(buffer, 400 + 7 * seed, seed=seed)
    buffer.save(tmp_path, 0)
    data = load_dqn_replay(tmp_path, 0)
    _check(data, steps)  # no stack reaches into overwritten or padding slots
    kept = np.sort(data.rewards.astype(int))
    slots = buffer.store["observation"].reshape(150, -1).any(axis=1)  # real (non-padding) slots
    oldest = int(buffer.store["reward"][slots].min())
    # every stored step but the newest is a transition, except the oldest slots: the first k - 1 rows and
    # Dopamine's invalid_range (cursor .. cursor + 3 after the cursor)
    np.testing.assert_array_equal(kept, np.arange(kept[0], max(steps)))
    assert oldest + 1 <= kept[0] <= oldest + 4


def test_several_checkpoints_and_subsampling(tmp_path) -> None:
    steps = {}
    for checkpoint, seed in ((0, 4), (1, 5)):
        buffer = DopamineBuffer(capacity=500)
        steps |= _play(buffer, 250, seed=seed, t0=1000 * checkpoint)
        assert int(buffer.add_count) < 500
        buffer.save(tmp_path, checkpoint)
    full = load_dqn_replay(tmp_path, [0, 1])
    # the newest step of each checkpoint is in Dopamine's invalid_range: no transition; each terminal ends an episode
    assert len(full) == len(steps) - 2 and full.num_episodes == sum(s["terminal"] for s in steps.values())
    _check(full, steps)

    sub = load_dqn_replay(tmp_path, n_transitions=40, seed=7, chunk_rows=64)
    assert len(sub) == 40 and sub.metadata["subsample"] == {"n_transitions": 40, "seed": 7, "of": len(full)}
    assert len(set(sub.rewards.astype(int))) == 40 and {0, 1} <= set(sub.rewards.astype(int) // 1000)
    _check(sub, steps)  # the sampled transitions keep their full stacks
    assert len(sub.observations) <= 40 * 5  # at most k - 1 history frames, itself and its next per transition
    assert sub.nbytes < full.nbytes
    again = load_dqn_replay(tmp_path, n_transitions=40, seed=7)
    np.testing.assert_array_equal(again.observations, sub.observations)


def test_errors_name_the_problem(tmp_path) -> None:
    buffer = DopamineBuffer(capacity=50)
    _play(buffer, 30, seed=6)
    buffer.save(tmp_path, 0)

    def rewrite(name: str, arr: np.ndarray) -> None:
        with gzip.open(replay_file(tmp_path, name, 0), "wb") as f:
            np.save(f, arr, allow_pickle=False)

    with pytest.raises(FileNotFoundError, match="no such replay directory"):
        load_dqn_replay(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no replay checkpoints"):
        load_dqn_replay(tmp_path / "empty")
    with pytest.raises(FileNotFoundError, match=r"lacks \[.*\$store\$_observation_ckpt\.5\.gz"):
        load_dqn_replay(tmp_path, 5)
    with pytest.raises(ValueError, match=r"n_transitions must lie in \[2, "):
        load_dqn_replay(tmp_path, n_transitions=10_000)

    obs = buffer.store["observation"]
    rewrite("$store$_observation", obs.reshape(50, -1))  # (M, H * W): not single frames
    with pytest.raises(ValueError, match=r"shape \(50, 30\); expected \(M, H, W\) uint8"):
        load_dqn_replay(tmp_path, 0)
    rewrite("$store$_observation", obs.astype(np.float32))
    with pytest.raises(ValueError, match="float32 array"):
        load_dqn_replay(tmp_path, 0)
    rewrite("$store$_observation", obs)
    rewrite("$store$_reward", buffer.store["reward"][:49])
    with pytest.raises(ValueError, match="holds 49 rewards but .* holds 50 observations"):
        load_dqn_replay(tmp_path, 0)
    rewrite("$store$_reward", buffer.store["reward"].reshape(10, 5))
    with pytest.raises(ValueError, match=r"shape \(10, 5\); expected a 1-D reward array"):
        load_dqn_replay(tmp_path, 0)
    rewrite("$store$_reward", buffer.store["reward"])
    rewrite("$store$_terminal", buffer.store["terminal"] * 2)
    with pytest.raises(ValueError, match="values other than 0 and 1"):
        load_dqn_replay(tmp_path, 0)
    rewrite("$store$_terminal", buffer.store["terminal"])
    rewrite("add_count", np.array([1, 2]))
    with pytest.raises(ValueError, match="add_count_ckpt.0.gz must hold one non-negative integer"):
        load_dqn_replay(tmp_path, 0)
    rewrite("add_count", buffer.add_count)

    bad = obs.copy()
    bad[0, 0, 0] = 9  # slot 0 is Dopamine's first padding frame
    rewrite("$store$_observation", bad)
    with pytest.raises(ValueError, match="slot 0 of .* should be a zero padding frame"):
        load_dqn_replay(tmp_path, 0)
    with pytest.raises(ValueError, match=r"slot \d+ of checkpoint 0 should be one of the 4 zero padding"):
        load_dqn_replay(tmp_path, 0, padding=4)  # a real step where a 4th padding slot should be
    rewrite("$store$_observation", obs)

    replay_file(tmp_path, "$store$_action", 0).write_bytes(b"not gzip")
    with pytest.raises(ValueError, match=r"action_ckpt.0.gz is truncated or corrupt \(not a gzipped numpy array"):
        load_dqn_replay(tmp_path, 0)
    raw = gzip.compress(np.lib.format.magic(1, 0) + b"\x00")
    replay_file(tmp_path, "$store$_action", 0).write_bytes(raw)
    with pytest.raises(CorruptFileError, match="is truncated or corrupt \\(not a gzipped numpy array"):
        load_dqn_replay(tmp_path, 0)
    rewrite("$store$_action", buffer.store["action"])
    full = gzip.decompress(replay_file(tmp_path, "$store$_observation", 0).read_bytes())
    replay_file(tmp_path, "$store$_observation", 0).write_bytes(gzip.compress(full[: len(full) // 2]))
    with pytest.raises(CorruptFileError, match="observation_ckpt.0.gz is truncated or corrupt .*ends inside frame"):
        load_dqn_replay(tmp_path, 0)
