"""Textured non-planar scenes and a small ray caster (pure numpy + ``cv2.remap``).

The same :func:`intersect` renders the images and decides which ground-truth points are
visible, so the GT is exact for the images by construction: every GT point is a 3-D surface
point projected with float64 cameras, and it is visible (first hit) from both cameras.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Union

import numpy as np

from .camera import Camera


@dataclass(frozen=True)
class Quad:
    """The parallelogram ``origin + a * edge_u + b * edge_v``, ``a, b`` in [0, 1].

    The texture ``texture`` is laid over it with ``a`` running along the texture's columns and
    ``b`` along its rows; ``repeat`` = (ru, rv) tiles it (1, 1: the whole image once)."""

    origin: tuple[float, float, float]
    edge_u: tuple[float, float, float]
    edge_v: tuple[float, float, float]
    texture: str
    repeat: tuple[float, float] = (1.0, 1.0)


@dataclass(frozen=True)
class Cylinder:
    """The side of an upright cylinder (axis along world z) standing on ``base`` = (x, y, z0).

    The texture wraps once around it, its seam at azimuth ``seam_deg`` (world x axis = 0)."""

    base: tuple[float, float, float]
    radius: float
    height: float
    texture: str
    seam_deg: float = 0.0


@dataclass(frozen=True)
class Disc:
    """A horizontal disc (e.g. a cylinder's lid) of ``radius`` centred at ``center``."""

    center: tuple[float, float, float]
    radius: float
    texture: str


Primitive = Union[Quad, Cylinder, Disc]


@dataclass(frozen=True)
class Hits:
    """Nearest ray hits. N rays.

    Attributes:
        t: (N,) distance along the (unit) ray; ``inf`` where nothing is hit.
        prim: (N,) index of the primitive hit, -1 where none.
        uv: (N, 2) texture coordinates in [0, 1] x [0, 1] (times ``repeat`` for quads).
        normal: (N, 3) unit surface normal facing the ray's origin.
    """

    t: np.ndarray
    prim: np.ndarray
    uv: np.ndarray
    normal: np.ndarray


# Each _hit_* takes rays of any leading shape (..., 3) and returns t (...), uv (..., 2) and
# normal (..., 3), in the rays' dtype; t is inf where the ray misses.

def _hit_quad(q: Quad, o: np.ndarray, d: np.ndarray):
    dt = d.dtype
    p0, eu, ev = (np.asarray(v, dtype=np.float64) for v in (q.origin, q.edge_u, q.edge_v))
    n = np.cross(eu, ev)
    cu, cv = np.cross(ev, n), np.cross(n, eu)
    rel0 = np.asarray(o, dtype=np.float64) - p0
    # o + t d = p0 + a eu + b ev, solved for t, a, b in closed form (a, b affine in t)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (-(rel0 @ n) / (d @ n.astype(dt))).astype(dt, copy=False)
    a = dt.type((rel0 @ cu) / (eu @ cu)) + t * (d @ (cu / (eu @ cu)).astype(dt))
    b = dt.type((rel0 @ cv) / (ev @ cv)) + t * (d @ (cv / (ev @ cv)).astype(dt))
    ok = (t > 1e-9) & (a >= 0) & (a <= 1) & (b >= 0) & (b <= 1)
    uv = np.stack([a * dt.type(q.repeat[0]), b * dt.type(q.repeat[1])], axis=-1)
    normal = np.broadcast_to((n / np.linalg.norm(n)).astype(dt), d.shape)
    return np.where(ok, t, dt.type(np.inf)), uv, normal


def _hit_cylinder(c: Cylinder, o: np.ndarray, d: np.ndarray):
    o = o.astype(d.dtype)
    cx, cy, z0 = (d.dtype.type(v) for v in c.base)
    ox, oy = o[0] - cx, o[1] - cy
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    A = dx * dx + dy * dy
    B = 2 * (dx * ox + dy * oy)
    C = ox * ox + oy * oy - c.radius ** 2
    disc = B * B - 4 * A * C
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (-B - np.sqrt(np.maximum(disc, 0))) / (2 * A)  # the near (outer) wall only
    px, py, pz = o[0] + t * dx, o[1] + t * dy, o[2] + t * dz
    ok = (disc > 0) & (A > 1e-12) & (t > 1e-9) & (pz >= z0) & (pz <= z0 + c.height)
    phi = np.arctan2(py - cy, px - cx)
    u = np.mod(phi - np.radians(c.seam_deg), 2 * np.pi) / (2 * np.pi)
    v = 1.0 - (pz - z0) / c.height
    normal = np.stack([(px - cx) / c.radius, (py - cy) / c.radius, np.zeros_like(t)], axis=-1)
    return np.where(ok, t, np.inf), np.stack([u, v], axis=-1).astype(d.dtype), normal.astype(d.dtype)


def _hit_disc(c: Disc, o: np.ndarray, d: np.ndarray):
    o = o.astype(d.dtype)
    cx, cy, cz = (d.dtype.type(v) for v in c.center)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (cz - o[2]) / d[..., 2]
    px, py = o[0] + t * d[..., 0], o[1] + t * d[..., 1]
    ok = np.isfinite(t) & (t > 1e-9) & ((px - cx) ** 2 + (py - cy) ** 2 <= c.radius ** 2)
    uv = np.stack([(px - cx) / (2 * c.radius) + 0.5, 0.5 - (py - cy) / (2 * c.radius)], axis=-1)
    normal = np.broadcast_to(np.array([0.0, 0.0, 1.0], dtype=d.dtype), d.shape)
    return np.where(ok, t, np.inf), uv.astype(d.dtype), normal


_HIT = {Quad: _hit_quad, Cylinder: _hit_cylinder, Disc: _hit_disc}


def _corners(p: Primitive) -> np.ndarray:
    """(M, 3) world points whose convex hull holds ``p`` (for screen-space culling)."""
    if isinstance(p, Quad):
        o, u, v = (np.asarray(x, dtype=np.float64) for x in (p.origin, p.edge_u, p.edge_v))
        return np.stack([o, o + u, o + v, o + u + v])
    if isinstance(p, Cylinder):
        (x, y, z), r, h = p.base, p.radius, p.height
    else:
        (x, y, z), r, h = p.center, p.radius, 0.0
    return np.array([[x + sx * r, y + sy * r, z + sz * h] for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)])


