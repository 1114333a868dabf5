"""Pictures of SweepToTop: the four embodiments on the Demo layout, and one expert episode per embodiment.

Writes ``embodiments_384.png`` and ``embodiments_64.png`` (a labelled 1 x 4 grid at that render size) and
``expert_<embodiment>.gif`` (one TestLayout expert episode, ``--gif-size`` px) into ``--out``.
GIFs are written with Pillow, else imageio, else an OpenCV mp4 is written instead.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the ids)
from envs.sweep import EMBODIMENT_NAMES, env_id
from envs.sweep.experts import SweepExpert

GRID_SIZES = (384, 64)
LABEL_HEIGHT = 28
GAP = 4


def _make(embodiment: str, variant: str, size: int, **kw) -> gym.Env:
    return gym.make(
        env_id(embodiment, "Pixels", "Allo", variant), render_size=size, disable_env_checker=True, **kw
    )


def _label(frame: np.ndarray, text: str, width: int) -> np.ndarray:
    """``frame`` scaled to ``width`` (nearest) with a white strip above holding ``text``."""
    if frame.shape[1] != width:
        frame = cv2.resize(frame, (width, width), interpolation=cv2.INTER_NEAREST)
    strip = np.full((LABEL_HEIGHT, width, 3), 255, dtype=np.uint8)
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.6, 1)
    cv2.putText(
        strip,
        text,
        ((width - tw) // 2, (LABEL_HEIGHT + th) // 2),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.6,
        (0, 0, 0),
        1,
        cv2.LINE_AA,
    )
    return np.concatenate([strip, frame])


def embodiment_grid(size: int) -> np.ndarray:
    """A labelled 1 x 4 grid of the embodiments' first Demo frames at render size ``size``.

    Frames below 192 px are shown enlarged (nearest neighbour) to 192 px so the labels fit; pixels are kept.
    """
    tiles = []
    width = max(size, 192)
    for name in EMBODIMENT_NAMES:
        env = _make(name, "Demo", size)
        obs, _ = env.reset(seed=0)
        env.close()
        tiles.append(_label(obs, f"{name} ({size}px)", width))
    spacer = np.full((tiles[0].shape[0], GAP, 3), 255, dtype=np.uint8)
    parts = [tiles[0]]
    for tile in tiles[1:]:
        parts += [spacer, tile]
    return np.concatenate(parts, axis=1)


def expert_episode(embodiment: str, size: int, seed: int, max_steps: int | None) -> list[np.ndarray]:
    """Frames (reset included) of one TestLayout expert episode at ``size`` px."""
    env = _make(embodiment, "TestLayout", size)
    expert = SweepExpert(env)
    obs, _ = env.reset(seed=seed)
    frames = [obs]
    done = False
    while not done and (max_steps is None or len(frames) <= max_steps):
        obs, _, terminated, truncated, _ = env.step(expert(obs))
        frames.append(obs)
        done = terminated or truncated
    env.close()
    return frames


def write_png(path: Path, image: np.ndarray) -> None:
    """RGB ``image`` to a PNG."""
    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")


def write_animation(path: Path, frames: list[np.ndarray], fps: int) -> Path:
    """Frames to a GIF (Pillow, else imageio) or, with neither, an mp4 beside it; return the file written."""
    try:
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        return path
    except ImportError:
        pass
    try:
        import imageio.v2 as imageio

        imageio.mimsave(path, frames, duration=1.0 / fps, loop=0)
        return path
    except ImportError:
        pass
    mp4 = path.with_suffix(".mp4")
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(mp4), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for f in frames:
        writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    writer.release()
    return mp4


def main(argv: list[str] | None = None) -> dict[str, str]:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", required=True, help="folder for the pictures")
    parser.add_argument("--gif-size", type=int, default=128, choices=[64, 128])
    parser.add_argument("--seed", type=int, default=0, help="TestLayout seed of the expert episodes")
    parser.add_argument("--max-steps", type=int, default=None, help="cut the episodes short (smoke runs)")
    parser.add_argument("--fps", type=int, default=8)
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, str] = {}
    for size in GRID_SIZES:
        path = out / f"embodiments_{size}.png"
        write_png(path, embodiment_grid(size))
        written[f"grid_{size}"] = str(path)
    for name in EMBODIMENT_NAMES:
        frames = expert_episode(name, args.gif_size, args.seed, args.max_steps)
        written[name] = str(write_animation(out / f"expert_{name.lower()}.gif", frames, args.fps))
    print(json.dumps(written))
    return written


if __name__ == "__main__":
    main()
