"""What a video frame says besides the scene: text overlay, scale bar and floor grid.

Everything here paints on an RGB frame (height, width, 3) uint8 in numpy after rendering,
so it costs no extra OpenGL pass (llvmpipe on CPU) and is drawn over the trails:

* :class:`BitmapFont`: a monospace glyph atlas rendered once with Pillow (a matplotlib
  dependency) from DejaVu Sans Mono (shipped with matplotlib); a line of text is then a
  numpy gather of glyph cells (~0.05 ms) instead of a FreeType call per frame (~3 ms).
* :func:`draw_text_box`: lines of text, each with its own colour, on a darkened box.
* :func:`nice_length`: 1, 2 or 5 times a power of ten, for the scale bar and the grid.
* :func:`draw_scale_bar`: a bar of a nice length in metres with its label.
* :func:`draw_floor_grid`: floor lines at a nice spacing that follows the zoom (at least
  GRID_MIN_PX pixels apart), painted only on floor-coloured pixels (robots, trails and
  markers stay on top). It replaces the arena's 1 m checker texture in videos, which turns
  to moire once a metre is a few pixels wide (evasion runs go out to ~200 m).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

import numpy as np

#: Overlay text size (pixels, font em) at 480 rows; scaled with the frame height.
FONT_PX_AT_480 = 14
#: Darkening of the pixels under a text box (0 black, 1 unchanged).
BOX_SHADE = 0.35
#: Grid lines at least this many pixels apart; scale bar this long at most.
GRID_MIN_PX = 40.0
SCALE_BAR_MAX_PX = 160.0
GRID_RGB = (205, 212, 220)
#: A pixel whose colour direction is this close (cosine) to the floor colour's is floor.
FLOOR_COS = 0.997


class BitmapFont:
    """Monospace glyph atlas: :meth:`render` gives a text line's coverage (h, w) in [0, 1]."""

    CHARSET = "".join(chr(c) for c in range(32, 127)) + "ρδγ×■−·→≤"

    def __init__(self, size_px: int) -> None:
        from matplotlib import font_manager
        from PIL import Image, ImageDraw, ImageFont

        path = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans Mono"))
        font = ImageFont.truetype(path, int(size_px))
        ascent, descent = font.getmetrics()
        self.cell_w = int(math.ceil(font.getlength("0")))
        self.height = ascent + descent
        cells = np.zeros((len(self.CHARSET), self.height, self.cell_w), dtype=np.float32)
        for i, ch in enumerate(self.CHARSET):
            im = Image.new("L", (self.cell_w, self.height), 0)
            ImageDraw.Draw(im).text((0, 0), ch, font=font, fill=255)
            cells[i] = np.asarray(im, dtype=np.float32) / 255.0
        self._cells = cells
        self._index = {ch: i for i, ch in enumerate(self.CHARSET)}

    def render(self, text: str) -> np.ndarray:
        """Coverage (height, cell_w * len(text)) of ``text`` (unknown characters: '?')."""
        q = self._index["?"]
        idx = [self._index.get(ch, q) for ch in text]
        if not idx:
            return np.zeros((self.height, 0), dtype=np.float32)
        return np.concatenate(self._cells[idx], axis=1)


@functools.cache
def font_for_height(height: int) -> BitmapFont:
    """The overlay font for frames ``height`` pixels high (cached)."""
    return BitmapFont(max(9, round(FONT_PX_AT_480 * height / 480)))


def _blend(img: np.ndarray, r0: int, c0: int, alpha: np.ndarray, rgb) -> None:
    """Paint colour ``rgb`` with coverage ``alpha`` (h, w) at (row r0, column c0), clipped.
    ``rgb``: one colour (3,), or one per row (h, 1, 3)."""
    h, w = alpha.shape
    H, W = img.shape[:2]
    r1, c1 = min(r0 + h, H), min(c0 + w, W)
    if r0 >= H or c0 >= W or r1 <= max(r0, 0) or c1 <= max(c0, 0):
        return
    a = alpha[max(0, -r0) : r1 - r0, max(0, -c0) : c1 - c0, None]
    region = img[max(r0, 0) : r1, max(c0, 0) : c1]
    col = np.asarray(rgb, dtype=np.float32)
    if col.ndim == 3:  # a colour per row: the rows kept by the clip
        col = col[max(0, -r0) : r1 - r0]
    region[:] = (region * (1.0 - a) + col * a + 0.5).astype(np.uint8)


def shade(img: np.ndarray, r0: int, c0: int, r1: int, c1: int, factor: float = BOX_SHADE):
    """Darken img[r0:r1, c0:c1] (clipped to the frame) by ``factor``."""
    H, W = img.shape[:2]
    r0, r1, c0, c1 = max(r0, 0), min(r1, H), max(c0, 0), min(c1, W)
    if r1 > r0 and c1 > c0:
        img[r0:r1, c0:c1] = (img[r0:r1, c0:c1] * factor).astype(np.uint8)


