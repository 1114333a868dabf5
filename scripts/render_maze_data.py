"""Draw each maze dataset's (x, y) coverage over its maze map (PNG) and count the visits of every free cell.

    python scripts/render_maze_data.py results/maze/pointmaze-umaze-v0.npz --out results/maze/pictures
    python scripts/render_maze_data.py maze/pointmaze-large-v0 D4RL/antmaze/large-play-v1 --out pics --json cov.json
    python scripts/render_maze_data.py data.npz --maze Medium --body ant --out pics   # data without a maze_grid

A dataset is a ``.npz`` file or a Minari dataset (id or folder) made here (their metadata carry
``maze_grid``), a Minari ``D4RL/...`` id or an OGBench ``.npz`` (read with :mod:`sb3_icvf.collect.maze_loaders`),
or any file of 2-D positions first given ``--maze`` and ``--body`` (gymnasium-robotics' frame). The picture
is a 2-D histogram of all positions (log colour scale) over the walls; the table lists, per dataset, how
many free cells are visited, the fewest visits of a cell and the cells never visited: a dataset that never
visits a corridor cannot teach a value function about it.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

import numpy as np

from sb3_icvf.data.io import atomic_write, write_json


def load_positions(
    source: str, maze: str | None = None, body: str | None = None
) -> tuple[np.ndarray, Any, str]:
    """(positions (N, 2), MazeGrid, label) of one dataset; ValueError when its maze cannot be told."""
    from envs.maze import MazeGrid, maze_grid
    from sb3_icvf.collect.maze_loaders import OGBENCH_DATASETS, load_maze_dataset
    from sb3_icvf.data import PassiveDataset

    stem = Path(source).name.removesuffix(".npz").removesuffix("-val")
    if source.lower().startswith("d4rl/") or (source.endswith(".npz") and stem in OGBENCH_DATASETS):
        data = load_maze_dataset(source)  # an unknown D4RL/... name is an error listing the valid ones
    elif source.endswith(".npz"):
        data = PassiveDataset.from_npz(source, mmap=True)
    else:
        data = PassiveDataset.from_minari(Path(source) if os.path.isdir(source) else source)
    if maze is not None or body is not None:
        if maze is None or body is None:
            raise ValueError(
                "give both --maze and --body (or neither: the dataset's metadata names its maze)"
            )
        grid = maze_grid(maze, body)
    elif "maze_grid" in data.metadata:
        grid = MazeGrid.from_dict(data.metadata["maze_grid"])
    else:
        raise ValueError(f"{source}: its metadata has no maze_grid; give --maze and --body")
    if data.observations.ndim != 2 or data.observations.shape[1] < 2:
        raise ValueError(
            f"{source}: observations of shape {data.observations.shape} hold no (x, y) positions"
        )
    return np.asarray(data.observations[:, :2], dtype=np.float64), grid, grid.name or stem


def coverage(xy: np.ndarray, grid: Any) -> dict[str, Any]:
    """Visits per free cell: counts, the visited fraction, the fewest visits and the never-visited cells."""
    counts = grid.visit_counts(xy)
    unvisited = [tuple(int(v) for v in grid.free_cells[i]) for i in np.flatnonzero(counts == 0)]
    return {
        "positions": int(len(xy)),
        "in_free_cells": grid.free_fraction(xy),
        "cells_free": int(len(grid.free_cells)),
        "cells_visited": int(np.count_nonzero(counts)),
        "min_visits": int(counts.min()),
        "median_visits": float(np.median(counts)),
        "unvisited": unvisited,
        "counts": {f"{r},{c}": int(n) for (r, c), n in zip(grid.free_cell_list(), counts, strict=True)},
    }


def _extent(grid: Any) -> tuple[float, float, float, float]:
    """(left, right, bottom, top) world bounds of the whole map."""
    h, w = grid.shape
    s = grid.cell_size
    x0, y0 = grid.cell00_xy
    left, right = x0 - s / 2, x0 + (w - 0.5) * s
    ys = (y0 + grid.row_sign * (-0.5) * s, y0 + grid.row_sign * (h - 0.5) * s)
    return left, right, min(ys), max(ys)


def draw(xy: np.ndarray, grid: Any, path: str | os.PathLike, title: str, *, bins_per_cell: int = 12) -> Path:
    """Write the PNG: walls from ``grid.walls``, positions as a log-scaled 2-D histogram."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    left, right, bottom, top = _extent(grid)
    h, w = grid.shape
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * w, 0.75 + 0.55 * h), dpi=110)
    hist, xe, ye = np.histogram2d(
        xy[:, 0], xy[:, 1], bins=(w * bins_per_cell, h * bins_per_cell), range=((left, right), (bottom, top))
    )
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_equal(hist.T, 0), cmap="viridis", norm=LogNorm(vmin=1))
    walls = grid.walls.astype(float)
    ax.imshow(
        np.ma.masked_equal(walls, 0),
        extent=(left, right, bottom, top),
        origin="upper" if grid.row_sign < 0 else "lower",
        cmap="Greys",
        vmin=0,
        vmax=1.25,
        interpolation="nearest",
    )
    ax.set_xlim(left, right)
    ax.set_ylim(bottom, top)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    fig.colorbar(mesh, ax=ax, fraction=0.04, pad=0.02, label="positions per bin")
    fig.tight_layout()
    path = Path(path)
    with atomic_write(path) as f:
        fig.savefig(f, format="png")
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("datasets", nargs="+", help=".npz files, Minari ids or folders, D4RL/... ids")
    parser.add_argument("--out", default="results/maze/pictures", help="folder of the PNGs")
    parser.add_argument("--maze", default=None, help="maze of data without a maze_grid in its metadata")
    parser.add_argument("--body", default=None, help="point or ant, with --maze")
    parser.add_argument("--bins-per-cell", type=int, default=12)
    parser.add_argument("--json", default=None, help="also write the coverage table to this JSON file")
    args = parser.parse_args(argv)
    if args.bins_per_cell < 1:
        raise SystemExit(f"--bins-per-cell must be >= 1, got {args.bins_per_cell}")

    results: dict[str, dict] = {}
    for source in args.datasets:
        xy, grid, label = load_positions(source, args.maze, args.body)
        cov = coverage(xy, grid)
        name = Path(source.rstrip("/")).name.removesuffix(".npz")
        if not source.endswith(".npz") and not os.path.isdir(source):
            name = source.replace("/", "__")  # a Minari id: keep its namespace
        png_path = Path(args.out) / f"{name}.png"
        k = 2
        while str(png_path) in {r["png"] for r in results.values()}:
            png_path, k = Path(args.out) / f"{name}-{k}.png", k + 1
        title = f"{name}\n{cov['positions']} positions, {cov['cells_visited']}/{cov['cells_free']} free cells visited"
        png = draw(xy, grid, png_path, title, bins_per_cell=args.bins_per_cell)
        results[source] = {"png": str(png), "maze": label, **cov}

    print(f"{'dataset':<44} {'positions':>9} {'cells':>7} {'min':>6} {'median':>8}  unvisited")
    for source, r in results.items():
        cells = f"{r['cells_visited']}/{r['cells_free']}"
        print(
            f"{source:<44} {r['positions']:>9} {cells:>7} {r['min_visits']:>6} {r['median_visits']:>8.0f}  {r['unvisited'] or '-'}"
        )
    if args.json:
        write_json(args.json, results)
    return results


if __name__ == "__main__":
    main()
