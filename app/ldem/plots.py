"""PNG figures for the LDEM study, drawn with OpenCV (no matplotlib): stress-strain curves, the
three bi-logarithmic fits, and a picture of the damaged bars."""
from __future__ import annotations

import math

import cv2
import numpy as np

from fissure.render.atomic import atomic_path

WHITE, BLACK, GREY, LIGHT = (255, 255, 255), (0, 0, 0), (140, 140, 140), (225, 225, 225)
# BGR, a qualitative palette for up to ten sizes
PALETTE = [(180, 119, 31), (14, 127, 255), (44, 160, 44), (40, 39, 214), (189, 103, 148),
           (75, 86, 140), (194, 119, 227), (127, 127, 127), (34, 189, 188), (207, 190, 23)]
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _nice_ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    span = hi - lo
    if span <= 0:
        return [lo]
    step = 10 ** math.floor(math.log10(span / n))
    for m in (1, 2, 5, 10):
        if span / (m * step) <= n:
            step *= m
            break
    first = math.ceil(lo / step) * step
    return [first + k * step for k in range(int((hi - first) / step) + 1)]


def _label(v: float) -> str:
    return f"{v:.3g}"


class Axes:
    """A rectangle of an image with data limits; linear or log10 axes."""

    def __init__(self, img, box, xlim, ylim, logx=False, logy=False, title="", xlabel="", ylabel=""):
        self.img, self.box = img, box  # box = (x0, y0, x1, y1) pixels
        self.logx, self.logy = logx, logy
        self.xlim = tuple(map(self._fx, xlim))
        self.ylim = tuple(map(self._fy, ylim))
        self._frame(title, xlabel, ylabel)

    def _fx(self, x):
        return np.log10(x) if self.logx else np.asarray(x, dtype=float)

    def _fy(self, y):
        return np.log10(y) if self.logy else np.asarray(y, dtype=float)

    def px(self, x, y) -> np.ndarray:
        x0, y0, x1, y1 = self.box
        fx = (self._fx(x) - self.xlim[0]) / (self.xlim[1] - self.xlim[0])
        fy = (self._fy(y) - self.ylim[0]) / (self.ylim[1] - self.ylim[0])
        return np.stack([x0 + fx * (x1 - x0), y1 - fy * (y1 - y0)], -1)

    def _ticks(self, lim, log):
        if log:
            lo, hi = math.floor(lim[0]), math.ceil(lim[1])
            vals = [m * 10.0**e for e in range(lo, hi + 1) for m in (1, 2, 5)]
            vals = [v for v in vals if lim[0] <= math.log10(v) <= lim[1]]
            if len(vals) < 3:  # a narrow decade: plain ticks between the limits
                vals = [v for v in _nice_ticks(10 ** lim[0], 10 ** lim[1], 4) if v > 0]
            return vals
        return _nice_ticks(*lim)

    def _frame(self, title, xlabel, ylabel):
        img, (x0, y0, x1, y1) = self.img, self.box
        for v in self._ticks(self.xlim, self.logx):
            p = self.px(v, 10 ** self.ylim[0] if self.logy else self.ylim[0])
            cv2.line(img, (int(p[0]), y0), (int(p[0]), y1), LIGHT, 1)
            cv2.putText(img, _label(v), (int(p[0]) - 14, y1 + 16), FONT, 0.38, BLACK, 1, cv2.LINE_AA)
        for v in self._ticks(self.ylim, self.logy):
            p = self.px(10 ** self.xlim[0] if self.logx else self.xlim[0], v)
            cv2.line(img, (x0, int(p[1])), (x1, int(p[1])), LIGHT, 1)
            cv2.putText(img, _label(v), (x0 - 44, int(p[1]) + 4), FONT, 0.38, BLACK, 1, cv2.LINE_AA)
        cv2.rectangle(img, (x0, y0), (x1, y1), BLACK, 1)
        cv2.putText(img, title, (x0, y0 - 10), FONT, 0.5, BLACK, 1, cv2.LINE_AA)
        cv2.putText(img, xlabel, ((x0 + x1) // 2 - 40, y1 + 36), FONT, 0.45, BLACK, 1, cv2.LINE_AA)
        cv2.putText(img, ylabel, (x0 - 44, y0 - 10 if not title else y0 - 26), FONT, 0.45, BLACK, 1, cv2.LINE_AA)

    def line(self, x, y, color, thickness=1):
        ok = np.isfinite(x) & np.isfinite(y)
        if self.logx:
            ok &= np.asarray(x) > 0
        if self.logy:
            ok &= np.asarray(y) > 0
        if ok.sum() < 2:
            return
        pts = np.round(self.px(np.asarray(x)[ok], np.asarray(y)[ok])).astype(np.int32)
        x0, y0, x1, y1 = self.box
        pts[:, 0] = np.clip(pts[:, 0], x0, x1)
        pts[:, 1] = np.clip(pts[:, 1], y0, y1)
        cv2.polylines(self.img, [pts.reshape(-1, 1, 2)], False, color, thickness, cv2.LINE_AA)

    def marker(self, x, y, color, err=None):
        p = self.px(x, y)
        if err is not None and err > 0 and (not self.logy or y - err > 0):
            lo, hi = self.px(x, y - err), self.px(x, y + err)
            cv2.line(self.img, (int(p[0]), int(lo[1])), (int(p[0]), int(hi[1])), color, 1, cv2.LINE_AA)
        cv2.circle(self.img, (int(p[0]), int(p[1])), 4, color, -1, cv2.LINE_AA)

    def legend(self, entries):
        x0, y0 = self.box[0] + 8, self.box[1] + 16
        for k, (text, color) in enumerate(entries):
            cv2.line(self.img, (x0, y0 + 16 * k - 4), (x0 + 18, y0 + 16 * k - 4), color, 2)
            cv2.putText(self.img, text, (x0 + 24, y0 + 16 * k), FONT, 0.4, BLACK, 1, cv2.LINE_AA)


def _limits(values, log=False, pad=0.05):
    v = np.asarray([x for x in np.ravel(values) if np.isfinite(x) and (x > 0 or not log)], dtype=float)
    if not len(v):
        return (1.0, 10.0) if log else (0.0, 1.0)
    lo, hi = float(v.min()), float(v.max())
    if log:
        lo, hi = lo / 1.25, hi * 1.25
        return (lo, hi) if hi > lo else (lo / 2, hi * 2)
    span = hi - lo or abs(hi) or 1.0
    return lo - pad * span, hi + pad * span


def write_png(path, img) -> None:
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), img):
            raise OSError(f"could not write {path}")