def draw_text_box(
    img: np.ndarray,
    lines: Sequence[tuple[str, Sequence[int]]],
    corner: str = "top-left",
    margin: int = 6,
    pad: int = 4,
) -> tuple[int, int, int, int]:
    """Draw ``lines`` ((text, rgb) pairs) on a darkened box in a corner ("top-left",
    "top-right", "bottom-left", "bottom-right"); returns the box (row0, col0, row1, col1)."""
    font = font_for_height(img.shape[0])
    rendered = [(font.render(text), rgb) for text, rgb in lines]
    width = max((a.shape[1] for a, _ in rendered), default=0) + 2 * pad
    height = len(rendered) * font.height + 2 * pad
    H, W = img.shape[:2]
    r0 = margin if corner.startswith("top") else H - margin - height
    c0 = margin if corner.endswith("left") else W - margin - width
    shade(img, r0, c0, r0 + height, c0 + width)
    if rendered:  # all lines as one coverage image with a colour per row: one blend
        alpha = np.zeros((len(rendered) * font.height, width - 2 * pad), dtype=np.float32)
        rgb = np.zeros((alpha.shape[0], 1, 3), dtype=np.float32)
        for k, (a, col) in enumerate(rendered):
            alpha[k * font.height : (k + 1) * font.height, : a.shape[1]] = a
            rgb[k * font.height : (k + 1) * font.height] = col
        _blend(img, r0 + pad, c0 + pad, alpha, rgb)
    return r0, c0, r0 + height, c0 + width


def nice_length(x: float) -> float:
    """The largest of 1, 2, 5 times a power of ten that is <= x (x > 0)."""
    if not x > 0 or not math.isfinite(x):
        return float("nan")
    e = math.floor(math.log10(x))
    for m in (10.0, 5.0, 2.0, 1.0):
        if m * 10.0**e <= x * (1 + 1e-12):
            return m * 10.0**e
    return 10.0**e


def nice_at_least(x: float) -> float:
    """The smallest of 1, 2, 5 times a power of ten that is >= x (x > 0)."""
    if not x > 0 or not math.isfinite(x):
        return float("nan")
    e = math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10.0**e >= x * (1 - 1e-12):
            return m * 10.0**e
    return 10.0 ** (e + 1)


def format_length(m: float) -> str:
    return f"{m:g} m" if m >= 1 else f"{m * 100:g} cm"