Region = tuple  # a tuple of slices into the rays' leading dimensions


def intersect(prims: tuple[Primitive, ...], origin: np.ndarray, dirs: np.ndarray,
              regions: list[Region | None] | None = None) -> Hits:
    """Nearest hit of the rays ``origin + t * dirs`` ((3,) and (..., 3) unit, world) with
    ``prims``. Hits arrays have the rays' leading shape.

    ``regions[k]``, where given, is the only part of the ray array (a tuple of slices) whose
    rays can hit primitive k (a speed-up for pixel grids; None: all rays)."""
    o = np.asarray(origin, dtype=np.float64)
    d = np.asarray(dirs)
    lead = d.shape[:-1]
    best_t = np.full(lead, np.inf, dtype=d.dtype)
    prim = np.full(lead, -1, dtype=np.int64)
    everything = (Ellipsis,)
    regions = regions if regions is not None else [None] * len(prims)
    regions = [everything if r is None else r for r in regions]
    for k, p in enumerate(prims):
        r = regions[k]
        t = _HIT[type(p)](p, o, d[r])[0]
        bt, pr = best_t[r], prim[r]  # views: writing them writes best_t and prim
        closer = t < bt
        bt[closer] = t[closer]
        pr[closer] = k
    uv = np.zeros(lead + (2,), dtype=d.dtype)
    normal = np.zeros(lead + (3,), dtype=d.dtype)
    for k, p in enumerate(prims):
        r = regions[k]
        mine = prim[r] == k
        if mine.any():
            _, puv, pn = _HIT[type(p)](p, o, d[r][mine])
            uv[r][mine] = puv
            normal[r][mine] = pn
    facing = np.where((normal * d).sum(axis=-1, keepdims=True) > 0, -1.0, 1.0).astype(d.dtype)
    return Hits(best_t, prim, uv, normal * facing)


@dataclass(frozen=True)
class Lighting:
    """Lambertian shading: ``albedo * colour * (ambient + diffuse * max(0, n . l))``.

    Attributes:
        direction: (3,) towards the light (world, need not be unit).
        ambient, diffuse: weights.
        colour: (r, g, b) gain of the light.
        sky_top, sky_horizon: (r, g, b) of the background where no surface is hit.
    """

    direction: tuple[float, float, float] = (0.4, -0.5, 1.0)
    ambient: float = 0.45
    diffuse: float = 0.65
    colour: tuple[float, float, float] = (1.0, 1.0, 1.0)
    sky_top: tuple[float, float, float] = (0.55, 0.70, 0.92)
    sky_horizon: tuple[float, float, float] = (0.88, 0.90, 0.93)


@dataclass(frozen=True)
class Scene:
    """Primitives, and for each texture name the (H, W, 3) float32 image in [0, 1]."""

    prims: tuple[Primitive, ...]
    textures: Mapping[str, np.ndarray] = field(compare=False)