def curves_png(path, curves, xlabel="strain [um/m]", ylabel="stress [MPa]", title=""):
    """curves: list of (label, x, y, color index); x in natural units, drawn as given."""
    img = np.full((520, 760, 3), 255, np.uint8)
    xs = [c[1] for c in curves]
    ys = [c[2] for c in curves]
    ax = Axes(img, (80, 50, 730, 460), _limits(np.concatenate(xs) if xs else [0, 1]),
              _limits(np.concatenate(ys) if ys else [0, 1]), title=title, xlabel=xlabel, ylabel=ylabel)
    seen = {}
    for label, x, y, ci in curves:
        color = PALETTE[ci % len(PALETTE)]
        ax.line(x, y, color, 1)
        seen.setdefault(label, color)
    ax.legend(list(seen.items())[:12])
    write_png(path, img)


def fits_png(path, sizes, panels):
    """Three bi-log panels: (title, ylabel, means, sds, slope, prefactor) each; x is b [mm]."""
    img = np.full((440, 1260, 3), 255, np.uint8)
    b = np.asarray(sizes, dtype=float)
    for k, (title, ylabel, mean, sd, slope, pref) in enumerate(panels):
        mean, sd = np.asarray(mean, float), np.asarray(sd, float)
        box = (70 + 410 * k, 50, 410 * k + 400, 370)
        ax = Axes(img, box, _limits(b, log=True), _limits(np.concatenate([mean - sd, mean + sd, mean]), log=True),
                  logx=True, logy=True, title=title, xlabel="b [mm]", ylabel=ylabel)
        for x, y, e in zip(b, mean, sd):
            if np.isfinite(y) and y > 0:
                ax.marker(x, y, PALETTE[0], e)
        if np.isfinite(slope):
            grid = np.geomspace(b.min(), b.max(), 50)
            ax.line(grid, pref * grid**slope, PALETTE[3], 1)
            cv2.putText(img, f"slope {slope:+.3f}", (box[0] + 8, box[3] - 10), FONT, 0.45, PALETTE[3], 1, cv2.LINE_AA)
    write_png(path, img)


def damage_png(path, X, bars, damage, view_axis=2, width=900, threshold=0.02):
    """The specimen seen along view_axis on its outline: bars whose damage (here the share of
    their fracture energy dissipated) exceeds `threshold`, yellow to red, broken bars dark red
    and thick."""
    axes = [a for a in range(3) if a != view_axis]
    P = X[:, axes]
    lo, hi = P.min(axis=0), P.max(axis=0)
    span = np.maximum(hi - lo, 1e-12)
    scale = (width - 40) / span.max()
    h = int(span[1] * scale) + 40
    w = int(span[0] * scale) + 40
    img = np.full((h, w, 3), 255, np.uint8)

    def to_px(p):
        q = (p - lo) * scale
        return np.stack([20 + q[..., 0], h - 20 - q[..., 1]], -1).round().astype(np.int32)

    cv2.rectangle(img, (20, 20), (w - 20, h - 20), GREY, 1)
    levels = np.linspace(threshold, 1.0, 6)
    for k in range(len(levels) - 1):
        sel = (damage >= levels[k]) & (damage < levels[k + 1])
        f = k / (len(levels) - 2)
        color = (0, int(220 * (1 - f)), int(255 - 55 * f))
        _segments(img, to_px(P[bars[sel]]), color, 1)
    _segments(img, to_px(P[bars[damage >= 1.0]]), (0, 0, 150), 2)
    write_png(path, img)


def _segments(img, segs, color, thickness):
    if len(segs):
        cv2.polylines(img, list(segs.reshape(-1, 2, 1, 2)), False, color, thickness, cv2.LINE_AA)
