r"""Closed object contours extracted from camera images, and their correspondence.

The images are those of :func:`epiopt.rendering.render` or camera photographs; the
contours are in the pixel convention of :mod:`epiopt.rendering` (the centre of pixel
``image[r, c]`` is at ``(u, v) = (c, r)``).

Contour extraction (:func:`extract_contours`)
---------------------------------------------
1. Segmentation: a global threshold on the (lightly smoothed) image, by default Otsu's
   (``cv2.THRESH_OTSU``); the polarity (objects brighter or darker than the background)
   is taken from the image border by default.
2. Outer boundaries of the foreground components (``cv2.findContours`` with
   ``RETR_EXTERNAL``): holes and inner structure are ignored, and a non-convex
   silhouette keeps its concavities (the epipolar tangents touch this outer boundary).
   Components smaller than ``min_area`` are rejected as noise.
3. Sub-pixel refinement: each boundary pixel is moved along the contour normal to the
   edge of the Gaussian-smoothed, cubic-interpolated image: for flat objects the crossing
   of the mid-level between the object's level (median of its interior) and the
   background's (median of the pixels away from every object); for shaded objects (or
   on request) the maximum of the grey-level derivative. For a straight edge of a
   box-filtered image both are the edge itself, and a symmetric blur does not move them.
   On a curved edge a blur of total variance ``w^2`` (smoothing, camera blur, pixel box)
   moves both towards the centre of curvature by ``kappa w^2 / 2``; ``w`` is measured
   from the edge slope and the shift undone with the curvature of the contour. The
   crossing is found on an image smoothed by ``refine_sigma`` (1.5 px by default), smooth
   enough for its cubic interpolation between pixels. Measured on the default scene
   (``experiments/bench_contours.py``): about 0.005 px RMS and 0.024 px max against the
   exact conic without noise, 0.01 px RMS with a camera blur of 2 px. The interpolated
   images are those of each object's region of interest (``roi``), and the points of
   every contour are refined together, in one vectorised pass.
4. Contours cut by the image border are reported (:attr:`Contours.cut_by_border`) and by
   default rejected with a :class:`~epiopt.errors.ContourError` naming them.

Correspondence (:func:`match_contours`)
---------------------------------------
The paper solves the correspondence of objects between the two views "by a simple
procedure" (Section 6.1.2) without saying which; epiopt's rule is the left-to-right
order of the contour centroids (rule ``"order"``). For planar motion with the objects
on a floor it holds as long as no camera crosses a vertical plane through two objects
between the views (the objects then swap sides in the image), and it is refused when
two centroids are nearly aligned vertically (the order is then decided by noise). The
rule ``"area"`` matches by rank of area instead (fails for objects of similar image
size, or when the distances to the objects change a lot between the views).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from scipy import ndimage

from .errors import ContourError
from .geometry import signed_area

__all__ = [
    "EDGE_NOISE_PX",
    "Contours",
    "extract_contours",
    "match_contours",
]


#: The error (pixels, RMS along the normal) of a B-spline fitted to the contour this
#: module extracts from a noise-free rendered image, against the exact conic:
#: ``figures/bench_contours`` (``python experiments/bench_contours.py``, the default
#: method: 0.0050 px RMS, 0.029 px at most, over 20 contours of 10 poses). The error is
#: smooth along the contour (the sub-pixel edge's bias grows with its curvature), so the
#: fit follows it and its residual does not show it: a small sphere's fit leaves 0.002 px
#: where the curve is 0.012 px off. Image pipelines put it on their splines
#: (:attr:`epiopt.contours.ClosedBSpline.noise_floor_px`) as the least contour noise of
#: the estimator's weights.
EDGE_NOISE_PX = 0.005


# --------------------------------------------------------------------------- extraction
class Contours(list):
    """The closed outer contours found in an image: a list of ``(M, 2)`` pixel arrays.

    Each contour is ordered with positive shoelace area in ``(u, v)`` coordinates,
    starts at its leftmost point, and does not repeat its first point; the contours are
    sorted left to right by centroid ``u``. Extra attributes describe the extraction.

    Attributes
    ----------
    threshold : float
        Segmentation threshold used, grey-level units of the [0, 1] image.
    polarity : str
        ``"bright"`` (objects brighter than the background) or ``"dark"``.
    levels : list of float
        Grey level of the sub-pixel edge of each contour (its mid-level; NaN for the
        gradient peak).
    level_modes : list of str
        How each contour was refined: ``"contour"``, ``"local"``, ``"gradient"``,
        ``"fixed"`` or ``"pixel"`` (not refined).
    cut_by_border : list of bool
        Whether each contour touches the image border (its object is cut off).
    areas : list of float
        Area enclosed by each (refined) contour, square pixels.
    centroids : list of ndarray
        Area centroid ``(u, v)`` of each contour, pixels.
    solidity : list of float
        Area over convex-hull area; well below 1 for non-convex silhouettes, such as two
        objects merged by occlusion.
    refined_fraction : list of float
        Fraction of the boundary pixels of each contour refined by the chosen level mode;
        the others (no clean crossing of the level) fall back to the gradient peak, or
        to half a pixel outside the boundary pixel, so that the contour has no gap.
    n_rejected : int
        Number of components rejected as smaller than ``min_area``.
    pixel_contours : list of ndarray
        The integer boundary-pixel contours before refinement, same order.
    """

    threshold: float
    polarity: str
    levels: list
    level_modes: list
    cut_by_border: list
    areas: list
    centroids: list
    solidity: list
    refined_fraction: list
    n_rejected: int
    pixel_contours: list


def _as_grey(image) -> np.ndarray:
    """The image as a 2-D float64 array (uint8 / 255, uint16 / 65535, colour to grey)."""
    if image is None:
        raise ContourError("no image given (None)")
    try:
        arr = np.asarray(image)
    except Exception as exc:  # noqa: BLE001 - anything that is not array-like
        raise ContourError(f"the image is not an array: {exc}") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise ContourError(f"the image must be numeric, got dtype {arr.dtype}")
    if arr.size == 0:
        raise ContourError(f"the image is empty (shape {arr.shape})")
    if arr.ndim == 3 and arr.shape[2] in (3, 4):
        if arr.dtype not in (np.uint8, np.uint16, np.float32):
            arr = arr.astype(np.float32)
        arr = cv2.cvtColor(np.ascontiguousarray(arr[:, :, :3]), cv2.COLOR_BGR2GRAY)
    elif arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim != 2:
        raise ContourError(f"the image must be 2-D (grey) or H x W x 3 (BGR), got shape "
                           f"{arr.shape}")
    if arr.dtype == bool:
        out = arr.astype(float)
    elif np.issubdtype(arr.dtype, np.integer):
        info = np.iinfo(arr.dtype)
        out = arr.astype(float) / (255.0 if info.max <= 255 else float(info.max))
    else:  # (float64 as it is: nothing below writes into the image)
        out = np.ascontiguousarray(arr) if arr.dtype == np.float64 else arr.astype(float)
    # a finite sum has no NaN or infinity to sum (an overflowing one is checked in full)
    with np.errstate(over="ignore", invalid="ignore"):
        total = float(out.sum())
    if not math.isfinite(total) and not np.all(np.isfinite(out)):
        raise ContourError("the image contains NaN or infinite values")
    if min(out.shape) < 3:
        raise ContourError(f"the image is too small to hold a contour (shape {out.shape})")
    return out


def _otsu(img: np.ndarray) -> float:
    lo, hi = float(img.min()), float(img.max())
    q = img - lo  # the grey levels on 0 .. 255, rounded (in place, one copy)
    q /= hi - lo
    q *= 255.0
    q = np.round(q, out=q).astype(np.uint8)
    t, _ = cv2.threshold(q, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return lo + (float(t) + 0.5) / 255.0 * (hi - lo)


def _percentiles(x: np.ndarray, qs: tuple) -> list:
    """``numpy.percentile(x, qs)`` (its default linear method) of a 1-D array, the same
    numbers without its per-call overhead: one sort, numpy's interpolation formula."""
    xs = np.sort(x)
    n = len(xs)
    out = []
    for q in qs:
        vi = (n - 1) * (q / 100)
        i = math.floor(vi)
        g = vi - i
        lo, hi = xs[i], xs[min(i + 1, n - 1)]
        diff = hi - lo
        out.append(float(hi - diff * (1 - g) if g >= 0.5 else lo + diff * g))
    return out


