"""Test videos from the real game: play an ALE game, write its RGB frames as a video with YouTube-like flaws.

:func:`write_game_video` plays the game at the emulator's 60 frames per second (raw RGB 210 x 160 screens,
frame skip 1) with a RAM controller or random actions (one decision per 4 frames, as an agent acts), and
writes each video frame with OpenCV's ``VideoWriter``. Corruptions (any subset of :data:`CORRUPTIONS`):

- ``color``: a random colour mix (a 3 x 3 matrix near the identity) and offset;
- ``crop``: the game scaled (random size and aspect) and placed at a random offset inside the larger
  frame, with a coloured border around it; without it the game fills the frame;
- ``logo``: a translucent channel logo with text over the game's top-right corner;
- ``blur``: a Gaussian blur of the whole frame;
- ``fps``: the game resampled to 5/6 of the video rate, then frames duplicated back up to it (dropped and
  repeated frames, as a 25 -> 30 fps conversion makes).

The returned metadata has what a manifest row needs: the game area ``clip_window`` (x1, y1, x2, y2) in
video pixels, the frame count and a ``frame_skip`` (1, 2 or 4) that makes one video step about one agent
step of 4 emulator frames. The file is written beside its path and renamed when complete.
"""

from __future__ import annotations

import math
import os
import secrets
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from envs.atari.wrappers import game_name

CORRUPTIONS: tuple[str, ...] = ("color", "crop", "logo", "blur", "fps")
#: The codec used for each container suffix (all available in opencv-python-headless's FFmpeg).
VIDEO_CODECS: dict[str, str] = {".mp4": "mp4v", ".mkv": "mp4v", ".avi": "XVID", ".webm": "VP80"}
POLICIES: tuple[str, ...] = ("controller", "random")
GAME_FPS = 60
AGENT_FRAME_SKIP = 4
CONTROLLER_EPSILON = 0.05
SCREEN_HEIGHT, SCREEN_WIDTH = 210, 160
_FPS_CORRUPTION_RATIO = 5 / 6
_FRAME_SKIPS = (1, 2, 4)


def _check_size(size: Any) -> tuple[int, int]:
    """``size`` as a (width, height) pair of even ints >= 64, else a ValueError naming it."""
    ok = (
        isinstance(size, Sequence)
        and len(size) == 2
        and all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in size)
    )
    if not ok or min(size) < 64 or any(int(v) % 2 for v in size):
        raise ValueError(f"size must be a (width, height) pair of even ints >= 64, got {size!r}")
    return int(size[0]), int(size[1])


def game_frame_indices(num_frames: int, fps: float, drop_and_repeat: bool) -> np.ndarray:
    """Emulator frame (at 60 fps) shown by each of ``num_frames`` video frames at ``fps``.

    Plain: frame ``floor(i * 60 / fps)``. With ``drop_and_repeat``: the game sampled at ``5/6 fps`` and
    each sample held until the next, so some video frames repeat their predecessor.
    """
    i = np.arange(num_frames, dtype=np.float64)
    if not drop_and_repeat:
        return np.floor(i * GAME_FPS / fps + 1e-9).astype(np.int64)
    source_fps = fps * _FPS_CORRUPTION_RATIO
    sample = np.floor(i * source_fps / fps + 1e-9)
    return np.floor(sample * GAME_FPS / source_fps + 1e-9).astype(np.int64)


def suggested_frame_skip(fps: float) -> int:
    """The frame skip in (1, 2, 4) whose video frames best span one agent step (4 emulator frames)."""
    per_step = AGENT_FRAME_SKIP * fps / GAME_FPS
    return min(_FRAME_SKIPS, key=lambda k: abs(math.log2(k) - math.log2(per_step)))


