"""A GIF of the ant controller following the planner's waypoints to a far goal in an AntMaze maze.

    MUJOCO_GL=egl python scripts/render_ant_gif.py --maze Medium --out results/ant/ant_medium.gif
    python scripts/render_ant_gif.py --renderer topdown --out /tmp/ant.gif   # no OpenGL needed

``--renderer mujoco`` renders the env offscreen (``render_mode="rgb_array"``; headless machines need
``MUJOCO_GL=egl`` or ``osmesa``) from a camera following the torso; ``topdown`` draws the maze map, the
planned waypoints, the goal and the ant's trail with OpenCV; ``auto`` (default) tries mujoco, then topdown.
"""

from __future__ import annotations

import argparse
import io
from pathlib import Path
from typing import Any

import cv2
import imageio.v2 as imageio
import numpy as np

from sb3_icvf.collect.ant_controller import DEFAULT_CONTROLLER_PATH, AntController
from sb3_icvf.collect.antmaze import WAYPOINT_RADIUS, drive, far_goal_cell, make_antmaze_env
from sb3_icvf.data.io import atomic_write

RENDERERS = ("auto", "mujoco", "topdown")
_CAMERA = {"distance": 14.0, "elevation": -60.0}


def topdown_frame(
    grid: Any, trail: np.ndarray, waypoint: np.ndarray, goal: np.ndarray, size: int
) -> np.ndarray:
    """The maze seen from above (walls dark), the ant's trail (blue), its next waypoint (orange), the goal (green)."""
    h, w = grid.shape
    scale = size / max(h, w)
    img = np.full((int(h * scale), int(w * scale), 3), 235, dtype=np.uint8)
    for r, c in np.argwhere(grid.walls):
        cv2.rectangle(
            img,
            (int(c * scale), int(r * scale)),
            (int((c + 1) * scale) - 1, int((r + 1) * scale) - 1),
            (60, 60, 60),
            -1,
        )

    def px(xy: np.ndarray) -> np.ndarray:
        col = (xy[..., 0] - grid.cell00_xy[0]) / grid.cell_size + 0.5
        row = (xy[..., 1] - grid.cell00_xy[1]) / (grid.row_sign * grid.cell_size) + 0.5
        return np.stack([col * scale, row * scale], axis=-1).round().astype(np.int32)

    cv2.circle(img, tuple(px(goal)), max(3, int(scale * 0.12)), (40, 170, 40), -1)
    if len(trail) > 1:
        cv2.polylines(img, [px(trail).reshape(-1, 1, 2)], False, (200, 90, 30), 2)
    cv2.circle(img, tuple(px(waypoint)), max(2, int(scale * 0.06)), (20, 140, 255), -1)
    cv2.circle(img, tuple(px(trail[-1])), max(3, int(scale * 0.1)), (200, 40, 20), -1)
    return img


def _render_following(env: Any) -> np.ndarray:
    """An offscreen frame from the free camera moved to look at the torso (gymnasium's offscreen viewer
    resets a tracking camera to a free one, so the camera follows the ant by hand)."""
    ant = env.unwrapped.ant_env
    viewer = ant.mujoco_renderer._get_viewer("rgb_array")
    viewer.cam.lookat[:] = ant.data.body(1).xpos
    return np.asarray(env.render())


