"""Sub-pixel centre lines of a grid ruler's two line families (paper 000 §4.1A, first step).

Method. For each family, a coarse stage finds dark ridges in a few rows (columns) after a grey closing
along the profile direction, and a Hough vote over the tilt (±12°) finds the family's lines; each line
gets a smooth coarse model. A fine stage then takes, in every step_px-th row (column), the raw profile
across the line: a straight background fitted on a ring outside the line's core, and the centroid of
the darkness under a symmetric tapered window, iterated to its fixed point. A symmetric line profile
makes that point the centre of the line, free of sampling bias. Samples whose window meets the other
family's lines (the crossings) or the image border are skipped, and the window ends well inside the
clearance that the ruler keeps between lines and its marks, so marks and numerals never enter it.
"Vertical" (family 0) lines run roughly along v and are profiled along u in rows; family 1 the reverse.
"""

from dataclasses import dataclass

import cv2
import numpy as np

from rigcal.calibration.errors import CalibrationDataError, CalibrationInputError

MAX_TILT_DEG = 12.0
_COARSE_PROFILES = 48
_CENTROID_ITER = 5
_BACKGROUND_ITER = 2
_TAPER_PX = 1.5
_MIN_POINTS = 8


@dataclass(frozen=True)
class LinePoints:
    """Points on the ruler's line centres (distorted px), their family (0 along v, 1 along u) and line.

    line_index is unique over both families (family 0 first, each family ordered by position);
    grid_index counts each line's position in pitches from its family's first line, so that a missed
    line leaves a gap; line_width_px is the line width that was used.
    """

    points_px: np.ndarray
    family: np.ndarray
    line_index: np.ndarray
    grid_index: np.ndarray
    line_width_px: float
    width_px: int
    height_px: int


def _as_float_image(image: np.ndarray) -> np.ndarray:
    """Return a float32 2-D image, or raise."""
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if img.ndim != 2:
        raise CalibrationInputError(f"image must be a 2-D grayscale array, got shape {img.shape}", field="image")
    out = img.astype(np.float32)
    if not np.all(np.isfinite(out)):
        raise CalibrationInputError("image contains non-finite values", field="image")
    return out