def _roll(a: np.ndarray, k: int) -> np.ndarray:
    """``numpy.roll(a, k, axis=0)`` (a new array), without its per-call overhead."""
    k %= len(a)
    return np.concatenate((a[-k:], a[:-k])) if k else a.copy()


def _orient(p: np.ndarray, area: float | None = None) -> np.ndarray:
    """Positive shoelace area, start at the leftmost (then topmost) point.

    ``area``: the signed shoelace area of ``p`` when already known."""
    if (signed_area(p) if area is None else area) < 0.0:
        p = p[::-1]
    start = np.lexsort((p[:, 1], p[:, 0]))[0]
    return _roll(p, -start)


def _normals(p: np.ndarray, k: int) -> np.ndarray:
    """Outward unit normals of a closed polygon with positive shoelace area."""
    n = len(p)
    k = max(1, min(k, (n - 1) // 2))
    t = _roll(p, -k) - _roll(p, k)
    # smooth the tangent a little more for the staircase of pixel chains
    t = (_roll(t, 1) + 2.0 * t + _roll(t, -1)) / 4.0
    nrm = np.stack([t[:, 1], -t[:, 0]], axis=1)
    length = np.linalg.norm(nrm, axis=1, keepdims=True)
    return nrm / np.where(length > 0.0, length, 1.0)


def _sample(img: np.ndarray, u: np.ndarray, v: np.ndarray, order: int) -> np.ndarray:
    return ndimage.map_coordinates(img, [v.ravel(), u.ravel()], order=order, mode="nearest",
                                   prefilter=False).reshape(u.shape)


def _smoothed(img: np.ndarray, sigma: float) -> np.ndarray:
    """The image smoothed by a Gaussian of ``sigma`` pixels (0: unchanged)."""
    return (cv2.GaussianBlur(img, (0, 0), sigmaX=float(sigma),
                             borderType=cv2.BORDER_REPLICATE) if sigma > 0 else img)


def _coefficients(img: np.ndarray, order: int) -> np.ndarray:
    """Interpolation coefficients of ``img`` for :func:`_sample` (spline ``order``)."""
    return ndimage.spline_filter(img, order=order, mode="nearest") if order > 1 else img


#: Pixels of image kept around the interpolation support of an object's samples when its
#: sub-pixel refinement works on its region of interest: the cubic prefilter
#: (``scipy.ndimage.spline_filter``) is recursive, and what lies beyond the region's edge
#: changes a coefficient by at most ``(2 - sqrt(3))^d`` of the grey-level step there at
#: a distance ``d``, 1.4e-7 at 12 px (about 1e-7 px on the refined points).
ROI_MARGIN = 12


def _blur_radius(sigma: float) -> int:
    """Half-width (pixels) of the kernel of :func:`_smoothed` (OpenCV's size for floats)."""
    return (int(round(8.0 * float(sigma) + 1.0)) | 1) // 2 if sigma > 0 else 0


def _roi(contour: np.ndarray, margin: int, shape: tuple) -> tuple[tuple, np.ndarray]:
    """The region of interest of a pixel contour: its bounding box grown by ``margin``.

    Returns the ``(rows, columns)`` slices, clipped to the image of ``shape``, and their
    origin ``(u, v)`` in pixels.
    """
    x, y, w, h = cv2.boundingRect(contour)
    r0, c0 = max(0, y - margin), max(0, x - margin)
    r1, c1 = min(shape[0], y + h + margin), min(shape[1], x + w + margin)
    return (slice(r0, r1), slice(c0, c1)), np.array([c0, r0], dtype=float)


class _Canvas:
    """Interpolation coefficients of several regions side by side, sampled in one call.

    Each region is padded by ``pad`` pixels of its edge values (what :func:`_sample`'s
    ``mode="nearest"`` reads beyond an array's edge), so that a sample within ``pad - 2``
    pixels outside its region reads what it would read in the region alone.
    """

    def __init__(self, tiles: list, pad: int) -> None:
        widths = [t.shape[1] + 2 * pad for t in tiles]
        self.data = np.zeros((max(t.shape[0] for t in tiles) + 2 * pad, sum(widths)))
        x0 = np.concatenate([[0], np.cumsum(widths)[:-1]]).astype(int)
        for t, x in zip(tiles, x0, strict=True):
            self.data[:t.shape[0] + 2 * pad, x:x + t.shape[1] + 2 * pad] = cv2.copyMakeBorder(
                np.ascontiguousarray(t, dtype=float), pad, pad, pad, pad, cv2.BORDER_REPLICATE)
        #: The canvas position ``(u, v)`` of each region's origin, pixels.
        self.origins = np.stack([x0 + pad, np.full(len(tiles), pad)], axis=1).astype(float)

    def sample(self, u: np.ndarray, v: np.ndarray, order: int) -> np.ndarray:
        return _sample(self.data, u, v, order)


def _refine(regions: list, order: int, sign: float, bg: float, level_mode, reach: float,
            step: float) -> list:
    """Move boundary pixels along the outward normal to the mid-level crossing.

    ``regions``: per contour ``(coeffs, coeffs_mid, pts, fg)``: the interpolation
    coefficients of its region of the image of the gradient peak and of the ``"auto"``
    decision, those of the image on which level crossings are found (and, for points
    without a crossing, the gradient peak; the same array when the images are the
    same), its boundary pixels in the region's pixel frame and its object level. The
    points of every contour are refined together, each contour keeping its own levels,
    level mode and Illinois steps.

    ``fg`` and ``bg`` are the object and background levels (sign-adjusted so that the
    object is brighter; None: the median of the profiles' ends). Returns per contour
    the refined points, a mask of the points kept, the (median) level used (NaN for the
    gradient peak), the estimated edge width (standard deviation, pixels) and the level
    mode used.
    """
    pad = int(math.ceil(reach)) + 4
    canvas = _Canvas([r[0] for r in regions], pad)
    separate = any(r[1] is not r[0] for r in regions)
    canvas_mid = _Canvas([r[1] for r in regions], pad) if separate else canvas
    counts = [len(r[2]) for r in regions]
    bounds = np.concatenate([[0], np.cumsum(counts)]).astype(int)
    parts = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    pts = np.concatenate([r[2] + o for r, o in zip(regions, canvas.origins, strict=True)])
    nrm = np.concatenate([_normals(r[2], 3) for r in regions])
    s = np.arange(-reach, reach + 0.5 * step, step) + 0.5  # boundary pixel ~0.5 px inside
    uu = pts[:, 0, None] + s[None, :] * nrm[:, 0, None]
    vv = pts[:, 1, None] + s[None, :] * nrm[:, 1, None]
    # the profile on the segmentation image is sampled whole only for the gradient peak
    # (or as the crossing's when the images are the same): its ends first
    inside, outside = sign * canvas.sample(uu[:, [0, -1]], vv[:, [0, -1]], order).T
    n_pts = len(pts)
    level, contrast = np.empty(n_pts), np.empty(n_pts)
    modes, out = [], [None] * len(regions)
    for part, region in zip(parts, regions, strict=True):
        ins, outs = inside[part], outside[part]
        # levels from the interior / surroundings when available, else the profile ends
        fg = float(np.median(ins)) if region[3] is None else region[3]
        bg_k = float(np.median(outs)) if bg is None else bg
        mode = level_mode
        if mode == "auto":
            # a shaded object (inside level varying along the contour) gets the level-free
            # gradient peak; a flat one the mid-level of object and background
            inner = ndimage.median_filter(ins, size=min(9, len(ins) | 1), mode="wrap")
            p90, p10 = _percentiles(inner, (90, 10))
            spread = (p90 - p10) / max(fg - bg_k, 1e-12)
            mode = "gradient" if spread > AUTO_SPREAD else "contour"
        if isinstance(mode, (int, float)):
            level[part], contrast[part] = sign * float(mode), fg - bg_k
            mode = "fixed"
        elif mode in ("local", "gradient"):
            size = min(21, len(ins) | 1)
            level[part] = ndimage.median_filter(0.5 * (ins + outs), size=size, mode="wrap")
            contrast[part] = ndimage.median_filter(ins - outs, size=size, mode="wrap")
        else:  # "contour"
            level[part], contrast[part] = 0.5 * (fg + bg_k), fg - bg_k
        modes.append(mode)
    grad = [k for k, m in enumerate(modes) if m == "gradient"]
    if grad:  # the level-free peak on the segmentation image's profiles
        rows = np.concatenate([np.arange(n_pts)[parts[k]] for k in grad])
        g_out, g_ok, peak = _gradient_peak(sign * canvas.sample(uu[rows], vv[rows], order),
                                           s, step, pts[rows], nrm[rows],
                                           inside[rows] - outside[rows])
        g_out = np.where(g_ok[:, None], g_out, pts[rows] + 0.5 * nrm[rows])
        start = 0
        for k in grad:
            mine = slice(start, start + counts[k])
            start += counts[k]
            width = _edge_width(inside[parts[k]] - outside[parts[k]], peak[mine], g_ok[mine])
            out[k] = (g_out[mine] - canvas.origins[k], g_ok[mine], float("nan"), width,
                      "gradient")
    cross = [k for k, m in enumerate(modes) if m != "gradient"]
    if not cross:
        return out
    rows = np.concatenate([np.arange(n_pts)[parts[k]] for k in cross])
    seg = np.concatenate([np.full(counts[k], i) for i, k in enumerate(cross)])
    n_seg = np.bincount(seg)
    pts, nrm, level, contrast = pts[rows], nrm[rows], level[rows], contrast[rows]
    uu, vv = uu[rows], vv[rows]
    centre = np.abs(s[:-1] + 0.5 * step - 0.5)
    # the bracket from the samples near the expected edge first (_bracket's window); the
    # whole profile only for the points it does not settle, the same samples and result
    win = np.flatnonzero(np.abs(s - 0.5) <= PROFILE_WINDOW)
    w0, w1 = int(win[0]), int(win[-1]) + 1
    d_out = float(np.min(np.concatenate([centre[:w0], centre[w1 - 1:], [np.inf]])))
    j, ok, fa, fb, settled = _bracket(sign * canvas_mid.sample(uu[:, w0:w1], vv[:, w0:w1],
                                                                order),
                                      centre[w0:w1 - 1], level, contrast, d_out)
    j += w0
    rest = np.flatnonzero(~settled)  # one call, whatever the number (none: no samples)
    prof = sign * canvas_mid.sample(uu[rest], vv[rest], order)
    j[rest], ok[rest], fa[rest], fb[rest], _ = _bracket(prof, centre, level[rest],
                                                        contrast[rest], np.inf)
    # bracket [s_j, s_j + step]: regula falsi (Illinois) on the interpolated profile
    a = s[j]
    b = s[j] + step
    side = np.zeros(len(rows))  # per point, the side of its contour
    for _ in range(8):
        denom = np.where(fa - fb != 0.0, fa - fb, 1.0)
        c = a + fa * (b - a) / denom
        fc = sign * canvas_mid.sample(pts[:, 0] + c * nrm[:, 0], pts[:, 1] + c * nrm[:, 1],
                                      order) - level
        pos = fc >= 0.0
        a_new = np.where(pos, c, a)
        fa_new = np.where(pos, fc, fa)
        b_new = np.where(pos, b, c)
        fb_new = np.where(pos, fb, fc)
        # Illinois: halve the value kept at the stale end (the side most of the contour's
        # points moved last)
        fb_new = np.where(pos & (side == 1), 0.5 * fb_new, fb_new)
        fa_new = np.where(~pos & (side == -1), 0.5 * fa_new, fa_new)
        side = np.where(np.bincount(seg, pos, len(cross)) / n_seg >= 0.5, 1.0, -1.0)[seg]
        a, fa, b, fb = a_new, fa_new, b_new, fb_new
    denom = np.where(fa - fb != 0.0, fa - fb, 1.0)
    c = a + fa * (b - a) / denom
    res = pts + c[:, None] * nrm
    if not ok.all():  # no clean crossing (e.g. a shaded part): the gradient peak, else
        # the pixel edge half a pixel out, so that the contour keeps no gap (such points
        # are among those whose whole profile was sampled)
        g_out, g_ok, _ = _gradient_peak(prof, s, step, pts[rest], nrm[rest],
                                        (inside[rows] - outside[rows])[rest])
        fallback = pts + 0.5 * nrm
        fallback[rest] = np.where(g_ok[:, None], g_out, fallback[rest])
        res = np.where(ok[:, None], res, fallback)
    # edge width from the slope of the profile at the crossing
    h = 0.05
    du, dv = h * nrm[:, 0], h * nrm[:, 1]
    f1, f2 = sign * canvas_mid.sample(np.stack([res[:, 0] - du, res[:, 0] + du]),
                                      np.stack([res[:, 1] - dv, res[:, 1] + dv]), order)
    slope = (f1 - f2) / (2.0 * h)
    ends = np.concatenate([[0], np.cumsum(n_seg)]).astype(int)
    for i, k in enumerate(cross):
        mine = slice(int(ends[i]), int(ends[i + 1]))
        # (one level per contour but in the "local" mode: its median is that level)
        lev = np.median(level[mine]) if modes[k] == "local" else level[mine][0]
        out[k] = (res[mine] - canvas.origins[k], ok[mine], sign * float(lev),
                  _edge_width(contrast[mine], slope[mine], ok[mine]), modes[k])
    return out


#: Half-width (pixels) of the part of each point's profile, around the expected edge half
#: a pixel outside its boundary pixel, where :func:`_refine` first looks for the level
#: crossing: 17 of the 37 samples of the default profile. A point whose crossing it
#: settles (:func:`_bracket`) has the result of the whole profile; the others (none on
#: the default scene's images) have their whole profile sampled.
PROFILE_WINDOW = 2.0


def _bracket(prof, centre, level, contrast, d_out):
    """The level crossing of each profile nearest to the expected edge.

    ``prof`` (n, m): profile samples; ``centre`` (m - 1,): the distance of each interval
    between samples from the expected edge; ``d_out``: the least such distance of the
    intervals not in ``prof`` (inf: the whole profile). Returns the crossing interval
    ``j`` (last sample above the level before one below), whether it is clean (``ok``:
    a crossing, the profile reaching a quarter of the contrast beyond the level on both
    sides), the signed values ``prof - level`` at the interval's ends and whether the
    answer is the whole profile's (``settled``: a clean crossing nearer than ``d_out``,
    which no interval beyond can beat and whose extremes only grow with more samples).
    """
    above = prof - level[:, None] >= 0.0
    change = above[:, :-1] & ~above[:, 1:]
    score = np.where(change, centre[None, :], np.inf)
    j = np.argmin(score, axis=1)
    idx = np.arange(len(prof))
    best = score[idx, j]
    ok = np.isfinite(best)
    ok &= (prof.max(axis=1) - level > 0.25 * contrast) & (level - prof.min(axis=1) > 0.25
                                                           * contrast) & (contrast > 0.0)
    return j, ok, prof[idx, j] - level, prof[idx, j + 1] - level, ok & (best < d_out)


#: With ``level="auto"``, a contour whose object level (3 px inside the edge) varies by
#: more than this fraction of the contrast (10th to 90th percentile) is refined to the
#: gradient peak instead of the mid-level.
AUTO_SPREAD = 0.1


def _gradient_peak(prof, s, step, pts, nrm, contrast):
    """Edge at the maximum of the grey-level derivative along the normal (level-free).

    Returns the edge points, a mask of the points with a clean peak and the peak
    derivatives (grey levels per pixel).
    """
    n = len(pts)
    deriv = (prof[:, :-1] - prof[:, 1:]) / step  # at s + step / 2, positive across the edge
    sm = s[:-1] + 0.5 * step
    window = np.zeros(len(sm), dtype=bool)
    window[2:-2] = True  # the whole profile but its ends
    dw = np.where(window[None, :], deriv, -np.inf)
    j = np.clip(np.argmax(dw, axis=1), 1, deriv.shape[1] - 2)
    rows = np.arange(n)
    d0, d1, d2 = deriv[rows, j - 1], deriv[rows, j], deriv[rows, j + 1]
    curv = d0 - 2.0 * d1 + d2
    delta = np.where(curv < 0.0, 0.5 * (d0 - d2) / np.where(curv < 0.0, curv, -1.0), 0.0)
    ok = (curv < 0.0) & (np.abs(delta) <= 1.0) & (d1 > 0.0) & (contrast > 0.0)
    ok &= window[j - 1] & window[j + 1]
    c = sm[j] + np.clip(delta, -1.0, 1.0) * step
    peak = d1 - 0.25 * (d0 - d2) * delta  # parabola value at its vertex
    return pts + c[:, None] * nrm, ok, peak


def _edge_width(contrast: np.ndarray, slope: np.ndarray, ok: np.ndarray) -> float:
    """Edge width (standard deviation, pixels) from the slopes of a contour's profiles.

    A Gaussian edge of standard deviation ``w`` has slope ``contrast / (w sqrt(2 pi))``;
    the median over the points kept with a positive slope (NaN with fewer than 5).
    """
    good = ok & (slope > 0.0)
    return (float(np.median(contrast[good] / slope[good])) / math.sqrt(2.0 * math.pi)
            if good.sum() >= 5 else float("nan"))


def _curvature_shift(p: np.ndarray, variance: float) -> np.ndarray:
    """Undo the inward shift ``kappa w^2 / 2`` of the mid-level of a blurred curved edge.

    A kernel of variance ``w^2`` (per direction) moves the mid-level crossing of an edge
    of curvature ``kappa`` towards its centre of curvature by ``kappa w^2 / 2`` (first
    order). Curvature from the arc-length-smoothed polygon.
    """
    n = len(p)
    if n < 12 or not np.isfinite(variance) or variance <= 0.0:
        return p
    # smooth the coordinates along the contour (circular Gaussian over ~3 points)
    ps = ndimage.gaussian_filter1d(p, sigma=3.0, axis=0, mode="wrap")
    d1 = (_roll(ps, -1) - _roll(ps, 1)) / 2.0
    d2 = _roll(ps, -1) - 2.0 * ps + _roll(ps, 1)
    speed = np.linalg.norm(d1, axis=1)
    speed = np.where(speed > 1e-9, speed, 1e-9)
    kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed ** 3
    kappa = np.clip(kappa, -0.5, 0.5)
    nrm = np.stack([d1[:, 1], -d1[:, 0]], axis=1) / speed[:, None]
    return p + (0.5 * variance * kappa)[:, None] * nrm


def _drop_backtracks(p: np.ndarray) -> np.ndarray:
    """Remove points that step backwards along the contour (local folds) and duplicates."""
    for _ in range(5):
        n = len(p)
        if n < 8:
            break
        tang = _roll(p, -2) - _roll(p, 2)
        step = _roll(p, -1) - p
        back = np.einsum("ij,ij->i", tang, step) <= 1e-9
        if not back.any():
            break
        keep = ~_roll(back, 1)  # drop the point reached by a backward step
        p = p[keep]
    return p


def extract_contours(image, *, threshold: float | None = None, polarity: str = "auto",
                     min_area: float = 20.0, subpixel: bool = True, smooth_sigma: float = 1.0,
                     level="auto", border: str = "raise", expected: int | None = None,
                     interpolation: int = 3, curvature_correction: bool = True,
                     close_radius: int = 0, refine_sigma: float | None = None,
                     roi: bool = True) -> Contours:
    """Closed outer contours of the objects in a grey-level image, with sub-pixel edges.

    Parameters
    ----------
    image : array_like
        H x W grey image (float, in any range; uint8 and uint16 are scaled to [0, 1]) or
        H x W x 3 BGR colour image (converted to grey).
    threshold : float, optional
        Segmentation threshold in the image's grey-level units (after the uint scaling);
        Otsu's threshold of the smoothed image when None.
    polarity : {"auto", "bright", "dark"}
        Whether objects are brighter or darker than the background; ``"auto"`` takes the
        background to be the side of the threshold where most border pixels lie.
    min_area : float
        Components with a smaller pixel area are rejected as noise (square pixels).
    subpixel : bool
        Refine each boundary pixel to the sub-pixel edge (step 3 of the module doc).
        Without it the contour is the chain of boundary-pixel centres, about half a
        pixel inside the edge.
    smooth_sigma : float
        Gaussian smoothing (pixels) of the image used for segmentation and refinement
        (0: none). Smoothing removes the bias of interpolating a sharp edge and averages
        noise; a symmetric blur does not move the mid-level crossing of a straight edge.
        The mid-level crossing is found on a more smoothed copy (``refine_sigma``).
    refine_sigma : float, optional
        Gaussian smoothing (pixels) of the image on which the mid-level crossing of flat
        objects is found (modes ``"contour"``, ``"local"`` and a fixed level); ``None``:
        ``max(smooth_sigma, 1.5)``. The edge must be smooth enough for its cubic
        interpolation between pixels: on the default scene the refined points are 0.0087
        px RMS from the exact conics at 1.0 px of smoothing and 0.0046 px at 1.5 px
        (``experiments/bench_contours.py`` compares 0.7, 1.0, 1.5 and 2.0). The gradient
        peak (shaded objects) stays on the ``smooth_sigma`` image: its shading bias
        grows with the smoothing. At a concave corner (objects merged by occlusion) the
        curvature correction, proportional to the edge variance, moves the contour by up
        to about 0.1 px within 6 px of the corner at the default (0.05 px at 1.0).
    level : {"auto", "contour", "gradient", "local"} or float
        Where the sub-pixel edge is: ``"contour"`` the crossing of the mid-level between
        the object's level (median of its interior) and the background's (median of the
        pixels away from every object), the most accurate for flat objects;
        ``"gradient"`` the maximum of the grey-level derivative along the normal, free of
        levels, for shaded objects and photographs; ``"local"`` the crossing of a running
        median of per-point mid-levels; a number: that fixed grey level. ``"auto"``
        (default) takes ``"gradient"`` for a contour whose object level varies along it
        by more than :data:`AUTO_SPREAD` of the contrast, else ``"contour"``.
    border : {"raise", "keep", "drop"}
        What to do with a contour that touches the image border (its object is cut off
        and its tangents are wrong): raise :class:`ContourError` (default), keep it (see
        :attr:`Contours.cut_by_border`), or drop it.
    expected : int, optional
        Number of objects expected; a different number of contours raises
        :class:`ContourError` (objects merged by occlusion, out of view, or noise).
    interpolation : int
        Spline order (1 bilinear, 3 cubic) of the image interpolation for refinement.
    curvature_correction : bool
        Undo the ``kappa w^2 / 2`` shift of a blurred curved edge (module doc, step 3).
    close_radius : int
        Radius (pixels) of a morphological closing of the segmentation mask (0: none):
        joins the parts of an object split by dark shadows in a photograph (as the
        Middlebury recipe's dilate-then-erode); the refinement keeps the grey-level
        edge where there is one.
    roi : bool
        Refine each object on its region of interest: its bounding box grown by the
        reach of its samples, their cubic support, the prefilter's margin
        (:data:`ROI_MARGIN`) and the refinement smoothing's kernel (8 to 12 % of the
        pixels of a 320 x 240 image of the default scene each). ``False``: on the whole
        image, the reference; the points agree to about 1e-8 px.

    Returns
    -------
    Contours
        A list of ``(M, 2)`` float arrays of ``(u, v)`` pixel points, left to right.

    Raises
    ------
    ContourError
        for an empty, non-numeric, non-finite or uniform image, an image without any
        object, a contour cut by the border (``border="raise"``), or a contour count
        different from ``expected``.
    """
    img = _as_grey(image)
    H, W = img.shape
    if polarity not in ("auto", "bright", "dark"):
        raise ContourError(f"polarity must be 'auto', 'bright' or 'dark', got {polarity!r}")
    if border not in ("raise", "keep", "drop"):
        raise ContourError(f"border must be 'raise', 'keep' or 'drop', got {border!r}")
    if not (isinstance(smooth_sigma, (int, float)) and 0.0 <= smooth_sigma <= 20.0):
        raise ContourError(f"smooth_sigma must be in [0, 20] pixels, got {smooth_sigma!r}")
    if refine_sigma is None:
        refine_sigma = max(float(smooth_sigma), 1.5)
    if isinstance(refine_sigma, bool) or not (isinstance(refine_sigma, (int, float))
                                              and 0.0 <= refine_sigma <= 20.0):
        raise ContourError(f"refine_sigma must be in [0, 20] pixels, got {refine_sigma!r}")
    if isinstance(close_radius, bool) or not isinstance(close_radius, (int, np.integer)) or not (
            0 <= close_radius <= 100):
        raise ContourError(f"close_radius must be an integer in [0, 100], got {close_radius!r}")
    if not isinstance(roi, (bool, np.bool_)):
        raise ContourError(f"roi must be True or False, got {roi!r}")
    if interpolation not in (1, 3):
        raise ContourError(f"interpolation must be 1 or 3, got {interpolation!r}")
    if not (isinstance(level, (int, float))
            or level in ("auto", "contour", "local", "gradient")):
        raise ContourError("level must be 'auto', 'contour', 'gradient', 'local' or a "
                           "number, got "
                           f"{level!r}")
    lo, hi = float(img.min()), float(img.max())
    if hi - lo <= 1e-9 * max(1.0, abs(hi)):
        raise ContourError(f"the image is uniform (all pixels = {lo:.4g}): no object to "
                           "segment")
    img_s = _smoothed(img, smooth_sigma)
    if threshold is None:
        t = _otsu(img_s)
    else:
        if not isinstance(threshold, (int, float)) or not math.isfinite(threshold):
            raise ContourError(f"threshold must be a finite number, got {threshold!r}")
        t = float(threshold)
        if not lo < t < hi:
            raise ContourError(f"threshold {t:.4g} is outside the image's grey levels "
                               f"[{lo:.4g}, {hi:.4g}]: nothing to segment")
    if polarity == "auto":
        edge = np.concatenate([img_s[0], img_s[-1], img_s[:, 0], img_s[:, -1]])
        polarity = "bright" if np.mean(edge > t) < 0.5 else "dark"
    sign = 1.0 if polarity == "bright" else -1.0
    mask = (img_s > t) if sign > 0 else (img_s < t)
    if close_radius:
        k = int(close_radius)
        disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1))
        mask = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, disk,
                                borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    found, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                cv2.CHAIN_APPROX_NONE)
    reach = max(3.0, 3.0 * float(max(smooth_sigma, refine_sigma)))
    r_px = int(math.ceil(reach)) + 1
    # an object's samples lie within r_px of its boundary pixels, their cubic support 2 px
    # further; then the prefilter's margin and, for the refinement image, its blur
    separate_mid = refine_sigma != smooth_sigma
    margin = r_px + 2 + ROI_MARGIN + (_blur_radius(refine_sigma) + 1 if separate_mid else 0)
    whole = (slice(None), slice(None)), np.zeros(2)
    if subpixel and not roi:
        coeffs_image = _coefficients(img_s, interpolation)
        mid_image = (_coefficients(_smoothed(img, refine_sigma), interpolation)
                     if separate_mid else coeffs_image)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r_px + 1, 2 * r_px + 1))
    far = ~cv2.dilate(mask.astype(np.uint8), kernel).astype(bool)
    # background level: median of the pixels away from every object (signed: object high)
    bg = sign * float(np.median(img_s[far], overwrite_input=True)) if far.any() else None
    items, n_rejected = [], 0
    for c in found:
        pix = c[:, 0, :].astype(float)
        # the chain runs through boundary-pixel centres: add the half pixel outside it
        # (OpenCV's signed area of the integer chain is its shoelace area, exactly)
        oriented = float(cv2.contourArea(c, oriented=True))
        filled = abs(oriented) + 0.5 * len(pix)
        if filled < min_area or len(pix) < 5:
            n_rejected += 1
            continue
        cut = bool(np.any((pix[:, 0] <= 0) | (pix[:, 0] >= W - 1) | (pix[:, 1] <= 0)
                          | (pix[:, 1] >= H - 1)))
        pix = _orient(pix, oriented)
        region = None
        if subpixel:
            box, origin = _roi(c, margin, mask.shape) if roi else whole
            if roi:
                coeffs = _coefficients(img_s[box], interpolation)
                coeffs_mid = (_coefficients(_smoothed(np.ascontiguousarray(img[box]),
                                                      refine_sigma), interpolation)
                              if separate_mid else coeffs)
            else:
                coeffs, coeffs_mid = coeffs_image, mid_image
            filled_mask = np.zeros(coeffs.shape, np.uint8)
            cv2.drawContours(filled_mask, [c], 0, 1, thickness=cv2.FILLED,
                             offset=(-int(origin[0]), -int(origin[1])))
            core = cv2.erode(filled_mask, kernel).astype(bool)
            fg = sign * float(np.median(img_s[box][core])) if core.any() else None
            region = (coeffs, coeffs_mid, pix - origin, fg), origin
        items.append(dict(pixel=pix, cut=cut, region=region, level=t, frac=1.0, mode="pixel",
                          points=pix))
    if subpixel and items:
        refined = _refine([d["region"][0] for d in items], interpolation, sign, bg, level,
                          reach, 0.25)
        for d, (ref, ok, lev, width, mode) in zip(items, refined, strict=True):
            pts = _drop_backtracks(_orient(ref + d["region"][1]))
            if curvature_correction:
                pts = _curvature_shift(pts, width * width)
            d.update(points=pts, level=lev, frac=float(np.mean(ok)), mode=mode)
    for d in items:
        pts = d["points"]
        shoelace = signed_area(pts)
        area = abs(shoelace)
        m = cv2.moments(pts.astype(np.float32))
        centroid = (np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]]) if m["m00"] != 0
                    else pts.mean(axis=0))
        hull = cv2.convexHull(pts.astype(np.float32))
        hull_area = float(cv2.contourArea(hull))
        d.update(points=_orient(pts, shoelace), area=area, centroid=centroid,
                 solidity=area / hull_area if hull_area > 0 else 1.0)
    items.sort(key=lambda d: (d["centroid"][0], d["centroid"][1]))
    cut_items = [k for k, d in enumerate(items) if d["cut"]]
    if cut_items and border == "raise":
        desc = ", ".join(f"#{k} at (u, v) = ({items[k]['centroid'][0]:.0f}, "
                         f"{items[k]['centroid'][1]:.0f})" for k in cut_items)
        raise ContourError(f"{len(cut_items)} contour(s) cut by the image border ({desc}): "
                           "the object is not fully in view; pass border='keep' or 'drop' "
                           "to accept or ignore it")
    if border == "drop":
        items = [d for d in items if not d["cut"]]
    if not items:
        raise ContourError(
            f"no object found in the {W}x{H} image (threshold {t:.4g}, polarity {polarity}, "
            f"{n_rejected} component(s) smaller than min_area = {min_area} px^2)")
    if expected is not None and len(items) != expected:
        raise ContourError(
            f"found {len(items)} contour(s), expected {expected}: objects may be merged by "
            "occlusion, out of view, or split by noise (solidity of the contours: "
            + ", ".join(f"{d['solidity']:.2f}" for d in items) + ")")
    out = Contours(d["points"] for d in items)
    out.threshold = t
    out.polarity = polarity
    out.levels = [d["level"] for d in items]
    out.level_modes = [d["mode"] for d in items]
    out.cut_by_border = [d["cut"] for d in items]
    out.areas = [d["area"] for d in items]
    out.centroids = [d["centroid"] for d in items]
    out.solidity = [d["solidity"] for d in items]
    out.refined_fraction = [d["frac"] for d in items]
    out.n_rejected = n_rejected
    out.pixel_contours = [d["pixel"] for d in items]
    return out