def draw_scale_bar(img: np.ndarray, px_per_m: float, margin: int = 8) -> float | None:
    """A white bar of a nice length (<= SCALE_BAR_MAX_PX pixels) at the bottom left, with
    its length written above it. Returns the length (m), or None when the scale is unknown."""
    if not (px_per_m > 0 and math.isfinite(px_per_m)):
        return None
    length = nice_length(SCALE_BAR_MAX_PX / px_per_m)
    px = int(round(length * px_per_m))
    font = font_for_height(img.shape[0])
    label = font.render(f"{format_length(length)}")
    H = img.shape[0]
    bar_h = max(3, H // 160)
    top = H - margin - bar_h
    shade(img, top - font.height - 6, margin - 4, H - margin + 4,
          margin + max(px, label.shape[1]) + 4)  # fmt: skip
    img[top : top + bar_h, margin : margin + px] = 255
    img[top - 3 : top + bar_h, margin : margin + 2] = 255  # end ticks
    img[top - 3 : top + bar_h, margin + px - 2 : margin + px] = 255
    _blend(img, top - font.height - 2, margin, label, (255, 255, 255))
    return length


def grid_spacing(px_per_m: float) -> float:
    """Grid spacing (m): the smallest nice length at least GRID_MIN_PX pixels long."""
    return nice_at_least(GRID_MIN_PX / px_per_m)


def floor_mask(pixels: np.ndarray, floor_rgb: Sequence[int]) -> np.ndarray:
    """Which ``pixels`` (..., 3) show the floor: the direction of their RGB vector within
    FLOOR_COS of the floor colour's and not too dark, whatever the shading (the lights vary
    across the floor), so robots, trails and markers are left alone."""
    x = pixels.astype(np.float32)
    f = np.asarray(floor_rgb, dtype=np.float32)
    norm = np.sqrt((x * x).sum(axis=-1))
    cos = (x @ f) / (norm * float(np.linalg.norm(f)) + 1e-6)
    return (cos >= FLOOR_COS) & (norm >= 0.4 * float(np.linalg.norm(f)))


def _paint_floor(img: np.ndarray, rows: np.ndarray, cols: np.ndarray, floor_rgb) -> None:
    """Paint GRID_RGB at the pixels (rows, cols) that show the floor."""
    if not len(rows):
        return
    keep = floor_mask(img[rows, cols], floor_rgb)
    img[rows[keep], cols[keep]] = GRID_RGB


def _polyline_pixels(uv: np.ndarray, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of a one-pixel polyline through the pixel points uv (k, 2), sampled
    every half pixel, inside the frame."""
    a, b = uv[:-1], uv[1:]
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    H, W = shape[:2]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    ok &= (hi[:, 0] >= 0) & (lo[:, 0] < W) & (hi[:, 1] >= 0) & (lo[:, 1] < H)  # cull off-frame
    a, b = a[ok], b[ok]
    if not len(a):
        return np.zeros(0, int), np.zeros(0, int)
    n = np.minimum(np.ceil(2.0 * np.hypot(*(b - a).T)).astype(int) + 1, 4 * sum(shape[:2]))
    seg = np.repeat(np.arange(len(a)), n)
    start = np.repeat(np.cumsum(n) - n, n)
    frac = (np.arange(int(n.sum())) - start) / np.maximum(np.repeat(n, n) - 1, 1)
    pts = a[seg] + frac[:, None] * (b - a)[seg]
    u, v = np.floor(pts[:, 0]).astype(int), np.floor(pts[:, 1]).astype(int)
    inside = (u >= 0) & (u < shape[1]) & (v >= 0) & (v < shape[0])
    return v[inside], u[inside]


def draw_floor_grid(
    img: np.ndarray,
    project: Callable[[np.ndarray], np.ndarray],
    center_xy: Sequence[float],
    half_extent_m: float,
    spacing_m: float,
    floor_rgb: Sequence[int],
    top_down: bool = False,
    segments: int = 24,
) -> int:
    """Floor lines x = k s and y = k s (s = ``spacing_m``) within ``half_extent_m`` of
    ``center_xy``, projected with ``project`` (world (k, 3) m -> pixels (k, 2)), painted
    only where the frame shows the floor. ``top_down``: the view looks straight down with
    world x along the image's columns, so the lines are whole image columns and rows (fast
    path). Returns the number of lines drawn."""
    cx, cy = float(center_xy[0]), float(center_xy[1])
    ks_x = np.arange(math.ceil((cx - half_extent_m) / spacing_m),
                     math.floor((cx + half_extent_m) / spacing_m) + 1)  # fmt: skip
    ks_y = np.arange(math.ceil((cy - half_extent_m) / spacing_m),
                     math.floor((cy + half_extent_m) / spacing_m) + 1)  # fmt: skip
    if len(ks_x) + len(ks_y) > 400:  # a degenerate view: nothing sensible to draw
        return 0
    H, W = img.shape[:2]
    if top_down:
        xs = np.column_stack([ks_x * spacing_m, np.full(len(ks_x), cy), np.zeros(len(ks_x))])
        ys = np.column_stack([np.full(len(ks_y), cx), ks_y * spacing_m, np.zeros(len(ks_y))])
        cols = np.floor(project(xs)[:, 0])
        rows = np.floor(project(ys)[:, 1])
        cols = cols[np.isfinite(cols) & (cols >= 0) & (cols < W)].astype(int)
        rows = rows[np.isfinite(rows) & (rows >= 0) & (rows < H)].astype(int)
        # whole columns and rows, gathered and written back along one axis; both masks
        # read the frame before either is painted (a crossing is floor in both or neither)
        sub_c, sub_r = img[:, cols], img[rows, :]
        keep_c, keep_r = floor_mask(sub_c, floor_rgb), floor_mask(sub_r, floor_rgb)
        sub_c[keep_c] = GRID_RGB
        sub_r[keep_r] = GRID_RGB
        img[:, cols] = sub_c
        img[rows, :] = sub_r
        return len(cols) + len(rows)
    # every line in one polyline, NaN rows between lines (segments touching NaN are dropped)
    s = np.linspace(-half_extent_m, half_extent_m, segments + 1)
    nan = np.full((1, 3), np.nan)
    lines = [
        np.column_stack([np.full_like(s, x), cy + s, np.zeros_like(s)]) for x in ks_x * spacing_m
    ]
    lines += [
        np.column_stack([cx + s, np.full_like(s, y), np.zeros_like(s)]) for y in ks_y * spacing_m
    ]
    if lines:
        pts = np.concatenate([np.vstack([ln, nan]) for ln in lines])
        r, c = _polyline_pixels(project(pts), img.shape)
        _paint_floor(img, r, c, floor_rgb)
    return len(ks_x) + len(ks_y)