def _coarse_candidates(img: np.ndarray, pitch_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Return dark-ridge candidates (along-profile position, row) in a few sampled rows (5-row means)."""
    h, _w = img.shape
    k = int(2 * round(0.3 * pitch_px) + 1)
    rows = np.linspace(0.04 * h, 0.96 * h, _COARSE_PROFILES).round().astype(int)
    band = np.clip(rows[:, None] + np.arange(-2, 3)[None, :], 0, h - 1)
    prof = img[band].mean(axis=1)
    dark = cv2.morphologyEx(prof, cv2.MORPH_CLOSE, np.ones((1, k), np.uint8)) - prof
    dark = cv2.GaussianBlur(dark, (0, 0), sigmaX=1.0, sigmaY=1e-3)
    level = 0.5 * float(np.percentile(dark, 99.0))
    peak = (dark[:, 1:-1] >= dark[:, :-2]) & (dark[:, 1:-1] > dark[:, 2:]) & (dark[:, 1:-1] > level)
    r, c = np.nonzero(peak)
    c = c + 1
    y0, y1, y2 = dark[r, c - 1], dark[r, c], dark[r, c + 1]
    den = y0 - 2 * y1 + y2
    off = np.where(den < 0, 0.5 * (y0 - y2) / np.where(den < 0, den, -1.0), 0.0)
    return c + off, rows[r].astype(np.float64)


def _hough_lines(u: np.ndarray, v: np.ndarray, h: int, pitch_px: float) -> tuple[float, np.ndarray]:
    """Return the family's tilt du/dv and the offsets (u at the middle row) of its lines."""
    vc = (h - 1) / 2.0
    n_t = int(np.ceil(2 * np.tan(np.radians(MAX_TILT_DEG)) * h)) + 1
    slopes = np.linspace(-np.tan(np.radians(MAX_TILT_DEG)), np.tan(np.radians(MAX_TILT_DEG)), n_t)
    q = u[None, :] - slopes[:, None] * (v - vc)[None, :]
    lo = float(q.min()) - 2
    bins = np.floor(q - lo).astype(np.int64)
    nb = int(bins.max()) + 2
    flat = (np.arange(n_t)[:, None] * nb + bins).ravel()
    hist = np.bincount(flat, minlength=n_t * nb).reshape(n_t, nb).astype(np.float64)
    hist = hist[:, :-1] + hist[:, 1:]  # 2-px bins, sliding
    best = int(np.argmax(np.sum(hist ** 2, axis=1)))
    slope = slopes[best]
    prof = hist[best]
    n_rows = len(np.unique(v))
    peaks: list = []
    for i in np.argsort(-prof, kind="stable"):
        if prof[i] < 0.3 * n_rows:
            break
        if all(abs(i - j) > 0.4 * pitch_px for j in peaks):
            peaks.append(int(i))
    offsets = []
    for i in sorted(peaks):
        sel = np.abs(q[best] - (lo + i + 1.0)) <= 2.0
        offsets.append(float(np.median(q[best][sel])))
    return float(slope), np.asarray(offsets)


def _fit_curve(v: np.ndarray, u: np.ndarray, h: int, deg: int) -> np.ndarray:
    """Return polynomial coefficients (in normalised v) of u(v), robust to outliers."""
    t = (v - (h - 1) / 2.0) / h
    keep = np.ones(len(v), bool)
    coef = np.zeros(deg + 1)
    for _ in range(4):
        d = min(deg, max(int(keep.sum()) - 2, 0))
        coef = np.zeros(deg + 1)
        coef[deg - d:] = np.polyfit(t[keep], u[keep], d)
        res = np.abs(u - np.polyval(coef, t))
        mad = np.median(res[keep]) + 1e-3
        new = res <= max(6.0 * 1.4826 * mad, 0.5)
        if np.array_equal(new, keep):
            break
        keep = new
    return coef


def _coarse_family(img: np.ndarray, pitch_px: float) -> tuple[list[np.ndarray], float]:
    """Return coarse models (u(v) polynomials) of one family's lines, ordered by position, and the tilt."""
    h = img.shape[0]
    u, v = _coarse_candidates(img, pitch_px)
    if len(u) < _MIN_POINTS or len(u) > 4.0 * _COARSE_PROFILES * (img.shape[1] / pitch_px + 2):
        return [], 0.0  # nothing dark, or dark ridges everywhere: no grid of this pitch
    slope, offsets = _hough_lines(u, v, h, pitch_px)
    models = []
    vc = (h - 1) / 2.0
    for off in offsets:
        pred = off + slope * (v - vc)
        sel = np.abs(u - pred) <= max(3.0, 0.08 * pitch_px)
        if sel.sum() < 0.3 * _COARSE_PROFILES:
            continue
        models.append(_fit_curve(v[sel], u[sel], h, 2))
    return models, slope


def _core_half_px(img: np.ndarray, models: list[np.ndarray], pitch_px: float, line_width_px) -> tuple[float, float]:
    """Return the line width and the half-width of the line's dark core (where darkness is ≥ 3 % of its peak)."""
    h, w = img.shape
    half = round(0.2 * pitch_px)
    rows = np.linspace(0.1 * h, 0.9 * h, 24).round().astype(int)
    t = (rows - (h - 1) / 2.0) / h
    cu = np.concatenate([np.polyval(coef, t) for coef in models]).round().astype(int)
    rr = np.tile(rows, len(models))
    ok = (cu - 2 * half >= 0) & (cu + 2 * half < w)
    if not ok.any():
        raise CalibrationDataError("no ruler lines found: check pitch_px against the image")
    rr, cu = rr[ok], cu[ok]
    wide = img[rr[:, None], cu[:, None] + np.arange(-half, half + 1)[None, :]]
    shift = np.argmin(wide, axis=1) - half
    prof = img[rr[:, None], (cu + shift)[:, None] + np.arange(-half, half + 1)[None, :]].astype(np.float64)
    prof = np.median(prof, axis=0)
    bg = np.median(np.r_[prof[:3], prof[-3:]])
    dark = np.clip(bg - prof, 0.0, None)
    peak = dark[half]
    if peak <= 0:
        raise CalibrationDataError("ruler lines have no contrast")
    above = np.flatnonzero(dark >= 0.5 * peak)
    fwhm = float(above[-1] - above[0] + 1)
    width = float(line_width_px) if line_width_px is not None else fwhm
    tail = np.flatnonzero(dark >= 0.03 * peak)
    core = max(0.5 * float(tail[-1] - tail[0]) + 1.0, 0.5 * width + 2.0)
    return width, core


def _refine_family(img: np.ndarray, models: list[np.ndarray], others: list[np.ndarray], step: int,
                   core: float, reach: float, other_core: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Return per line the (along, across) sub-pixel centre samples; img is profiled along its rows."""
    h, w = img.shape
    r_win = int(np.ceil(reach))
    offs = np.arange(-r_win, r_win + 1)
    rows_all = np.arange(0, h, step)
    t_all = (rows_all - (h - 1) / 2.0) / h
    oth = None
    if others:
        oth = np.asarray([np.polyval(c, (np.arange(w) - (w - 1) / 2.0) / w) for c in others])
        if len(oth) >= 2:  # the lines just beyond the first and last (cut by the border) cross too
            oth = np.vstack([2 * oth[0] - oth[1], oth, 2 * oth[-1] - oth[-2]])
        slope = np.abs(np.gradient(oth, axis=1)).max(axis=1)  # each crossing line's steepest dv/du
        clear = other_core + reach * slope[:, None] + 1.0
    pred = np.concatenate([np.polyval(coef, t_all) for coef in models])
    rows = np.tile(rows_all, len(models))
    line = np.repeat(np.arange(len(models)), len(rows_all))
    ok = (pred - r_win - 1 >= 0) & (pred + r_win + 1 <= w - 1)
    if oth is not None:
        near = oth[:, np.clip(pred.round().astype(int), 0, w - 1)]  # (n_other, n_samples)
        ok &= ~np.any(np.abs(near - rows[None, :]) < clear, axis=0)
    rows, pred, line = rows[ok], pred[ok], line[ok]
    base = pred.round().astype(int)
    prof = img[rows[:, None], base[:, None] + offs[None, :]]
    c0 = (pred - base).astype(np.float32)
    c = c0.copy()
    offs = offs.astype(np.float32)
    for it in range(_CENTROID_ITER):
        x = offs[None, :] - c[:, None]
        ax = np.abs(x)
        if it < _BACKGROUND_ITER:  # a straight background through the ring, per sample (least squares)
            wr = ((ax >= core + _TAPER_PX) & (ax <= reach)).astype(np.float32)
            s0, s1, s2 = wr.sum(1), (wr * x).sum(1), (wr * x * x).sum(1)
            b0, b1 = (wr * prof).sum(1), (wr * x * prof).sum(1)
            det = s0 * s2 - s1 * s1
            det = np.where(np.abs(det) < 1e-6, np.nan, det)
            a0, a1 = (s2 * b0 - s1 * b1) / det, (s0 * b1 - s1 * b0) / det
            dark = a0[:, None] + a1[:, None] * (offs[None, :] - c[:, None]) - prof
            shift = c.copy()
        else:  # the background line is kept, expressed about the current centre
            dark = a0[:, None] + a1[:, None] * (x + (c - shift)[:, None]) - prof
        taper = np.clip((core + _TAPER_PX - ax) / (2 * _TAPER_PX), 0.0, 1.0)
        wd = (0.5 - 0.5 * np.cos(np.pi * taper)) * dark
        den = wd.sum(1)
        c = c + (wd * x).sum(1) / np.where(den > 0, den, np.nan)
    c = c.astype(np.float64)
    good = np.isfinite(c) & (np.abs(c - c0) < 0.5 * core)
    return [(rows[good & (line == i)].astype(np.float64), (base + c)[good & (line == i)])
            for i in range(len(models))]


def _check_curve(along: np.ndarray, across: np.ndarray, size: int) -> np.ndarray:
    """Return the mask of samples that sit on a smooth (cubic) curve through the line's samples."""
    if len(along) < _MIN_POINTS:
        return np.zeros(len(along), bool)
    coef = _fit_curve(along, across, size, 3)
    res = np.abs(across - np.polyval(coef, (along - (size - 1) / 2.0) / size))
    mad = np.median(res) + 1e-3
    return res <= max(5.0 * 1.4826 * mad, 0.15)


def _grid_numbers(offsets: np.ndarray) -> np.ndarray:
    """Return each line's position in pitches from the first one, from the median spacing."""
    if len(offsets) < 2:
        return np.zeros(len(offsets), np.int64)
    spacing = float(np.median(np.diff(offsets)))
    return np.round((offsets - offsets[0]) / spacing).astype(np.int64)


def extract_line_points(*, image: np.ndarray, pitch_px: float, line_width_px: float | None = None,
                        step_px: float = 2.0) -> LinePoints:
    """Return sub-pixel points on the centre lines of a grid ruler's two line families (distorted px)."""
    if not (np.isfinite(pitch_px) and pitch_px >= 12.0):
        raise CalibrationInputError(f"pitch_px must be a line spacing of at least 12 px, got {pitch_px}",
                                    field="pitch_px")
    if line_width_px is not None and not (0.0 < line_width_px < 0.5 * pitch_px):
        raise CalibrationInputError(f"line_width_px must lie in (0, pitch_px/2), got {line_width_px}",
                                    field="line_width_px")
    if not (np.isfinite(step_px) and step_px >= 1.0):
        raise CalibrationInputError(f"step_px must be ≥ 1, got {step_px}", field="step_px")
    img = _as_float_image(image)
    h, w = img.shape
    if min(h, w) < 2 * pitch_px:
        raise CalibrationInputError(f"image {w}×{h} px is too small for a pitch of {pitch_px} px", field="image")
    views = (img, np.ascontiguousarray(img.T))  # family 0 profiled in rows of img, family 1 in rows of img.T
    coarse = [_coarse_family(view, pitch_px) for view in views]
    if not coarse[0][0] or not coarse[1][0]:
        raise CalibrationDataError("ruler lines of both families are needed: none found for "
                                   f"{'vertical' if not coarse[0][0] else 'horizontal'} lines (pitch_px={pitch_px})")
    widths, cores = zip(*(_core_half_px(view, c[0], pitch_px, line_width_px) for view, c in zip(views, coarse)))
    width = float(np.mean(widths))
    # The marks keep 0.2 pitch (10 µm of 50 µm) from the line edges; their blur must stay outside the window.
    pts, fam, idx, grid = [], [], [], []
    next_index = 0
    for f, view in enumerate(views):
        core = cores[f]
        reach = min(core + max(5.0, 0.8 * core), 0.2 * pitch_px + widths[f] - core - 1.0)
        if reach < core + _TAPER_PX + 2.0:
            raise CalibrationDataError(f"pitch_px {pitch_px} leaves no background between the lines and the marks")
        samples = _refine_family(view, coarse[f][0], coarse[1 - f][0], round(step_px), core, reach,
                                 cores[1 - f])
        kept, offsets = [], []
        for (along, across), coef in zip(samples, coarse[f][0]):
            mask = _check_curve(along, across, view.shape[0])
            if mask.sum() >= _MIN_POINTS:
                kept.append((along[mask], across[mask]))
                offsets.append(coef[-1])  # the line's position at the middle row (extrapolated if cut off)
        order = np.argsort(offsets)
        numbers = _grid_numbers(np.asarray(offsets)[order])
        for rank, li in enumerate(order):
            along, across = kept[li]
            uv = np.stack([across, along], axis=1) if f == 0 else np.stack([along, across], axis=1)
            pts.append(uv)
            fam.append(np.full(len(uv), f, np.int8))
            idx.append(np.full(len(uv), next_index + rank, np.int32))
            grid.append(np.full(len(uv), numbers[rank], np.int32))
        next_index += len(order)
    if not pts:
        raise CalibrationDataError("no line points survived refinement")
    return LinePoints(np.concatenate(pts).astype(np.float64), np.concatenate(fam), np.concatenate(idx),
                      np.concatenate(grid), width, w, h)
