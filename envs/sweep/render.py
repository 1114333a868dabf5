"""Headless rasteriser for the sweep world: a pure function from a frozen scene to an RGB image.

The world describes itself as a `Scene`: polygons in their owners' frames with their colours (a
`Geometry`, fixed for an episode) and, per frame, one pose per polygon. `render_scene` turns it into an
`(H, W, 3)` uint8 frame with OpenCV's polygon filler, so no display, pygame or OpenGL is involved. At
384 x 384 (the original's native size) it draws as the original does: no anti-aliasing,
integer-rounded vertices, 2 px outlines. Frames under 128 px are drawn at a power-of-two multiple of
their size (at least 128 px) and area-averaged down, which looks like the paper's frames (384 px
renders resized to 64 px) rather than like a coarse aliased drawing.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from envs.sweep import style

Pose = tuple[float, float, float]
"""(x, y, angle) of a frame in world coordinates."""

VIEW_MODES = ("allo", "ego")
#: The original renders 384 x 384 frames.
NATIVE_SIZE = 384
#: Camera zoom-out: the allocentric view shows the arena plus 2% on each side.
ZOOM_OUT = 1.02
#: Where the egocentric camera puts the robot, as a fraction of (width, height) from the bottom left.
EGO_TARGET = (0.5, 0.15)
#: Frames smaller than this are drawn at a power-of-two multiple of their size, then area-averaged.
MIN_DRAW_SIZE = 128
#: Outline width at the native size; other sizes scale it (at least 1 px where drawn).
OUTLINE_PX = 2


class Part(NamedTuple):
    """One filled polygon: vertices (read-only (N, 2) array) in its owner's frame, fill, optional outline."""

    vertices: np.ndarray
    fill: style.RGB
    outline: style.RGB | None = None


@dataclass(frozen=True, eq=False)
class Geometry:
    """The polygons of a layer in drawing order; built once per episode, compared by identity."""

    parts: tuple[Part, ...]

    @functools.cached_property
    def stacked(
        self,
    ) -> tuple[np.ndarray, tuple[tuple[int, int, bool, style.RGB, style.RGB | None], ...]]:
        """All vertices as one (V, 3P) block row matrix (vertex v of part p holds [x, y, 1] in columns
        3p..3p+2, zeros elsewhere), so one GEMM transforms every vertex by its own part's pose; per part
        (start, end, convex, fill, outline)."""
        counts = [len(p.vertices) for p in self.parts]
        ends = np.cumsum(counts, dtype=np.int64).tolist()
        convex = [bool(cv2.isContourConvex(p.vertices.astype(np.float32))) for p in self.parts]
        fills = [p.fill for p in self.parts]
        outlines = [p.outline for p in self.parts]
        spans = tuple(zip([0, *ends[:-1]], ends, convex, fills, outlines, strict=True))
        verts = np.concatenate([p.vertices for p in self.parts]) if self.parts else np.zeros((0, 2))
        owner = np.repeat(np.arange(len(counts)), counts)
        blocks = np.zeros((len(verts), 3 * len(counts)))
        rows = np.arange(len(verts))
        blocks[rows, 3 * owner] = verts[:, 0]
        blocks[rows, 3 * owner + 1] = verts[:, 1]
        blocks[rows, 3 * owner + 2] = 1.0
        blocks.setflags(write=False)
        return blocks, spans


@dataclass(frozen=True, eq=False)
class Layer:
    """A geometry placed in the world: `poses[i]` is the (x, y, angle) of part i's frame."""

    geometry: Geometry
    poses: np.ndarray

    @classmethod
    def of(cls, geometry: Geometry, poses: Sequence[Pose]) -> Layer:
        """A layer with a read-only copy of `poses`."""
        arr = np.array(poses, dtype=np.float64).reshape(-1, 3)
        if len(arr) != len(geometry.parts):
            raise ValueError(f"{len(arr)} poses for {len(geometry.parts)} parts")
        arr.setflags(write=False)
        return cls(geometry, arr)


@dataclass(frozen=True, eq=False)
class Scene:
    """A frozen snapshot of everything visible: a static background, the moving foreground, the camera.

    The background (arena floor, goal zone) never moves during an episode; reusing the same `Layer`
    object between frames lets its rasterised image be cached. `camera` is the robot's pose, which the
    egocentric view follows; `arena_size` is the arena's half-width.
    """

    background: Layer
    foreground: Layer
    camera: Pose
    arena_size: float = 1.1