class _Corruptor:
    """The per-video corruption parameters (drawn once from ``rng``) and their per-frame application."""

    def __init__(self, size: tuple[int, int], corruptions: Sequence[str], rng: np.random.Generator) -> None:
        import cv2

        self.width, self.height = size
        self.corruptions = set(corruptions)
        if "crop" in self.corruptions:
            gh = int(rng.uniform(0.70, 0.90) * self.height)
            gw = int(gh * SCREEN_WIDTH / SCREEN_HEIGHT * rng.uniform(0.9, 1.25))
            gw, gh = min(gw, self.width - 8), min(gh, self.height - 8)
            x1 = int(rng.integers(4, self.width - gw - 3))
            y1 = int(rng.integers(4, self.height - gh - 3))
            self.border = tuple(int(c) for c in rng.integers(0, 90, 3))
        else:
            x1, y1, gw, gh = 0, 0, self.width, self.height
            self.border = (0, 0, 0)
        self.clip_window = (x1, y1, x1 + gw, y1 + gh)
        self.color = None
        if "color" in self.corruptions:
            mix = np.eye(3) + rng.uniform(-0.15, 0.15, (3, 3))
            gain = rng.uniform(0.8, 1.15)
            offset = rng.uniform(-25, 25, (3, 1))
            self.color = np.hstack([mix * gain, offset]).astype(np.float32)
        self.logo: tuple[tuple[int, int], np.ndarray, np.ndarray] | None = None
        if "logo" in self.corruptions:
            lw, lh = max(24, gw // 4), max(12, gh // 12)
            patch = np.zeros((lh, lw, 3), dtype=np.uint8)
            patch[:] = tuple(int(c) for c in rng.integers(120, 256, 3))
            (tw, th), _ = cv2.getTextSize("ICVF", cv2.FONT_HERSHEY_SIMPLEX, 1.0, 1)
            scale = min((lw - 4) / tw, (lh - 4) / th)
            cv2.putText(
                patch, "ICVF", (2, lh - 3), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA
            )
            alpha = np.full((lh, lw, 1), 0.6, dtype=np.float32)
            corner = (x1 + gw - lw - max(2, gw // 40), y1 + max(2, gh // 40))
            self.logo = (corner, patch.astype(np.float32), alpha)
        self.canvas = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self.canvas[:] = self.border

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        """One RGB game screen -> one BGR video frame (the canvas is reused: its border never changes)."""
        import cv2

        x1, y1, x2, y2 = self.clip_window
        frame = rgb if self.color is None else cv2.transform(rgb, self.color)  # saturating uint8
        frame = cv2.cvtColor(frame, cv2.COLOR_RGB2BGR)  # the canvas, border and logo are BGR
        canvas = self.canvas
        canvas[y1:y2, x1:x2] = cv2.resize(frame, (x2 - x1, y2 - y1), interpolation=cv2.INTER_LINEAR)
        if self.logo is not None:
            (lx, ly), patch, alpha = self.logo
            lh, lw = patch.shape[:2]
            roi = canvas[ly : ly + lh, lx : lx + lw]
            roi[:] = (roi * (1 - alpha) + patch * alpha).astype(np.uint8)
        if "blur" in self.corruptions:
            return cv2.GaussianBlur(canvas, (5, 5), 0)
        return canvas


def write_game_video(
    path: str | os.PathLike,
    game: str = "Pong",
    *,
    num_frames: int = 600,
    size: tuple[int, int] = (640, 480),
    fps: float = 30,
    corruptions: Sequence[str] = CORRUPTIONS,
    policy: str = "controller",
    seed: int = 0,
    epsilon: float = CONTROLLER_EPSILON,
) -> dict[str, Any]:
    """Play ``game`` with ``policy`` and write ``num_frames`` video frames of it to ``path`` (atomically).

    ``path`` ends in one of :data:`VIDEO_CODECS` (.mp4, .mkv, .avi, .webm); ``size`` is (width, height);
    ``fps`` (at most 60) is the video's frame rate; ``epsilon`` is the controller's random-action rate (a
    player other than the one that makes an experiment's actionful data). Episodes that end are restarted, as in a long recording.
    Returns the metadata (``video_id`` = file stem, ``clip_window``, ``num_frames``, ``fps``, ``frame_skip``,
    ...).
    """
    import cv2

    from envs.atari.controllers import RandomPolicy, make_controller
    from envs.atari.wrappers import make_atari_env

    path = Path(path)
    name = game_name(game)
    codec = VIDEO_CODECS.get(path.suffix.lower())
    if codec is None:
        raise ValueError(
            f"unsupported video suffix {path.suffix!r} in {path}; valid: {', '.join(VIDEO_CODECS)}"
        )
    if isinstance(num_frames, bool) or not isinstance(num_frames, int | np.integer) or num_frames <= 0:
        raise ValueError(f"num_frames must be a positive int, got {num_frames!r}")
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not 0 < fps <= GAME_FPS:
        raise ValueError(f"fps must be a number in (0, {GAME_FPS}], got {fps!r}")
    width, height = _check_size(size)
    if isinstance(corruptions, str):
        raise ValueError(f"corruptions must be a sequence of names, got the string {corruptions!r}")
    unknown = [c for c in corruptions if c not in CORRUPTIONS]
    if unknown:
        raise ValueError(f"unknown corruptions {unknown}; valid: {', '.join(CORRUPTIONS)}")
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r}; valid: {', '.join(POLICIES)}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"seed must be an int, got {seed!r}")
    if isinstance(epsilon, bool) or not isinstance(epsilon, int | float) or not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be a number in [0, 1], got {epsilon!r}")

    rng = np.random.default_rng(seed)
    corrupt = _Corruptor((width, height), corruptions, rng)
    shown = game_frame_indices(int(num_frames), float(fps), "fps" in corruptions)
    env = make_atari_env(
        name, seed=int(seed), frame_skip=1, frame_stack=1, noop_max=0, render_mode="rgb_array"
    )
    agent: Any = (
        make_controller(
            name,
            epsilon=float(epsilon),
            seed=int(seed),
            action_meanings=env.unwrapped.get_action_meanings(),
        )
        if policy == "controller"
        else RandomPolicy(env.action_space.n, seed=int(seed))
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{secrets.token_hex(4)}{path.suffix}")
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*codec), float(fps), (width, height))
    episodes = 1
    try:
        if not writer.isOpened():
            raise RuntimeError(f"OpenCV cannot write {path.suffix} video with codec {codec!r} to {tmp}")
        env.reset()
        agent.reset()
        frame_no, action, done = 0, 0, False
        for target in shown:
            while frame_no < target:
                if done:
                    env.reset()
                    agent.reset()
                    episodes += 1
                    done = False
                if frame_no % AGENT_FRAME_SKIP == 0:
                    action = agent(env)
                _, _, terminated, truncated, _ = env.step(action)
                done = terminated or truncated
                frame_no += 1
            writer.write(corrupt(env.render()))
        writer.release()
        os.replace(tmp, path)
    finally:
        writer.release()
        env.close()
        if tmp.exists():
            tmp.unlink()
    return {
        "path": str(path),
        "video_id": path.stem,
        "game": name,
        "num_frames": int(num_frames),
        "fps": float(fps),
        "size": [width, height],
        "clip_window": [int(v) for v in corrupt.clip_window],
        "frame_skip": suggested_frame_skip(float(fps)),
        "corruptions": [c for c in CORRUPTIONS if c in corruptions],
        "policy": policy,
        **({"epsilon": float(epsilon)} if policy == "controller" else {}),
        "seed": int(seed),
        "game_frames": int(shown[-1]) + 1,
        "episodes": episodes,
        "codec": codec,
    }


def manifest_row(meta: dict[str, Any]) -> dict[str, Any]:
    """The video-manifest row (game, video_id, clip_window, start_frame, end_frame, frame_skip) of a video
    written by :func:`write_game_video`: all of its frames."""
    return {
        "game": meta["game"],
        "video_id": meta["video_id"],
        "clip_window": list(meta["clip_window"]),
        "start_frame": 0,
        "end_frame": int(meta["num_frames"]),
        "frame_skip": int(meta["frame_skip"]),
    }