def _centroid(p: np.ndarray) -> np.ndarray:
    u, v = p[:, 0], p[:, 1]
    un, vn = np.roll(u, -1), np.roll(v, -1)
    cross = u * vn - un * v
    a = 0.5 * cross.sum()
    if abs(a) < 1e-12:
        return p.mean(axis=0)
    return np.array([((u + un) * cross).sum(), ((v + vn) * cross).sum()]) / (6.0 * a)


def match_contours(contours_a, contours_d, *, rule: str = "order",
                   min_separation: float = 3.0) -> list[tuple[int, int]]:
    """Pair the objects of two views (the paper's "simple procedure", Section 6.1.2).

    Parameters
    ----------
    contours_a, contours_d : sequence of (M, 2) arrays
        Contours of the actual and desired views, pixels.
    rule : {"order", "area"}
        ``"order"``: the k-th contour from the left in one view is the k-th from the
        left in the other (centroid u). It fails when a camera crosses the vertical plane
        through two objects between the views (they swap sides in the image).
        ``"area"``: the k-th largest with the k-th largest; fails for objects of similar
        image size or strongly changed distances.
    min_separation : float
        With ``"order"``, centroids (or, with ``"area"``, square roots of areas) closer
        than this (pixels) in either view make the pairing ambiguous: ContourError.

    Returns
    -------
    list of (int, int)
        ``(i_a, i_d)`` index pairs, sorted by ``i_a``.

    Raises
    ------
    ContourError
        for different numbers of contours in the two views, empty views, or an
        ambiguous order.
    """
    if rule not in ("order", "area"):
        raise ContourError(f"rule must be 'order' or 'area', got {rule!r}")
    na, nd = len(contours_a), len(contours_d)
    if na == 0 or nd == 0:
        raise ContourError(f"cannot match objects: view a has {na} contour(s), view d {nd}")
    if na != nd:
        raise ContourError(
            f"cannot match objects: the actual view has {na} contour(s) and the desired view "
            f"{nd} (an object out of view, occluded or merged with another)")
    keys = []
    for name, cs in (("actual", contours_a), ("desired", contours_d)):
        pts = [np.asarray(c, dtype=float) for c in cs]
        for k, p in enumerate(pts):
            if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
                raise ContourError(f"{name} contour #{k} must be an (M >= 3, 2) array, got "
                                   f"shape {p.shape}")
        if rule == "order":
            key = np.array([_centroid(p)[0] for p in pts])
        else:
            key = -np.sqrt(np.array([abs(signed_area(p)) for p in pts]))
        srt = np.sort(key)
        if len(srt) > 1 and np.min(np.diff(srt)) < min_separation:
            what = "centroids u" if rule == "order" else "sizes (sqrt area)"
            raise ContourError(f"ambiguous correspondence in the {name} view: two contours "
                               f"have {what} within {min_separation} px")
        keys.append(key)
    ra, rd = np.argsort(keys[0], kind="stable"), np.argsort(keys[1], kind="stable")
    return sorted((int(i), int(j)) for i, j in zip(ra, rd, strict=True))
