"""A small RGB canvas that writes PNG with the standard library alone (zlib and struct).

Enough for a map picture: filled rectangles, thick polylines, circles and
rings, filled polygons, and text in the built-in bitmap font.  No
anti-aliasing: every primitive covers whole pixels, clipped to the canvas.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Sequence

from ..errors import RenderError
from .glyphs import ADVANCE, glyph

__all__ = ["Canvas", "RGB", "png_bytes"]

RGB = tuple[int, int, int]
Point = tuple[float, float]


class Canvas:
    """``width`` x ``height`` pixels, row by row, three bytes each."""

    def __init__(self, width: int, height: int, background: RGB) -> None:
        if width <= 0 or height <= 0:
            raise RenderError(f"expected a canvas of at least 1 x 1 pixels, found {width} x {height}")
        self.width, self.height = width, height
        # One zeroed allocation, then the background row by row: ``bytearray * n`` that runs out of
        # memory makes CPython 3.11 print a SystemError of its own besides raising MemoryError.
        self.pixels = bytearray(width * height * 3)
        self.fill_rect(0, 0, width, height, background)

    def fill_rect(self, left: float, top: float, right: float, bottom: float, rgb: RGB) -> None:
        """Fill the pixels whose centres lie in the box (edges rounded to whole pixels)."""
        x0, x1 = max(0, round(left)), min(self.width, round(right))
        y0, y1 = max(0, round(top)), min(self.height, round(bottom))
        if x0 >= x1 or y0 >= y1:
            return
        span = bytes(rgb) * (x1 - x0)
        row = self.width * 3
        for y in range(y0, y1):
            start = y * row + x0 * 3
            self.pixels[start:start + len(span)] = span

    def outline_rect(self, left: float, top: float, right: float, bottom: float, rgb: RGB, width: int = 1) -> None:
        self.fill_rect(left, top, right, top + width, rgb)
        self.fill_rect(left, bottom - width, right, bottom, rgb)
        self.fill_rect(left, top, left + width, bottom, rgb)
        self.fill_rect(right - width, top, right, bottom, rgb)

    def polyline(self, points: Sequence[Point], rgb: RGB, width: int = 2) -> None:
        """A line ``width`` pixels thick through ``points``: a square brush stamped along each segment."""
        half = width / 2
        for (ax, ay), (bx, by) in zip(points, points[1:]):
            steps = max(1, math.ceil(max(abs(bx - ax), abs(by - ay))))
            for i in range(steps + 1):
                x, y = ax + (bx - ax) * i / steps, ay + (by - ay) * i / steps
                self.fill_rect(x - half, y - half, x + half, y + half, rgb)

    def disc(self, centre: Point, radius: float, rgb: RGB) -> None:
        self.ring(centre, radius, radius + 1, rgb)

    def ring(self, centre: Point, radius: float, width: float, rgb: RGB) -> None:
        """The pixels between ``radius - width`` and ``radius`` from ``centre``."""
        cx, cy = centre
        inner = max(0.0, radius - width)
        for y in range(max(0, math.floor(cy - radius)), min(self.height, math.ceil(cy + radius) + 1)):
            dy = y + 0.5 - cy
            if abs(dy) > radius:
                continue
            outer_x = math.sqrt(radius * radius - dy * dy)
            inner_x = math.sqrt(inner * inner - dy * dy) if abs(dy) < inner else 0.0
            if inner_x == 0.0:
                self.fill_rect(cx - outer_x, y, cx + outer_x, y + 1, rgb)
            else:
                self.fill_rect(cx - outer_x, y, cx - inner_x, y + 1, rgb)
                self.fill_rect(cx + inner_x, y, cx + outer_x, y + 1, rgb)

    def polygon(self, corners: Sequence[Point], rgb: RGB) -> None:
        """Fill a simple polygon, row by row (even-odd rule at pixel centres)."""
        ys = [y for _x, y in corners]
        edges = list(zip(corners, [*corners[1:], corners[0]]))
        for y in range(max(0, math.floor(min(ys))), min(self.height, math.ceil(max(ys)) + 1)):
            yc = y + 0.5
            xs = sorted(ax + (yc - ay) * (bx - ax) / (by - ay)
                        for (ax, ay), (bx, by) in edges if (ay <= yc < by) or (by <= yc < ay))
            for left, right in zip(xs[::2], xs[1::2]):
                self.fill_rect(left, y, right, y + 1, rgb)

    def text(self, left: float, top: float, text: str, rgb: RGB, scale: int = 1) -> None:
        """``text`` in the bitmap font, its top-left corner at (``left``, ``top``)."""
        for n, char in enumerate(text):
            x0 = left + n * ADVANCE * scale
            for cx, cy in glyph(char):
                self.fill_rect(x0 + cx * scale, top + cy * scale, x0 + (cx + 1) * scale, top + (cy + 1) * scale, rgb)

    def png(self) -> bytes:
        return png_bytes(self.width, self.height, self.pixels)


def png_bytes(width: int, height: int, rgb_rows: bytes | bytearray) -> bytes:
    """An 8-bit RGB PNG of ``rgb_rows`` (``width * 3`` bytes per row, top row first)."""
    row = width * 3
    packer = zlib.compressobj(6)
    parts = []
    for y in range(height):  # row by row, so that no second copy of the image is made
        parts.append(packer.compress(b"\x00"))  # filter: none
        parts.append(packer.compress(rgb_rows[y * row:(y + 1) * row]))  # a copied row: no buffer left exported
    parts.append(packer.flush())

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8 bits, truecolour, no interlace
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", b"".join(parts)) + chunk(b"IEND", b"")