def check_size(size: int | tuple[int, int]) -> tuple[int, int]:
    """`size` as (height, width) of positive ints, else a ValueError."""
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        h = w = int(size)
    else:
        try:
            h, w = (int(v) for v in size)  # type: ignore[union-attr]
        except (TypeError, ValueError):
            raise ValueError(f"render size must be an int or a (height, width) pair, got {size!r}") from None
    if h <= 0 or w <= 0:
        raise ValueError(f"render size must be positive, got {size!r}")
    return h, w


def _draw_scale(h: int, w: int) -> int:
    """Supersampling factor: 1 from MIN_DRAW_SIZE px up, else the smallest power of two reaching it."""
    k = 1
    while min(h, w) * k < MIN_DRAW_SIZE:
        k *= 2
    return k


@functools.lru_cache(maxsize=32)
def _allo_camera(arena_size: float, h: int, w: int) -> np.ndarray:
    """2 x 3 affine map from world (y up) to pixel (row down) coordinates showing the whole arena."""
    half = arena_size * ZOOM_OUT
    sx, sy = w / (2 * half), h / (2 * half)
    cam = np.array([[sx, 0.0, half * sx], [0.0, -sy, h - half * sy]])
    cam.setflags(write=False)
    return cam


def _ego_camera(arena_size: float, camera: Pose, h: int, w: int) -> np.ndarray:
    """2 x 3 affine map that rotates the world by -angle about `camera` and puts it at EGO_TARGET."""
    half = arena_size * ZOOM_OUT
    sx, sy = w / (2 * half), h / (2 * half)
    cx, cy, a = camera
    c, s = math.cos(a), math.sin(a)
    ox = EGO_TARGET[0] * 2 * half - (c * cx + s * cy)
    oy = EGO_TARGET[1] * 2 * half - (-s * cx + c * cy)
    return np.array([[sx * c, sx * s, sx * ox], [sy * s, -sy * c, h - sy * oy]])


def _mixer(cam: np.ndarray) -> np.ndarray:
    """6 x 5 matrix taking a part's [cos, sin, x, y, 1] to its pixel transform rows [a, b, tx, c, d, ty]."""
    (l00, l01, t0), (l10, l11, t1) = cam.tolist()
    return np.array(
        [
            [l00, l01, 0.0, 0.0, 0.0],
            [l01, -l00, 0.0, 0.0, 0.0],
            [0.0, 0.0, l00, l01, t0],
            [l10, l11, 0.0, 0.0, 0.0],
            [l11, -l10, 0.0, 0.0, 0.0],
            [0.0, 0.0, l10, l11, t1],
        ]
    )


@functools.lru_cache(maxsize=32)
def _allo_mixer(arena_size: float, h: int, w: int) -> np.ndarray:
    mix = _mixer(_allo_camera(arena_size, h, w))
    mix.setflags(write=False)
    return mix


def _draw(img: np.ndarray, layer: Layer, mix: np.ndarray, thickness: int) -> None:
    """Rasterise `layer` in order onto `img` (in place); `mix` is the camera as from `_mixer`."""
    _PartDrawer(layer.geometry, thickness).draw(img, mix, layer.poses)


class _PartDrawer:
    """Rasterises one geometry, frame after frame, with its work buffers and per-part point views made once.

    All vertices are transformed in two small GEMMs: per part [cos, sin, x, y, 1] -> its 2 x 3 pixel
    transform (pose, then camera), then the block row matrix of `Geometry.stacked` picks each vertex's own
    part's transform (no gather, no batch of 1 x 3 products). The rounded points land in one int32 buffer
    whose per-part slices are views taken once, so a frame costs the GEMMs and one OpenCV call per polygon.
    """

    def __init__(self, geometry: Geometry, thickness: int) -> None:
        self.blocks, spans = geometry.stacked
        self.n = len(geometry.parts)  # one pose per part
        self.feats = np.ones((self.n, 5))  # column 4 stays 1
        self.points = np.empty((len(self.blocks), 2), dtype=np.int32)
        self.parts = [(self.points[a:b], convex, fill, outline) for a, b, convex, fill, outline in spans]
        # A `thickness`-px band on the +x / +y side of each edge, as pygame draws its 2 px lines.
        self.shifts = [(k, 0) for k in range(1, thickness)] + [(0, k) for k in range(1, thickness)]

    def set_poses(self, poses: np.ndarray, first: int = 0) -> None:
        """Rows `first:` of the per-part features from (x, y, angle) `poses`."""
        feats = self.feats[first:first + len(poses)]
        np.cos(poses[:, 2], out=feats[:, 0])
        np.sin(poses[:, 2], out=feats[:, 1])
        feats[:, 2:4] = poses[:, :2]

    def draw(self, img: np.ndarray, mix: np.ndarray, poses: np.ndarray | None = None, first: int = 0) -> None:
        """Rasterise onto `img` (in place); `poses` (if given) replace the features' rows from `first` on."""
        if not self.parts:
            return
        if poses is not None:
            self.set_poses(poses, first)
        n = self.n
        per_part = (self.feats @ mix.T).reshape(n, 2, 3).transpose(0, 2, 1).reshape(3 * n, 2)  # [x; y; 1] rows
        np.rint(self.blocks @ per_part, out=self.points, casting="unsafe")  # (V, 2) pixels
        for pts, convex, fill, outline in self.parts:
            if convex:
                cv2.fillConvexPoly(img, pts, fill)
            else:
                cv2.fillPoly(img, [pts], fill)
            if outline is not None:
                cv2.polylines(img, [pts], True, outline, 1)
                for shift in self.shifts:
                    cv2.polylines(img, [pts + shift], True, outline, 1)


