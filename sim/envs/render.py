"""Pictures of a room with its robots: an RGB array and a text frame (numpy only).

=================== ==========================================================
what                drawn as
=================== ==========================================================
the room's light    its lamps without the orientation factor (the light where
                    the sensor would face each lamp) and the ambient level:
                    dark blue (none) to yellow (the brightest); text: `` .:-=+*#%@``
walls               grey border (text: ``|`` and ``-``)
capture zone        white circle around the target (text: ``'``)
lamps               red cross: the target; orange: decoys (text: ``T``, ``D``)
robots              white discs of the body's radius with a black heading line,
                    their paths as thin lines (text: ``>^<v`` by heading, ``.`` path)
=================== ==========================================================

:func:`view` fixes the part of the plane shown (the arena, or the lamps and
starts with a margin on an open plane); robots outside it are drawn at its edge.
"""

import math

import numpy as np

from minitaxis.robot import BODY_RADIUS_M

__all__ = ["view", "rgb", "ansi", "frame", "SIZE_PX"]

SIZE_PX = 400  # the longer side of an RGB frame
MARGIN_M = 1.5  # around the lamps and starts on an open plane
_SHADES = " .:-=+*#%@"
_COLS, _ROWS = 64, 28  # text frame (characters are about twice as tall as wide)
_LOW = np.array([20.0, 24.0, 70.0])
_MID = np.array([180.0, 60.0, 80.0])
_HIGH = np.array([250.0, 230.0, 90.0])


def view(room, points=()):
    """``(xmin, ymin, xmax, ymax)`` shown: the arena, or the lamps, the capture zone and
    ``points`` (start positions) with :data:`MARGIN_M` around them."""
    if room.arena is not None:
        return tuple(room.arena)
    xs = [lamp.x for lamp in room.lamps] + [p[0] for p in points]
    ys = [lamp.y for lamp in room.lamps] + [p[1] for p in points]
    rc = room.capture_radius
    return (min(xs + [room.peak[0] - rc]) - MARGIN_M, min(ys + [room.peak[1] - rc]) - MARGIN_M,
            max(xs + [room.peak[0] + rc]) + MARGIN_M, max(ys + [room.peak[1] + rc]) + MARGIN_M)


def _light(room, xs, ys):
    """The room's light at the grid points (no orientation factor, no noise)."""
    out = np.full(np.broadcast(xs, ys).shape, room.sensor_model.offset, dtype=np.float64)
    one, zero = np.ones(out.shape), np.zeros(out.shape)
    for lamp in room.lamps:
        out += lamp.field(False).sample_many(xs + zero, ys + zero, one, zero, None)
    return out


def _grid(bounds, cols, rows):
    x0, y0, x1, y1 = bounds
    xs = x0 + (np.arange(cols) + 0.5) * (x1 - x0) / cols
    ys = y1 - (np.arange(rows) + 0.5) * (y1 - y0) / rows  # row 0 at the top
    return np.meshgrid(xs, ys)


def _shape(bounds):
    x0, y0, x1, y1 = bounds
    scale = SIZE_PX / max(x1 - x0, y1 - y0)
    return max(1, int(round((x1 - x0) * scale))), max(1, int(round((y1 - y0) * scale))), scale


def _background(room, bounds):
    cols, rows, _ = _shape(bounds)
    light = _light(room, *_grid(bounds, cols, rows))
    top = light.max()
    u = (light - light.min()) / (top - light.min()) if top > light.min() else light * 0.0
    u = u[..., None]
    img = np.where(u < 0.5, _LOW + (_MID - _LOW) * (2 * u), _MID + (_HIGH - _MID) * (2 * u - 1))
    return img