def render_episode(
    controller: AntController,
    maze: str,
    *,
    renderer: str = "auto",
    seed: int = 0,
    steps: int | None = None,
    every: int = 4,
    size: int = 256,
    noise: float = 0.0,
) -> tuple[list[np.ndarray], dict[str, Any]]:
    """Frames of one episode from a random start to a far goal, and a summary (renderer used, success, steps)."""
    from envs.maze import GOAL_RADIUS, MazeGrid, WaypointPlanner

    if renderer not in RENDERERS:
        raise ValueError(f"unknown renderer {renderer!r}; valid: {', '.join(RENDERERS)}")
    env = None
    if renderer in ("auto", "mujoco"):
        try:
            env = make_antmaze_env(
                maze, render_mode="rgb_array", width=size, height=size, default_camera_config=_CAMERA
            )
            env.reset(seed=seed)
            env.render()
            renderer = "mujoco"
        except Exception as exc:  # no OpenGL context on this machine
            if renderer == "mujoco":
                raise RuntimeError(
                    f"mujoco offscreen rendering failed ({exc}); try MUJOCO_GL=egl or osmesa, "
                    "or --renderer topdown"
                ) from exc
            if env is not None:
                env.close()
            env, renderer = None, "topdown"
    if env is None:
        env = make_antmaze_env(maze)
    grid = MazeGrid.from_env(env)
    rng = np.random.default_rng(seed)
    free = grid.free_cell_list()
    start = free[rng.integers(len(free))]
    goal_cell = far_goal_cell(grid, start, rng)
    obs, info = env.reset(
        seed=seed, options={"reset_cell": np.array(start), "goal_cell": np.array(goal_cell)}
    )
    planner = WaypointPlanner(grid, info["goal"], radius=WAYPOINT_RADIUS)
    frames: list[np.ndarray] = []
    trail = [np.asarray(obs[:2], dtype=np.float64)]
    limit = steps or int(env.spec.max_episode_steps)
    done, t, reached = False, 0, False
    try:
        while not done and t < limit:
            chunk = drive(
                env,
                controller,
                planner,
                obs,
                min(every, limit - t),
                noise=noise,
                rng=rng,
                goal_radius=GOAL_RADIUS,
            )
            obs, t = chunk["last_obs"], t + chunk["steps"]
            trail.extend(np.asarray(o[:2], dtype=np.float64) for o in chunk["observations"][1:])
            reached = reached or bool(chunk["goals_reached"])
            done = reached or chunk["flipped"] or chunk["truncated"]
            if renderer == "mujoco":
                frames.append(_render_following(env))
            else:
                waypoint = (
                    planner.next_waypoint(trail[-1])
                    if grid.is_free(grid.xy_to_cell(trail[-1]))
                    else trail[-1]
                )
                frames.append(
                    topdown_frame(grid, np.array(trail), waypoint, planner.goal_xy, size)[..., ::-1]
                )
    finally:
        env.close()
    summary = {
        "maze": maze,
        "renderer": renderer,
        "start_cell": list(start),
        "goal_cell": list(goal_cell),
        "steps": t,
        "reached": reached,
        "frames": len(frames),
    }
    return frames, summary


def write_gif(path: str | Path, frames: list[np.ndarray], fps: float = 20.0) -> Path:
    """Write ``frames`` (RGB uint8) as a looping GIF, atomically."""
    if not frames:
        raise ValueError("no frames to write")
    buf = io.BytesIO()
    imageio.mimwrite(buf, frames, format="GIF", duration=1.0 / fps, loop=0)
    with atomic_write(path) as f:
        f.write(buf.getvalue())
    return Path(path)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Render one episode and write the GIF; print where it went and whether the goal was reached."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--maze", default="Medium")
    p.add_argument("--controller", type=Path, default=DEFAULT_CONTROLLER_PATH)
    p.add_argument("--out", type=Path, default=Path("results/ant/ant_waypoints.gif"))
    p.add_argument("--renderer", choices=RENDERERS, default="auto")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--steps", type=int, default=None, help="at most this many steps (default: the env's limit)"
    )
    p.add_argument("--every", type=int, default=4, help="one frame every this many steps")
    p.add_argument("--size", type=int, default=256)
    args = p.parse_args(argv)
    for name in ("steps", "every", "size"):
        value = getattr(args, name)
        if value is not None and value <= 0:
            p.error(f"--{name} must be positive, got {value}")
    controller = AntController.load(args.controller)
    frames, summary = render_episode(
        controller,
        args.maze,
        renderer=args.renderer,
        seed=args.seed,
        steps=args.steps,
        every=args.every,
        size=args.size,
    )
    write_gif(args.out, frames)
    summary["out"] = str(args.out)
    print(summary)
    return summary


if __name__ == "__main__":
    main()