@functools.lru_cache(maxsize=16)
def _blank(h: int, w: int) -> np.ndarray:
    """A read-only frame of background colour."""
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[:] = style.BACKGROUND
    img.setflags(write=False)
    return img


@functools.lru_cache(maxsize=16)
def _joined(first: Geometry, second: Geometry) -> Geometry:
    """`first`'s parts then `second`'s, as one geometry (cached per pair of geometry objects)."""
    return Geometry(first.parts + second.parts)


@functools.lru_cache(maxsize=16)
def _static_image(background: Layer, arena_size: float, h: int, w: int, thickness: int) -> np.ndarray:
    """The background layer drawn allocentrically on a blank frame (read-only; cached per layer object)."""
    img = _blank(h, w).copy()
    _draw(img, background, _allo_mixer(arena_size, h, w), thickness)
    img.setflags(write=False)
    return img


class FrameRenderer:
    """Draws frames of one episode's world at a fixed size and view; what is fixed is computed once.

    `FrameRenderer(scene.background, scene.foreground.geometry, arena_size, size, view)(poses, camera)` is
    `render_scene` for a scene with those foreground poses and camera, without rebuilding the scene or
    re-deriving the camera, the supersampling factor and the cached background per frame.
    """

    def __init__(
        self,
        background: Layer,
        foreground: Geometry,
        arena_size: float = 1.1,
        size: int | tuple[int, int] = 64,
        view: str = "allo",
    ) -> None:
        self.h, self.w = check_size(size)
        if view not in VIEW_MODES:
            raise ValueError(f"unknown view {view!r}; valid: {', '.join(VIEW_MODES)}")
        self.view, self.arena_size = view, arena_size
        self.k = _draw_scale(self.h, self.w)
        self.dh, self.dw = self.h * self.k, self.w * self.k
        self.thickness = max(1, round(OUTLINE_PX * min(self.dh, self.dw) / NATIVE_SIZE))
        self.foreground = foreground
        if view == "allo":
            self._static = _static_image(background, arena_size, self.dh, self.dw, self.thickness)
            self._mix = _allo_mixer(arena_size, self.dh, self.dw)
            self._drawer = _PartDrawer(foreground, self.thickness)
            self._first = 0
        else:  # everything moves on screen: both layers are drawn as one batch (the background's poses set once)
            self._blank = _blank(self.dh, self.dw)
            self._first = len(background.poses)
            self._drawer = _PartDrawer(_joined(background.geometry, foreground), self.thickness)
            self._drawer.set_poses(background.poses)
        # The halvings down to the requested size (exact 2 x 2 box averages: OpenCV's fast path).
        self._halvings = []
        k = self.k
        while k > 1:
            k //= 2
            self._halvings.append((self.w * k, self.h * k))

    def __call__(self, poses: np.ndarray, camera: Pose) -> np.ndarray:
        """The `(H, W, 3)` uint8 RGB frame for foreground `poses` ((P, 3) array) and the robot's pose `camera`."""
        if self.view == "allo":
            img = self._static.copy()
            self._drawer.draw(img, self._mix, poses)
        else:
            img = self._blank.copy()
            self._drawer.draw(img, _mixer(_ego_camera(self.arena_size, camera, self.dh, self.dw)), poses, self._first)
        for size in self._halvings:
            img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        return img


def render_scene(scene: Scene, size: int | tuple[int, int] = 64, view: str = "allo") -> np.ndarray:
    """Draw `scene` as an `(H, W, 3)` uint8 RGB frame; `size` is an int or (height, width).

    `view="allo"` shows the whole arena; `view="ego"` follows and rotates with the robot (its heading
    points up, the robot sits at 15% of the height from the bottom, the viewport is as wide as the
    allocentric one).
    """
    renderer = FrameRenderer(scene.background, scene.foreground.geometry, scene.arena_size, size, view)
    return renderer(scene.foreground.poses, scene.camera)
