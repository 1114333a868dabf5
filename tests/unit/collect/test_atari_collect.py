"""Recording Atari behaviour data from the CLI (frames stored once, read back as the env's stacks) and the
test-video script."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ale_py")
cv2 = pytest.importorskip("cv2")

import yaml  # noqa: E402

from envs.atari import make_atari_env  # noqa: E402
from envs.atari.controllers import make_controller  # noqa: E402
from envs.atari.videos import write_game_video  # noqa: E402
from sb3_icvf.cli import main as cli_main  # noqa: E402
from sb3_icvf.collect.atari import AtariCollectConfig, collect_atari_episodes  # noqa: E402
from sb3_icvf.data import OfflineDataset, PassiveDataset  # noqa: E402
from sb3_icvf.data.videos import VideoSpec, ingest_videos  # noqa: E402


def _collect(*extra: str) -> int:
    return cli_main(["collect", "atari", "--no-progress", *extra])


def test_npz_round_trip_stores_each_frame_once_and_rebuilds_the_env_stacks(tmp_path):
    out = tmp_path / "pong.npz"
    assert (
        _collect("--game", "pong", "--steps", "120", "--seed", "3", "--format", "npz", "--out", str(out)) == 0
    )
    data = OfflineDataset.from_npz(out)
    assert len(data) == 120 and data.num_episodes == 1 and data.truncations[-1]  # cut by the budget
    assert data.frame_stack == 4 and data.observation_space.shape == (4, 84, 84)
    assert data.observations.shape == (121, 1, 84, 84) and data.observations.dtype == np.uint8
    assert data.observations.nbytes / len(data) <= 1.1 * 84 * 84  # one frame per transition, not four
    meta = data.metadata
    assert (meta["game"], meta["policy"], meta["epsilon"], meta["seed"]) == ("Pong", "controller", 0.05, 3)
    assert (meta["frame_skip"], meta["sticky_actions"], meta["env_id"]) == (4, False, "ALE/Pong-v5")

    # replaying the recorded actions in the 4-stack env gives exactly the stacks the dataset rebuilds
    env = make_atari_env("Pong")
    obs, _ = env.reset(seed=3)
    batch = data.get(np.arange(len(data)))
    np.testing.assert_array_equal(batch["observations"][0], obs)
    for t, action in enumerate(data.actions):
        obs, reward, *_ = env.step(int(action))
        np.testing.assert_array_equal(batch["next_observations"][t], obs)
        assert reward == data.rewards[t]
    env.close()
    assert PassiveDataset.from_npz(out).get(np.array([5])).shape == (1, 4, 84, 84)


def test_minari_episodes_with_a_step_cap(minari_root):
    dataset_id = "atari/breakout-random-test-v0"
    args = [
        "--game",
        "Breakout",
        "--policy",
        "random",
        "--episodes",
        "2",
        "--max-episode-steps",
        "40",
        "--sticky-actions",
    ]
    assert _collect(*args, "--out", dataset_id) == 0
    data = OfflineDataset.from_minari(dataset_id)  # the stack comes back from the dataset's metadata
    assert data.frame_stack == 4 and PassiveDataset.from_minari(dataset_id).frame_stack == 4
    assert OfflineDataset.from_minari(dataset_id, frame_stack=2).frame_stack == 2
    assert len(data) == 80 and data.num_episodes == 2 and data.truncations.sum() == 2
    assert data.observations.shape == (82, 1, 84, 84)
    assert data.metadata["policy"] == "random" and "epsilon" not in data.metadata
    assert data.metadata["frame_stack"] == 4 and data.metadata["episode_seeds"] == [0, 1]
    assert data.metadata["sticky_actions"] is True
    assert data.get(np.array([0, 39]))["observations"].shape == (2, 4, 84, 84)
    assert set(np.unique(data.actions)) <= set(range(4))


def test_same_seed_records_the_same_data():
    cfg = AtariCollectConfig(game="Qbert", steps=50, seed=1)
    (a,), _, _ = collect_atari_episodes(cfg)
    (b,), meta, space = collect_atari_episodes(cfg)
    np.testing.assert_array_equal(a["observations"], b["observations"])
    np.testing.assert_array_equal(a["actions"], b["actions"])
    assert space.n == 6 and meta["num_transitions"] == 50


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--game", "Tetris", "--steps", "5"], "Pong, Breakout, Seaquest, Qbert"),
        (["--game", "Pong", "--policy", "smart", "--steps", "5"], "controller, random"),
        (["--game", "Pong", "--epsilon", "2", "--steps", "5"], "epsilon"),
        (["--game", "Pong", "--steps", "0"], "steps must be a positive int"),
        (["--game", "Pong", "--episodes", "1", "--max-episode-steps", "-1"], "max_episode_steps"),
        (["--game", "Pong", "--steps", "5", "--format", "csv"], "minari, npz"),
    ],
)
def test_bad_input(tmp_path, capsys, args, message):
    out = tmp_path / "bad.npz"
    fmt = [] if "--format" in args else ["--format", "npz"]
    assert _collect(*args, *fmt, "--out", str(out)) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_steps_and_episodes_exclusive_and_existing_output(tmp_path, capsys):
    with pytest.raises(SystemExit):
        _collect("--game", "Pong", "--steps", "5", "--episodes", "1", "--out", str(tmp_path / "x.npz"))
    with pytest.raises(ValueError, match="exactly one"):
        AtariCollectConfig(game="Pong").validated()
    out = tmp_path / "d.npz"
    assert _collect("--game", "Pong", "--steps", "5", "--format", "npz", "--out", str(out)) == 0
    assert _collect("--game", "Pong", "--steps", "5", "--format", "npz", "--out", str(out)) == 2
    assert "already exists" in capsys.readouterr().err


def test_make_test_videos_script_writes_videos_and_manifest(tmp_path):
    from scripts.make_test_videos import main

    rows = main(["--game", "Pong", "qbert", "--out", str(tmp_path), "--frames", "12", "--size", "96", "64"])
    manifest = yaml.safe_load((tmp_path / "manifest.yaml").read_text())
    assert manifest == rows and [r["game"] for r in rows] == ["Pong", "Qbert"]
    for row in rows:
        assert set(row) == {"game", "video_id", "clip_window", "start_frame", "end_frame", "frame_skip"}
        x1, y1, x2, y2 = row["clip_window"]
        assert 0 <= x1 < x2 <= 96 and 0 <= y1 < y2 <= 64 and row["frame_skip"] == 2
        cap = cv2.VideoCapture(str(tmp_path / f"{row['video_id']}.mp4"))
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == row["end_frame"] - row["start_frame"] == 12
        cap.release()
    assert rows[0]["clip_window"] != rows[1]["clip_window"]  # one seed per video

    # the manifest drives video ingestion as is: 12 frames at frame skip 2 -> 6 frames per video
    ingested = ingest_videos(tmp_path / "manifest.yaml", tmp_path)
    assert ingested.skipped == [] and len(ingested.dataset) == 12 and ingested.dataset.num_episodes == 2
    assert ingested.dataset.obs_shape == (4, 84, 84)


def test_clean_test_video_ingests_to_the_envs_own_frames(tmp_path):
    """At 60 fps with no corruption, video frames 4k+3 and 4k+4 are the two screens step k max-pools."""
    write_game_video(
        tmp_path / "pong.mp4", "Pong", num_frames=41, size=(160, 210), fps=60, corruptions=(), seed=5
    )
    spec = VideoSpec(game="Pong", video_id="pong", start_frame=1, frame_skip=4)
    frames = np.asarray(ingest_videos([spec], tmp_path).dataset.observations)[:, 0]
    assert len(frames) == 10

    env = make_atari_env("Pong", seed=5, noop_max=0)  # the video's env and controller, at frame skip 4
    controller = make_controller(
        "Pong", epsilon=0.05, seed=5, action_meanings=env.unwrapped.get_action_meanings()
    )
    env.reset()
    stacks = [env.step(controller(env))[0] for _ in range(len(frames) + 1)]
    env.close()
    error = [np.abs(stacks[k][-1].astype(int) - frames[k]).max() for k in range(len(frames))]
    shifted = [np.abs(stacks[k + 1][-1].astype(int) - frames[k]).max() for k in range(len(frames))]
    assert max(error) <= 20 < max(shifted)  # measured: 9 (codec and grayscale rounding) against 151


def test_eval_controllers_script_smoke(tmp_path, capsys):
    import json

    from scripts.eval_atari_controllers import main

    results = main(
        ["--games", "breakout", "--episodes", "1", "--max-steps", "30", "--json", str(tmp_path / "e.json")]
    )
    row = results["Breakout"]
    assert len(row["controller_returns"]) == len(row["random_returns"]) == 1
    assert (
        json.loads((tmp_path / "e.json").read_text())["games"]["Breakout"]["controller_mean"]
        == row["controller_mean"]
    )
    assert "Breakout" in capsys.readouterr().out
