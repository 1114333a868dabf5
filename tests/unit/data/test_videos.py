"""Video ingestion: tiny videos written by the test, checked against a reference decode; manifests; bad input."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from sb3_icvf.cli import main  # noqa: E402
from sb3_icvf.data import PassiveDataset  # noqa: E402
from sb3_icvf.data.videos import (  # noqa: E402
    MANIFEST_COLUMNS,
    VideoReadError,
    VideoSpec,
    find_video,
    ingest_videos,
    read_manifest,
)

W, H = 96, 72


def _write(path: Path, n: int, seed: int = 0, fourcc: str = "MJPG") -> Path:
    """A video of ``n`` frames: a bright square moving over a noisy background, its colour changing."""
    rng = np.random.default_rng(seed)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 30, (W, H))
    assert writer.isOpened()
    for i in range(n):
        frame = rng.integers(0, 60, size=(H, W, 3), dtype=np.uint8)
        x, y = (5 * i) % (W - 12), (3 * i) % (H - 12)
        frame[y : y + 12, x : x + 12] = (40 + 7 * i % 200, 255 - 5 * i % 200, 128)
        writer.write(frame)
    writer.release()
    return path


def _decoded(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            return frames
        frames.append(frame)


def _reference(path: Path, spec: VideoSpec, size: int = 84) -> np.ndarray:
    """The documented pipeline written out frame by frame: groups of frame_skip from start_frame, max of
    the last two grayscale crops, INTER_AREA resize; incomplete groups dropped."""
    frames = _decoded(path)
    end = len(frames) if spec.end_frame is None else min(spec.end_frame, len(frames))
    x1, y1, x2, y2 = spec.clip_window or (0, 0, W, H)
    gray = [cv2.cvtColor(np.ascontiguousarray(f[y1:y2, x1:x2]), cv2.COLOR_BGR2GRAY) for f in frames]
    out = []
    k = spec.frame_skip
    for g in range(spec.start_frame, end - k + 1, k):
        pooled = gray[g + k - 1] if k == 1 else np.maximum(gray[g + k - 2], gray[g + k - 1])
        out.append(cv2.resize(pooled, (size, size), interpolation=cv2.INTER_AREA))
    return np.stack(out)


@pytest.fixture
def videos(tmp_path) -> Path:
    d = tmp_path / "videos"
    d.mkdir()
    _write(d / "a.mkv", 41, seed=0)
    _write(d / "b.mp4", 30, seed=1, fourcc="mp4v")
    return d


# ----------------------------------------------------------------------------------------- pipeline


@pytest.mark.parametrize("skip", [1, 2, 4])
def test_frames_match_the_reference_pipeline(videos, skip: int) -> None:
    spec = VideoSpec("a", game="Pong", clip_window=(10, 5, 90, 70), start_frame=3, end_frame=38, frame_skip=skip)
    result = ingest_videos([spec], videos, frame_stack=4, luma=False)
    ds = result.dataset
    expected = _reference(videos / "a.mkv", spec)
    assert ds.observations.shape == (len(expected), 1, 84, 84) and ds.frame_stack == 4
    np.testing.assert_array_equal(ds.observations[:, 0], expected)
    assert result.videos[0]["gray"] == "bgr"
    # The default reads the decoder's luma plane where a fitted grey map reproduces cvtColor's grey.
    fast = ingest_videos([spec], videos, frame_stack=4)
    assert fast.videos[0]["gray"] in ("luma", "bgr")
    diff = np.abs(fast.dataset.observations[:, 0].astype(int) - expected)
    assert diff.mean() <= 2.0 and diff.max() <= 12
    assert len(expected) == (38 - 3) // skip and ds.num_episodes == 1 and ds.episode_ends[-1]
    assert ds.observation_space.shape == (4, 84, 84) and ds.source_names == ["Pong/a"]
    assert result.videos[0]["frames"] == len(expected) and result.videos[0]["file"] == "a.mkv"


def test_several_videos_are_episodes_with_sources(videos) -> None:
    specs = [VideoSpec("b", game="Qbert", frame_skip=2), VideoSpec("a", game="Pong", clip_window=(0, 0, W, H))]
    ds = ingest_videos(specs, videos, frame_stack=2, size=32, luma=False).dataset
    n_b, n_a = 15, 41
    assert len(ds) == n_b + n_a and ds.obs_shape == (2, 32, 32)
    np.testing.assert_array_equal(np.flatnonzero(ds.episode_ends), [n_b - 1, n_b + n_a - 1])  # a terminal per video end
    np.testing.assert_array_equal(ds.sources, [0] * n_b + [1] * n_a)
    assert ds.source_names == ["Qbert/b", "Pong/a"]
    np.testing.assert_array_equal(ds.observations[n_b:, 0], _reference(videos / "a.mkv", specs[1], size=32))
    first = ds.get(np.array([n_b]))[0]  # the first frame of video a, repeated: no history from video b
    np.testing.assert_array_equal(first[0], first[1])


def test_lookup_order_and_missing_videos_are_skipped(videos) -> None:
    assert find_video(videos, "a").name == "a.mkv" and find_video(videos, "b").name == "b.mp4"
    _write(videos / "a.webm", 5, fourcc="VP80")
    _write(videos / "b.webm", 5, fourcc="VP80")
    assert find_video(videos, "a").name == "a.webm" and find_video(videos, "b").name == "b.mp4"  # mp4, webm, mkv
    assert find_video(videos, "nope") is None
    result = ingest_videos([VideoSpec("nope"), VideoSpec("b")], videos)
    assert [v for v, _ in result.skipped] == ["nope"] and "not found" in result.skipped[0][1]
    assert len(result.dataset) == 30 and result.dataset.metadata["skipped"][0]["video_id"] == "nope"
    with pytest.raises(VideoReadError, match=r"video 'nope' not found in .* \(looked for nope.mp4, nope.webm, nope.mkv\)"):
        ingest_videos([VideoSpec("nope"), VideoSpec("b")], videos, strict=True)


# ----------------------------------------------------------------------------------------- manifests


def test_yaml_and_csv_manifests(tmp_path, videos) -> None:
    yml = tmp_path / "m.yaml"
    yml.write_text(
        "videos:\n"
        "  - {game: Pong, video_id: a, clip_window: [10, 5, 90, 70], start_frame: 3, end_frame: 38, frame_skip: 2}\n"
        "  - {game: Pong, video_id: b}\n"
    )
    csv_path = tmp_path / "m.csv"
    csv_path.write_text(
        "Game,Video ID,Clip Window,Start Frame,End Frame,Frame Skip\n"
        'Pong,a,"10,5,90,70",3,38,2\n'
        "Pong,b,,,,\n"
    )
    from_yaml, from_csv = read_manifest(yml), read_manifest(csv_path)
    assert from_yaml == from_csv
    assert from_yaml[0] == VideoSpec("a", "Pong", (10, 5, 90, 70), 3, 38, 2)
    assert from_yaml[1] == VideoSpec("b", "Pong")
    ds = ingest_videos(csv_path, videos).dataset
    assert len(ds) == 35 // 2 + 30

    shipped = read_manifest(Path(__file__).resolve().parents[3] / "zoo_configs" / "atari_youtube_videos.yaml")
    assert len(shipped) == 37 and {s.game for s in shipped} == {"Breakout", "Pong", "Qbert", "Seaquest"}
    pong = [s for s in shipped if s.game == "Pong"]
    assert len(pong) == 7 and pong[0] == VideoSpec("p88R2_3yWPA", "Pong", (1, 1, 398, 222), 50, 3985, 1)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("videos:\n  - {video_id: a, fps: 30, zoom: 2}\n",
         r"row 1: unknown manifest columns \['fps', 'zoom'\]; valid columns: \['game', 'video_id'"),
        ("videos:\n  - {video_id: a, frame_skip: 3}\n", r"frame_skip must be one of \(1, 2, 4\), got 3"),
        ("videos:\n  - {video_id: a}\n  - {video_id: b, clip_window: [5, 5, 5, 9]}\n", "row 2: clip_window"),
        ("videos:\n  - {video_id: a, clip_window: [1, 2, 3]}\n", "must be 4 integers"),
        ("videos:\n  - {video_id: a, start_frame: 10, end_frame: 10}\n", "must be greater than start_frame"),
        ("videos:\n  - {game: Pong}\n", "no video_id"),
        ("videos:\n  - {video_id: ../etc}\n", "video_id must be a non-empty file stem"),
        ("clips:\n  - {video_id: a}\n", r"unknown top-level keys \['clips'\]; valid keys: \['videos'"),
        ("videos: []\n", "lists no videos"),
        ("- 3\n", "expected a mapping"),
    ],
)
def test_bad_manifests(tmp_path, text: str, match: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        read_manifest(path)


def test_bad_manifest_files(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="manifest not found"):
        read_manifest(tmp_path / "none.yaml")
    (tmp_path / "m.json").write_text("[]")
    with pytest.raises(ValueError, match="unsupported manifest format '.json'"):
        read_manifest(tmp_path / "m.json")
    (tmp_path / "m.csv").write_text("video_id,speed\na,2\n")
    with pytest.raises(ValueError, match=re.escape(f"unknown manifest columns ['speed']; valid columns: {list(MANIFEST_COLUMNS)}")):
        read_manifest(tmp_path / "m.csv")


# ------------------------------------------------------------------------------------------ bad videos


def test_bad_videos(videos) -> None:
    with pytest.raises(ValueError, match=r"clip window \(0, 0, 97, 72\) lies outside its 96x72 frame"):
        ingest_videos([VideoSpec("a", clip_window=(0, 0, 97, 72))], videos)
    with pytest.raises(ValueError, match="has only 41 frames, fewer than its start frame 50"):
        ingest_videos([VideoSpec("a", start_frame=50)], videos)
    writer = cv2.VideoWriter(str(videos / "empty.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 30, (W, H))
    writer.release()  # no frame written
    (videos / "junk.mkv").write_bytes(b"\x00" * 100)
    for video_id in ("empty", "junk"):
        with pytest.raises(
            VideoReadError,
            match=rf"video '{video_id}' \({video_id}\.\w+\) is empty|{video_id}\.\w+ is truncated or corrupt \(video '{video_id}'",
        ):
            ingest_videos([VideoSpec(video_id)], videos, strict=True)
    result = ingest_videos([VideoSpec("empty"), VideoSpec("junk"), VideoSpec("b")], videos)
    assert [v for v, _ in result.skipped] == ["empty", "junk"] and len(result.dataset) == 30
    with pytest.raises(VideoReadError, match="no video could be read"):
        ingest_videos([VideoSpec("empty")], videos)
    with pytest.raises(ValueError, match=r"games \['Tetris'\] are not in the manifest; its games: \['Pong'\]"):
        ingest_videos([VideoSpec("a", game="Pong")], videos, games=["Tetris"])
    with pytest.raises(FileNotFoundError, match="video directory not found"):
        ingest_videos([VideoSpec("a")], videos / "nowhere")


# ------------------------------------------------------------------------------------------------ CLI


def test_cli_writes_the_npz_atomically(tmp_path, videos, capsys) -> None:
    manifest = tmp_path / "m.yaml"
    manifest.write_text("videos:\n  - {game: Pong, video_id: a, frame_skip: 2}\n  - {game: Pong, video_id: gone}\n")
    out = tmp_path / "out" / "pong.npz"
    args = ["collect", "videos", "--manifest", str(manifest), "--video-dir", str(videos), "--out", str(out), "--no-progress"]
    assert main(args) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out.strip().splitlines()[-1])
    assert summary["frames"] == 20 and summary["videos"] == 1 and summary["observation_shape"] == [4, 84, 84]
    assert "skipped gone" in captured.err
    back = PassiveDataset.from_npz(out)
    assert back.frame_stack == 4 and len(back) == 20 and back.source_names == ["Pong/a"]
    assert isinstance(back.observations, np.memmap)  # uncompressed: memory-mapped
    assert sorted(p.name for p in out.parent.iterdir()) == ["pong.npz"]

    assert main(args) == 2 and "exists; pass --overwrite" in capsys.readouterr().err
    assert main([*args, "--overwrite", "--strict"]) == 2  # 'gone' is fatal: the old file stays, nothing new
    assert "video 'gone' not found" in capsys.readouterr().err
    assert sorted(p.name for p in out.parent.iterdir()) == ["pong.npz"] and len(PassiveDataset.from_npz(out)) == 20


def test_real_game_footage_end_to_end(tmp_path) -> None:
    atari = pytest.importorskip("envs.atari.videos")
    meta = atari.write_game_video(tmp_path / "pong_test.mp4", "Pong", num_frames=48, size=(320, 240), seed=3)
    row = atari.manifest_row(meta)
    ds = ingest_videos([VideoSpec(**row)], tmp_path).dataset
    assert len(ds) == 48 // row["frame_skip"] and ds.obs_shape == (4, 84, 84) and ds.num_episodes == 1
    frames = ds.observations[:, 0].astype(np.int16)
    assert frames.std() > 10  # the game, not a blank or a border
    assert np.abs(np.diff(frames, axis=0)).mean() > 0  # and it moves
