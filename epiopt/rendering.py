r"""Camera images of a scene: grey-level rendering with exact anti-aliasing.

Pixel convention (as OpenCV): ``(u, v)``, u right, v down; the centre of pixel
``image[r, c]`` is at ``(u, v) = (c, r)`` and the pixel covers
``[c - 0.5, c + 0.5] x [r - 0.5, r + 0.5]``. The contours extracted from these images
(:mod:`epiopt.imaging`) use the same convention.

Rendering (:func:`render`)
--------------------------
Grey-level images, float64 in [0, 1] (or uint8 on request): objects of grey level
``albedo`` over a background, with exact anti-aliasing. Each pixel is split into
``supersample x supersample`` sub-pixels; the part of a sub-pixel covered by an object is
computed analytically from the exact apparent contour (:class:`epiopt.scene.Conic`):
the fraction of a square cut off by the tangent line of the contour (the box-filter
coverage of a straight edge). For a curved edge this overestimates the covered area
by about ``kappa h^3 / 12`` per edge sub-pixel of side ``h``, an outward shift of the
edge of ``kappa h^2 / 12``: 0.004 px at ``supersample=1`` for a contour of radius
20 px, 2.6e-4 px at the default ``supersample=4``. The
ray of each sub-pixel is intersected with every quadric (in the object's unit-sphere
frame) for its depth and normal: the depth orders the objects front to back (occlusion,
composited sub-pixel by sub-pixel), the normal gives optional Lambertian shading. Only
the bounding boxes of the contours are computed, and an object whose box meets no other
is split into sub-pixels only where its contour crosses a pixel (1 to 2 ms for the
default scene at ``supersample=4``); then an optional Gaussian blur and seeded Gaussian
pixel noise are applied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .errors import SceneError
from .geometry import PlanarPose, camera_rotation
from .scene import Scene

__all__ = [
    "coverage_maps",
    "render",
    "square_coverage",
]

#: Default light direction (world frame, pointing towards the light): from above, a
#: little from the side, so that the tops of the objects are brighter.
DEFAULT_LIGHT = (0.3, -0.2, 1.0)


def square_coverage(distance, nu, nv, size: float = 1.0) -> np.ndarray:
    """Fraction of an axis-aligned square covered by a half-plane (vectorised).

    Parameters
    ----------
    distance : array_like
        Signed distance from the square's centre to the edge line, pixels, positive
        when the centre is outside the half-plane.
    nu, nv : array_like
        Unit normal of the edge line (any sign).
    size : float
        Side of the square, pixels.

    Returns
    -------
    ndarray
        The covered fraction in [0, 1]: the distribution function of ``n . q`` for ``q``
        uniform in the square (a trapezoidal density), at ``-distance``.
    """
    a = 0.5 * size * np.maximum(np.abs(nu), np.abs(nv))
    b = 0.5 * size * np.minimum(np.abs(nu), np.abs(nv))
    z = -np.abs(np.asarray(distance, dtype=float))  # evaluate for z <= 0, mirror after
    safe_b = np.where(b > 1e-12, b, 1.0)
    corner = np.where(b > 1e-12, (z + a + b) ** 2 / (8.0 * a * safe_b), 0.0)
    linear = (z + a) / (2.0 * a)
    g = np.where(z <= -(a + b), 0.0, np.where(z <= -(a - b), corner, linear))
    g = np.clip(g, 0.0, 0.5)
    return np.where(np.asarray(distance) <= 0.0, 1.0 - g, g)


@dataclass
class _Layer:
    alpha: np.ndarray
    depth: np.ndarray
    intensity: np.ndarray


def _object_layer(scene: Scene, pose: PlanarPose, index: int, conic, uu: np.ndarray,
                  vv: np.ndarray, sub: float, shading: float, light: np.ndarray,
                  need_depth: bool = True) -> _Layer:
    """Coverage, depth and grey level of one object on a grid of sub-pixel centres."""
    cam = scene.camera
    obj = scene.objects[index]
    # Analytic coverage from the exact contour: first-order signed distance f / |grad f|.
    C = conic.matrix
    gu = 2.0 * (C[0, 0] * uu + C[0, 1] * vv + C[0, 2])
    gv = 2.0 * (C[1, 0] * uu + C[1, 1] * vv + C[1, 2])
    gn = np.hypot(gu, gv)
    gn = np.where(gn > 0.0, gn, 1.0)
    alpha = square_coverage(conic(uu, vv) / gn, gu / gn, gv / gn, sub)
    if not need_depth and shading == 0.0:
        return _Layer(alpha, None, np.full_like(alpha, obj.albedo))
    # Ray / quadric intersection in the object's unit-sphere frame.
    Rwc = camera_rotation(pose.alpha)
    Rob = obj.rotation
    Sinv = 1.0 / obj.semi_axes_array
    M = Sinv[:, None] * Rob.T  # world -> unit-sphere coordinates
    N = M @ Rwc
    o = M @ (np.array([pose.x, pose.y, 0.0]) - obj.center)
    x = (uu - cam.u0) / cam.fu
    y = (vv - cam.v0) / cam.fv
    d = [N[i, 0] * x + N[i, 1] * y + N[i, 2] for i in range(3)]
    qa = d[0] ** 2 + d[1] ** 2 + d[2] ** 2
    qb = o[0] * d[0] + o[1] * d[1] + o[2] * d[2]
    qc = float(o @ o) - 1.0
    disc = qb * qb - qa * qc
    t = (-qb - np.sqrt(np.maximum(disc, 0.0))) / qa  # depth along the optical axis, m
    if shading > 0.0:
        # normal: grad of |M (X - c)|^2 is M^T y (world frame)
        p = [o[i] + t * d[i] for i in range(3)]
        n = [M[0, j] * p[0] + M[1, j] * p[1] + M[2, j] * p[2] for j in range(3)]
        nn = np.sqrt(n[0] ** 2 + n[1] ** 2 + n[2] ** 2)
        lam = np.maximum((n[0] * light[0] + n[1] * light[1] + n[2] * light[2]) / nn, 0.0)
        intensity = obj.albedo * ((1.0 - shading) + shading * lam)
    else:
        intensity = np.full_like(t, obj.albedo)
    return _Layer(alpha, t, intensity)


def _single_object(scene, pose, index, conic, r0, r1, c0, c1, s, shading, light, bg):
    """Grey levels and coverage of one object alone in its box (h, w).

    Pixels whose centre is more than 0.9 px from the contour are wholly inside or
    outside (a pixel's half-diagonal is 0.71 px); only the others are split into
    ``s x s`` sub-pixels. The coverage is the same as when splitting every pixel; with
    shading, the grey level of an inner pixel is taken at its centre.
    """
    uu, vv = np.meshgrid(np.arange(c0, c1, dtype=float), np.arange(r0, r1, dtype=float))
    C = conic.matrix
    gu = 2.0 * (C[0, 0] * uu + C[0, 1] * vv + C[0, 2])
    gv = 2.0 * (C[1, 0] * uu + C[1, 1] * vv + C[1, 2])
    gn = np.hypot(gu, gv)
    dist = conic(uu, vv) / np.where(gn > 0.0, gn, 1.0)
    edge = np.abs(dist) < 0.9
    inside = (dist < 0.0) & ~edge
    cover = inside.astype(float)
    col = np.full(uu.shape, bg)
    if inside.any():
        lay = _object_layer(scene, pose, index, conic, uu[inside], vv[inside], 1.0, shading,
                            light, need_depth=False)
        col[inside] = lay.intensity
    if edge.any():
        offs = (np.arange(s) + 0.5) / s - 0.5
        ou, ov = np.meshgrid(offs, offs)
        su = uu[edge][:, None] + ou.ravel()[None, :]
        sv = vv[edge][:, None] + ov.ravel()[None, :]
        lay = _object_layer(scene, pose, index, conic, su, sv, 1.0 / s, shading, light,
                            need_depth=False)
        a = lay.alpha.mean(axis=1)
        cover[edge] = a
        col[edge] = (lay.alpha * lay.intensity).mean(axis=1) + (1.0 - a) * bg
    return col, cover


def _visible_objects(scene: Scene, pose: PlanarPose):
    """(index, conic, pixel bbox) of the objects in front of the camera that reach the image."""
    cam = scene.camera
    out = []
    for i, obj in enumerate(scene.objects):
        zmin, zmax = obj.depth_range(pose)
        if zmax <= 0.0:
            continue  # wholly behind the camera: not in the image
        scene._check_in_front(pose, i, obj)  # straddling / camera inside: SceneError
        conic = scene.apparent_contour(pose, i)
        u0, u1, v0, v1 = conic.bbox()
        c0 = max(int(math.floor(u0 - 1.0)), 0)
        c1 = min(int(math.ceil(u1 + 1.0)) + 1, cam.width)
        r0 = max(int(math.floor(v0 - 1.0)), 0)
        r1 = min(int(math.ceil(v1 + 1.0)) + 1, cam.height)
        if c1 > c0 and r1 > r0:
            out.append((i, conic, [r0, r1, c0, c1]))
    return out


def _groups(items):
    """Merge objects whose pixel boxes overlap (they are composited together)."""
    groups = [[it] for it in items]
    merged = True
    while merged:
        merged = False
        for a in range(len(groups)):
            for b in range(a + 1, len(groups)):
                ba = _union_box(groups[a])
                bb = _union_box(groups[b])
                if ba[0] < bb[1] and bb[0] < ba[1] and ba[2] < bb[3] and bb[2] < ba[3]:
                    groups[a] = groups[a] + groups.pop(b)
                    merged = True
                    break
            if merged:
                break
    return groups


def _union_box(group):
    boxes = np.array([g[2] for g in group])
    return [boxes[:, 0].min(), boxes[:, 1].max(), boxes[:, 2].min(), boxes[:, 3].max()]


def _check_render_args(supersample, shading, blur_sigma, noise_sigma, light):
    if isinstance(supersample, bool) or int(supersample) != supersample or not (
            1 <= int(supersample) <= 16):
        raise SceneError(f"supersample must be an integer from 1 to 16, got {supersample!r}")
    for name, v, hi in (("shading", shading, 1.0), ("blur_sigma", blur_sigma, 50.0),
                        ("noise_sigma", noise_sigma, 10.0)):
        if not isinstance(v, (int, float, np.floating)) or not math.isfinite(v) or not (
                0.0 <= v <= hi):
            raise SceneError(f"{name} must be a number in [0, {hi}], got {v!r}")
    light = np.asarray(light, dtype=float)
    if light.shape != (3,) or not np.all(np.isfinite(light)) or np.linalg.norm(light) == 0:
        raise SceneError(f"light must be a non-zero 3-vector (world frame), got {light!r}")
    return int(supersample), light / np.linalg.norm(light)


def _rasterize(scene: Scene, pose: PlanarPose, supersample: int, shading: float,
               light: np.ndarray, background: float):
    """Noise-free image and per-object visible coverage (K, H, W)."""
    cam = scene.camera
    image = np.full((cam.height, cam.width), background, dtype=float)
    cover = np.zeros((len(scene.objects), cam.height, cam.width))
    s = supersample
    sub = 1.0 / s
    offs = (np.arange(s) + 0.5) * sub - 0.5
    for group in _groups(_visible_objects(scene, pose)):
        r0, r1, c0, c1 = _union_box(group)
        h, w = r1 - r0, c1 - c0
        if len(group) == 1:  # one object: sub-pixels only where the edge crosses a pixel
            i, conic, _ = group[0]
            col, vis1 = _single_object(scene, pose, i, conic, r0, r1, c0, c1, s, shading,
                                       light, background)
            image[r0:r1, c0:c1] = col
            cover[i, r0:r1, c0:c1] = vis1
            continue
        uu = (np.arange(c0, c1)[:, None] + offs[None, :]).ravel()
        vv = (np.arange(r0, r1)[:, None] + offs[None, :]).ravel()
        uu, vv = np.meshgrid(uu, vv)
        layers = [_object_layer(scene, pose, i, conic, uu, vv, sub, shading, light)
                  for i, conic, _ in group]
        # several objects: front-to-back compositing per sub-pixel (occlusion)
        depth = np.stack([lay.depth for lay in layers])
        order = np.argsort(depth, axis=0)
        alpha = np.take_along_axis(np.stack([lay.alpha for lay in layers]), order, 0)
        inten = np.take_along_axis(np.stack([lay.intensity for lay in layers]), order, 0)
        trans = np.ones_like(uu)
        col = np.zeros_like(uu)
        vis_sorted = []
        for k in range(len(layers)):
            wk = alpha[k] * trans
            col += wk * inten[k]
            vis_sorted.append(wk)
            trans = trans * (1.0 - alpha[k])
        col += trans * background
        vis_sorted = np.stack(vis_sorted)
        vis_arr = np.empty_like(vis_sorted)
        np.put_along_axis(vis_arr, order, vis_sorted, 0)
        vis = list(vis_arr)
        image[r0:r1, c0:c1] = col.reshape(h, s, w, s).mean(axis=(1, 3))
        for (i, _, _), v in zip(group, vis, strict=True):
            cover[i, r0:r1, c0:c1] = v.reshape(h, s, w, s).mean(axis=(1, 3))
    return image, cover


def render(scene: Scene, pose: PlanarPose, *, supersample: int = 4, shading: float = 0.0,
           light=DEFAULT_LIGHT, background: float | None = None, blur_sigma: float = 0.0,
           noise_sigma: float = 0.0, seed=None, dtype=np.float64) -> np.ndarray:
    """Render the grey-level camera image of a scene from a planar pose.

    Parameters
    ----------
    scene : Scene
    pose : PlanarPose
        Camera pose (world frame).
    supersample : int
        Sub-pixels per pixel side (1..16). The object/background edges are nearly exact
        for any value (analytic coverage, see the module doc); more sub-pixels refine
        the occlusion boundaries between objects and the shading.
    shading : float
        Strength of Lambertian shading in [0, 1]: an object's grey level is
        ``albedo * (1 - shading + shading * max(0, n . light))``. 0 gives flat objects.
    light : (3,) array_like
        Direction towards the light, world frame (normalised here).
    background : float, optional
        Background grey level in [0, 1]; the scene's (``[render] background``) if None.
    blur_sigma : float
        Standard deviation of a Gaussian blur applied to the image, pixels (0: none).
    noise_sigma : float
        Standard deviation of additive Gaussian pixel noise, in grey-level units of the
        [0, 1] image (1/255 is one 8-bit grey level); applied after the blur.
    seed : int or numpy Generator, optional
        Seed of the noise.
    dtype : numpy dtype
        ``np.float64`` (default: values in [0, 1]) or ``np.uint8`` (rounded ``255 x``).

    Returns
    -------
    ndarray, shape (height, width)
        The image. Objects wholly behind the camera are not drawn.

    Raises
    ------
    SceneError
        for bad arguments, or an object straddling the camera plane or containing the
        camera centre (its image is not bounded by a closed contour).
    """
    supersample, light = _check_render_args(supersample, shading, blur_sigma, noise_sigma,
                                            light)
    bg = scene.background if background is None else float(background)
    if not 0.0 <= bg <= 1.0:
        raise SceneError(f"background must be a grey level in [0, 1], got {background!r}")
    image, _ = _rasterize(scene, pose, supersample, float(shading), light, bg)
    if blur_sigma > 0.0:
        image = cv2.GaussianBlur(image, (0, 0), sigmaX=float(blur_sigma),
                                 borderType=cv2.BORDER_REPLICATE)
    if noise_sigma > 0.0:
        rng = np.random.default_rng(seed)
        image = image + rng.normal(0.0, float(noise_sigma), image.shape)
    image = np.clip(image, 0.0, 1.0)
    if np.dtype(dtype) == np.uint8:
        return np.round(image * 255.0).astype(np.uint8)
    if np.dtype(dtype) != np.float64:
        raise SceneError(f"dtype must be float64 or uint8, got {dtype!r}")
    return image


def coverage_maps(scene: Scene, pose: PlanarPose, *, supersample: int = 4) -> np.ndarray:
    """Visible fraction of each pixel covered by each object, shape (n_objects, H, W).

    Occlusion is taken into account (an object hidden behind another has coverage 0
    there), so ``coverage_maps(...).sum(0) <= 1``; ``argmax`` over the first axis where
    the sum is positive is a label image.
    """
    supersample, light = _check_render_args(supersample, 0.0, 0.0, 0.0, DEFAULT_LIGHT)
    _, cover = _rasterize(scene, pose, supersample, 0.0, light, 0.0)
    return cover
