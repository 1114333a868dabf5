"""Colours of the sweep world, derived from x-magical's palette exactly as the original derives them."""

from __future__ import annotations

import colorsys

RGB = tuple[int, int, int]
_FloatRGB = tuple[float, float, float]


def _lighten(rgb: _FloatRGB, times: float = 1.0) -> _FloatRGB:
    """A lighter shade: HLS lightness moved towards 1 by a factor 1.4**times."""
    h, lightness, s = colorsys.rgb_to_hls(*rgb)
    return colorsys.hls_to_rgb(h, 1 - (1 - lightness) / 1.4**times, s)


def _darken(rgb: _FloatRGB) -> _FloatRGB:
    """A darker shade: HLS lightness times 0.9."""
    h, lightness, s = colorsys.rgb_to_hls(*rgb)
    return colorsys.hls_to_rgb(h, max(0.0, lightness * 0.9), s)


def _to_uint8(rgb: _FloatRGB) -> RGB:
    """Float RGB in [0, 1] to 8-bit, rounding half to even like NumPy."""
    return tuple(int(round(c * 255)) for c in rgb)  # type: ignore[return-value]


def _hex(r: int, g: int, b: int) -> _FloatRGB:
    return (r / 255.0, g / 255.0, b / 255.0)


_GREY = _hex(162, 163, 175)
_BASE: dict[str, _FloatRGB] = {
    "red": _lighten(_hex(0xEE, 0x1F, 0x60), 1.7),
    "green": _lighten(_hex(0x85, 0x94, 0x38), 1.7),
    "blue": _lighten(_hex(0x3B, 0x7E, 0xA1), 1.7),
    "yellow": _lighten(_hex(0xFD, 0xB5, 0x15), 1.7),
}

#: Colour names a debris or the goal can take (the order matters for seeded draws).
COLOR_NAMES: tuple[str, ...] = ("red", "green", "blue", "yellow")

BACKGROUND: RGB = _to_uint8(_lighten(_GREY, 4))
ARENA_FILL: RGB = (255, 255, 255)
ARENA_OUTLINE: RGB = _to_uint8(_GREY)
ROBOT_FILL: RGB = _to_uint8(_GREY)
ROBOT_OUTLINE: RGB = _to_uint8(_darken(_GREY))
FINGER_INNER: RGB = _to_uint8(_lighten(_GREY, 4))
EYE: RGB = (255, 255, 255)
PUPIL: RGB = _to_uint8((0.1, 0.1, 0.1))

#: Per colour name: debris fill, debris outline (also a star's rim), goal fill, goal outline.
DEBRIS_FILL: dict[str, RGB] = {k: _to_uint8(v) for k, v in _BASE.items()}
DEBRIS_OUTLINE: dict[str, RGB] = {k: _to_uint8(_darken(v)) for k, v in _BASE.items()}
GOAL_FILL: dict[str, RGB] = {k: _to_uint8(_lighten(v, 2)) for k, v in _BASE.items()}
GOAL_OUTLINE: dict[str, RGB] = DEBRIS_FILL