class _Canvas:
    def __init__(self, img, bounds):
        self.img = img
        self.rows, self.cols = img.shape[:2]
        x0, y0, x1, y1 = bounds
        self.x0, self.y1 = x0, y1
        self.sx = self.cols / (x1 - x0)
        self.sy = self.rows / (y1 - y0)
        self.r, self.c = np.mgrid[0:self.rows, 0:self.cols]

    def px(self, x, y):
        c = min(max((x - self.x0) * self.sx, 0.0), self.cols - 1.0)
        r = min(max((self.y1 - y) * self.sy, 0.0), self.rows - 1.0)
        return r, c

    def disc(self, x, y, radius_m, color, ring=None):
        r, c = self.px(x, y)
        d = np.hypot((self.r - r) / self.sy, (self.c - c) / self.sx)
        mask = d <= radius_m if ring is None else np.abs(d - radius_m) <= ring
        self.img[mask] = color

    def line(self, xa, ya, xb, yb, color, width=1):
        ra, ca = self.px(xa, ya)
        rb, cb = self.px(xb, yb)
        n = int(max(abs(rb - ra), abs(cb - ca))) + 1
        t = np.linspace(0.0, 1.0, n + 1)
        rr = np.clip(np.rint(ra + (rb - ra) * t).astype(int), 0, self.rows - 1)
        cc = np.clip(np.rint(ca + (cb - ca) * t).astype(int), 0, self.cols - 1)
        for dr in range(-(width // 2), width // 2 + 1):
            for dc in range(-(width // 2), width // 2 + 1):
                self.img[np.clip(rr + dr, 0, self.rows - 1), np.clip(cc + dc, 0, self.cols - 1)] \
                    = color


def rgb(room, robots, bounds, cache=None):
    """An RGB frame (``uint8``, rows x cols x 3) of ``room`` with ``robots``: a list of
    ``(x, y, heading_rad, trail)``, ``trail`` a list of ``(x, y)``. ``cache``: a dict that
    keeps the light's picture between frames."""
    key = (id(room), tuple(bounds))
    base = None if cache is None else cache.get(key)
    if base is None:
        base = _background(room, bounds)
        if cache is not None:
            cache.clear()
            cache[key] = base
    cv = _Canvas(base.copy(), bounds)
    if room.arena is not None:
        x0, y0, x1, y1 = room.arena
        grey = (150.0, 150.0, 150.0)
        for a, b in (((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)),
                     ((x0, y1), (x0, y0))):
            cv.line(a[0], a[1], b[0], b[1], grey, width=3)
    cv.disc(room.peak[0], room.peak[1], room.capture_radius, (255.0, 255.0, 255.0),
            ring=1.0 / cv.sx)
    arm = 0.25
    for lamp in room.lamps:
        color = (230.0, 40.0, 40.0) if lamp is room.target else (250.0, 150.0, 30.0)
        cv.line(lamp.x - arm, lamp.y, lamp.x + arm, lamp.y, color, width=3)
        cv.line(lamp.x, lamp.y - arm, lamp.x, lamp.y + arm, color, width=3)
    for x, y, h, trail in robots:
        path = trail[::max(1, len(trail) // 2000)] + trail[-1:]
        for (xa, ya), (xb, yb) in zip(path, path[1:]):
            cv.line(xa, ya, xb, yb, (200.0, 200.0, 210.0))
        cv.disc(x, y, BODY_RADIUS_M, (255.0, 255.0, 255.0))
        cv.line(x, y, x + BODY_RADIUS_M * math.cos(h), y + BODY_RADIUS_M * math.sin(h),
                (0.0, 0.0, 0.0), width=2)
    return np.ascontiguousarray(np.clip(cv.img, 0, 255).astype(np.uint8))


def ansi(room, robots, bounds, status=""):
    """A text frame of ``room`` with ``robots`` (as :func:`rgb`) and a status line."""
    light = _light(room, *_grid(bounds, _COLS, _ROWS))
    lo, top = light.min(), light.max()
    u = (light - lo) / (top - lo) if top > lo else light * 0.0
    idx = np.minimum((u * len(_SHADES)).astype(int), len(_SHADES) - 1)
    chars = [[_SHADES[i] for i in row] for row in idx.tolist()]
    x0, y0, x1, y1 = bounds

    def cell(x, y):
        c = int(min(max((x - x0) / (x1 - x0) * _COLS, 0), _COLS - 1))
        r = int(min(max((y1 - y) / (y1 - y0) * _ROWS, 0), _ROWS - 1))
        return r, c

    for k in range(72):  # the capture zone's rim
        a = 2.0 * math.pi * k / 72
        r, c = cell(room.peak[0] + room.capture_radius * math.cos(a),
                    room.peak[1] + room.capture_radius * math.sin(a))
        chars[r][c] = "'"
    for lamp in room.lamps:
        r, c = cell(lamp.x, lamp.y)
        chars[r][c] = "T" if lamp is room.target else "D"
    for x, y, h, trail in robots:
        for tx, ty in trail:
            r, c = cell(tx, ty)
            if chars[r][c] not in "TD":
                chars[r][c] = "."
        r, c = cell(x, y)
        chars[r][c] = ">^<v"[int(((h + math.pi / 4) % (2 * math.pi)) // (math.pi / 2)) % 4]
    if room.arena is not None:
        lines = ["+" + "-" * _COLS + "+"] + ["|" + "".join(row) + "|" for row in chars] \
            + ["+" + "-" * _COLS + "+"]
    else:
        lines = ["".join(row) for row in chars]
    return "\n".join(lines + [status]) + "\n"


def frame(mode, room, robots, bounds, status, cache):
    """The frame of an environment's ``render_mode``: :func:`ansi` or :func:`rgb`; None
    (and a warning naming the modes) when it has none."""
    if mode is None:
        import gymnasium

        gymnasium.logger.warn("render() without a render_mode: make the environment with "
                              "render_mode='rgb_array' or 'ansi'")
        return None
    if mode == "ansi":
        return ansi(room, robots, bounds, status)
    return rgb(room, robots, bounds, cache)