def _sample_texture(tex: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear samples (M, 3) of ``tex`` at texture coordinates ``uv`` (M, 2), wrapping."""
    import cv2

    h, w = tex.shape[:2]
    # uv in [0, 1] spans the texture's full extent (corner convention); remap wants centres.
    mx = (uv[:, 0] * w - 0.5).astype(np.float32).reshape(1, -1)
    my = (uv[:, 1] * h - 0.5).astype(np.float32).reshape(1, -1)
    chunks = []
    step = 30000  # remap's maps must stay below SHRT_MAX wide
    for s in range(0, mx.shape[1], step):
        out = cv2.remap(tex, mx[:, s:s + step], my[:, s:s + step], cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_WRAP)
        chunks.append(out.reshape(-1, 3))
    return np.concatenate(chunks, axis=0) if chunks else np.zeros((0, 3), np.float32)


def pixel_rays(cam: Camera) -> np.ndarray:
    """(H, W, 3) float32 unit world rays through the pixel centres."""
    M = (cam.R_cam_from_world.T @ np.linalg.inv(cam.K)).astype(np.float32)  # world_dir_from_pixel
    xs = np.arange(cam.width, dtype=np.float32) + 0.5
    ys = np.arange(cam.height, dtype=np.float32) + 0.5
    d = xs[None, :, None] * M[:, 0] + ys[:, None, None] * M[:, 1] + M[:, 2]
    d /= np.sqrt(np.einsum("ijk,ijk->ij", d, d))[:, :, None]
    return d


def render(scene: Scene, cam: Camera, light: Lighting, *, supersample: int = 1) -> np.ndarray:
    """Render ``scene`` from ``cam``: (H, W, 3) float32 in [0, 1] (display values).

    With ``supersample`` = s > 1 each pixel averages s^2 rays on a regular sub-grid
    (anti-aliasing, s^2 times slower)."""
    import cv2

    ss = int(supersample)
    big = cam.scaled(cam.width * ss, cam.height * ss)
    dirs = pixel_rays(big)
    regions = [_screen_region(p, big) for p in scene.prims]
    hits = intersect(scene.prims, big.center, dirs, regions)
    # background: a sky gradient by ray elevation
    top, hor = (np.asarray(c, dtype=np.float32) for c in (light.sky_top, light.sky_horizon))
    img = hor + np.clip(dirs[:, :, 2:3], 0.0, 1.0) * (top - hor)
    l = np.asarray(light.direction, dtype=np.float32)
    l = l / np.linalg.norm(l)
    colour = np.asarray(light.colour, dtype=np.float32)
    for k, p in enumerate(scene.prims):
        r = (Ellipsis,) if regions[k] is None else regions[k]
        mine = hits.prim[r] == k
        if not mine.any():
            continue
        shade = np.float32(light.ambient) + np.float32(light.diffuse) * np.clip(hits.normal[r][mine] @ l, 0.0, None)
        albedo = _sample_texture(scene.textures[p.texture], hits.uv[r][mine])
        img[r][mine] = albedo * (shade[:, None] * colour)
    if ss > 1:
        img = cv2.resize(img, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
    return np.clip(img, 0.0, 1.0)


def _screen_region(p: Primitive, cam: Camera) -> Region | None:
    """The (rows, cols) slices of the screen rectangle that holds ``p``'s projection, or None
    (the whole image) where part of it lies behind the camera."""
    xy, depth = cam.project(_corners(p))
    if (depth <= 1e-6).any():
        return None
    x0, y0 = np.floor(xy.min(axis=0)).astype(int) - 1
    x1, y1 = np.ceil(xy.max(axis=0)).astype(int) + 1
    x0, x1 = max(x0, 0), min(x1, cam.width)
    y0, y1 = max(y0, 0), min(y1, cam.height)
    return (slice(y0, max(y0, y1)), slice(x0, max(x0, x1)))


def box(center, size, textures: tuple[str, str, str, str, str], *, yaw_deg: float = 0.0) -> tuple[Quad, ...]:
    """The four walls and the roof of a box standing on the plane z = center[2] - size[2] / 2.

    ``textures`` = (front -y, right +x, back +y, left -x, roof); ``yaw_deg`` turns it about z.
    Wall textures run left to right as seen from outside, top row at the top."""
    c = np.asarray(center, dtype=np.float64)
    sx, sy, sz = (s / 2 for s in size)
    cz, sz_ = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    Rz = np.array([[cz, -sz_, 0], [sz_, cz, 0], [0, 0, 1.0]])

    def w(v):  # local -> world
        return tuple(float(x) for x in (Rz @ np.asarray(v, dtype=np.float64) + c))

    def e(v):  # local edge -> world edge
        return tuple(float(x) for x in (Rz @ np.asarray(v, dtype=np.float64)))

    down = (0, 0, -2 * sz)
    return (
        Quad(w((-sx, -sy, sz)), e((2 * sx, 0, 0)), e(down), textures[0]),
        Quad(w((sx, -sy, sz)), e((0, 2 * sy, 0)), e(down), textures[1]),
        Quad(w((sx, sy, sz)), e((-2 * sx, 0, 0)), e(down), textures[2]),
        Quad(w((-sx, sy, sz)), e((0, -2 * sy, 0)), e(down), textures[3]),
        Quad(w((-sx, sy, sz)), e((2 * sx, 0, 0)), e((0, -2 * sy, 0)), textures[4]),
    )


def ground(half: float, texture: str, *, z: float = 0.0, repeat: float = 1.0) -> Quad:
    """A square of side ``2 * half`` at height ``z``, centred on the z axis."""
    return Quad((-half, half, z), (2 * half, 0.0, 0.0), (0.0, -2 * half, 0.0), texture, (repeat, repeat))
