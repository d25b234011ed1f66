"""Pure viewport maths: display (canvas) <-> image coordinates of one pane.

Both coordinate systems use the corner convention: a canvas pixel (column j, row i) covers
[j, j + 1) x [i, i + 1) and its centre is (j + 0.5, i + 0.5). A pane shows its image at
``zoom`` display pixels per image pixel, with the image point ``(ox, oy)`` at the pane's
top-left corner. A mouse event on canvas pixel (j, i) means the image point under that pixel's
centre, so a click at zoom z is exact to 1 / (2 z) image pixels.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

ZOOM_STEP = math.sqrt(2.0)
MIN_ZOOM = 1.0 / 64
MAX_ZOOM = 64.0


@dataclass(frozen=True)
class Rect:
    """A rectangle of the canvas in pixels: left, top, width, height."""

    x: int
    y: int
    w: int
    h: int

    def contains(self, px: float, py: float) -> bool:
        return self.x <= px < self.x + self.w and self.y <= py < self.y + self.h


@dataclass(frozen=True)
class View:
    """One pane's view of an image of ``size`` = (W, H) pixels inside canvas rectangle ``rect``."""

    rect: Rect
    size: tuple[int, int]
    zoom: float
    ox: float
    oy: float

    def to_display(self, x: float, y: float) -> tuple[float, float]:
        """Image point (corner convention) -> continuous canvas coordinates."""
        return self.rect.x + (x - self.ox) * self.zoom, self.rect.y + (y - self.oy) * self.zoom

    def to_image(self, dx: float, dy: float) -> tuple[float, float]:
        """Continuous canvas coordinates -> image point (inverse of :meth:`to_display`)."""
        return self.ox + (dx - self.rect.x) / self.zoom, self.oy + (dy - self.rect.y) / self.zoom

    def pixel_to_image(self, j: int, i: int) -> tuple[float, float]:
        """The image point under the centre of canvas pixel (column j, row i): what a click there means."""
        return self.to_image(j + 0.5, i + 0.5)

    def image_to_pixel(self, x: float, y: float) -> tuple[int, int]:
        """The canvas pixel (column, row) that shows image point (x, y)."""
        dx, dy = self.to_display(x, y)
        return int(math.floor(dx)), int(math.floor(dy))

    def in_image(self, x: float, y: float) -> bool:
        return 0.0 <= x <= self.size[0] and 0.0 <= y <= self.size[1]


def fit(rect: Rect, size: tuple[int, int]) -> View:
    """The whole image, as large as fits, centred in ``rect``."""
    W, H = size
    z = min(rect.w / W, rect.h / H)
    return View(rect=rect, size=size, zoom=z, ox=(W - rect.w / z) / 2, oy=(H - rect.h / z) / 2)


def zoom_about(view: View, factor: float, dx: float, dy: float) -> View:
    """Zoom by ``factor`` keeping the image point under canvas point (dx, dy) fixed; the zoom
    is kept within [MIN_ZOOM, MAX_ZOOM]."""
    z = min(max(view.zoom * factor, MIN_ZOOM), MAX_ZOOM)
    x, y = view.to_image(dx, dy)
    return clamp(replace(view, zoom=z, ox=x - (dx - view.rect.x) / z, oy=y - (dy - view.rect.y) / z))


def set_zoom(view: View, zoom: float, dx: float, dy: float) -> View:
    """Set the zoom to ``zoom`` about canvas point (dx, dy)."""
    return zoom_about(view, zoom / view.zoom, dx, dy)


def pan(view: View, ddx: float, ddy: float) -> View:
    """Move the content by (ddx, ddy) canvas pixels (positive: the image moves right/down)."""
    return clamp(replace(view, ox=view.ox - ddx / view.zoom, oy=view.oy - ddy / view.zoom))


def clamp(view: View) -> View:
    """Keep at least a quarter of the pane (or the whole image, if smaller) covered by the image."""
    W, H = view.size
    vw, vh = view.rect.w / view.zoom, view.rect.h / view.zoom

    def lim(o: float, extent: float, visible: float) -> float:
        margin = min(extent, visible) * 0.25
        lo, hi = margin - visible, extent - margin
        if visible >= extent:  # the image fits: keep it inside the pane
            lo, hi = extent - visible, 0.0
        return min(max(o, lo), hi)

    return replace(view, ox=lim(view.ox, W, vw), oy=lim(view.oy, H, vh))


def pyramid_level(scales: list[tuple[float, float]], zoom: float) -> int:
    """Index of the coarsest pyramid level still at least as detailed as the display.

    ``scales[k]`` = (sx, sy) = level-k pixels per original pixel, level 0 = (1, 1), decreasing."""
    best = 0
    for k, (sx, sy) in enumerate(scales):
        if min(sx, sy) >= zoom * 0.999:
            best = k
    return best


def warp_matrix(view: View, scale: tuple[float, float]) -> np.ndarray:
    """2 x 3 inverse map for ``cv2.warpAffine(..., flags=WARP_INVERSE_MAP)`` that renders
    ``view`` into a pane-sized image from a pyramid level of ``scale`` = (sx, sy).

    OpenCV samples at pixel-centre coordinates: pane pixel j (centre j + 0.5 in corner
    convention) shows original x = ox + (j + 0.5) / zoom, i.e. level pixel centre
    x * sx - 0.5."""
    sx, sy = scale
    z = view.zoom
    return np.array([
        [sx / z, 0.0, view.ox * sx + 0.5 * sx / z - 0.5],
        [0.0, sy / z, view.oy * sy + 0.5 * sy / z - 0.5],
    ])


def split_canvas(width: int, height: int, *, status_h: int, gap: int = 4) -> tuple[Rect, Rect, Rect]:
    """The canvas layout: pane A left, pane B right, a status strip below both."""
    pw = (width - gap) // 2
    ph = height - status_h
    return Rect(0, 0, pw, ph), Rect(pw + gap, 0, width - pw - gap, ph), Rect(0, ph, width, status_h)
