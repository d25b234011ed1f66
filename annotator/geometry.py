"""Live geometric checks of a label session (pure numpy, no cv2).

Fundamental matrices here map A to B (``F_B_from_A``: ``xB^T F xA = 0``) in pixels of the
original images, corner convention. Errors are symmetric epipolar distances in pixels, the
formula of the official protocol: ``sqrt((xB^T F xA)^2 (1/|(F xA)_12|^2 + 1/|(F^T xB)_12|^2))``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the fewest correspondences for a live F check (the leave-one-out fit then uses 7)
MIN_POINTS_F = 8


@dataclass(frozen=True, kw_only=True)
class CheckCfg:
    """Colour bands of the leave-one-out error (pixels of the original images)."""

    good_px: float = 2.0
    warn_px: float = 5.0
    #: at or above this error a point is flagged as an outlier
    outlier_px: float = 10.0


def _normalize(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hartley normalisation: (N, 3) homogeneous points with centroid 0 and mean distance
    sqrt(2), and the 3 x 3 transform T that does it."""
    c = xy.mean(axis=0)
    d = np.sqrt(((xy - c) ** 2).sum(axis=1)).mean()
    s = np.sqrt(2.0) / d if d > 1e-12 else 1.0
    T = np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])
    h = np.hstack([xy, np.ones((len(xy), 1))]) @ T.T
    return h, T


def _design(hA: np.ndarray, hB: np.ndarray) -> np.ndarray:
    # row i: kron(xB_i, xA_i), so that row . vec(F) = xB^T F xA (F row-major)
    return (hB[:, :, None] * hA[:, None, :]).reshape(len(hA), 9)


def fit_fundamental(pts: np.ndarray) -> list[np.ndarray]:
    """Fundamental matrices ``F_B_from_A`` fitted to (N, 4) rows ``xA yA xB yB``.

    N >= 8: the normalised 8-point least-squares fit with rank 2 enforced (one matrix).
    N == 7: the 7-point algorithm (one to three matrices). Fewer, or a degenerate
    configuration: an empty list. Matrices are scaled to unit Frobenius norm."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 4)
    n = len(pts)
    if n < 7:
        return []
    hA, TA = _normalize(pts[:, :2])
    hB, TB = _normalize(pts[:, 2:])
    M = _design(hA, hB)
    _, s, Vt = np.linalg.svd(M, full_matrices=True)
    out: list[np.ndarray] = []
    if n >= 8:
        F = Vt[-1].reshape(3, 3)
        U, S, V2 = np.linalg.svd(F)
        cands = [U @ np.diag([S[0], S[1], 0.0]) @ V2]
    else:
        F1, F2 = Vt[-1].reshape(3, 3), Vt[-2].reshape(3, 3)
        # det(a F1 + (1 - a) F2) = 0 is a cubic in a: fit it exactly from 4 samples
        xs = np.array([-1.0, 0.0, 1.0, 2.0])
        ys = [np.linalg.det(a * F1 + (1 - a) * F2) for a in xs]
        coef = np.polyfit(xs, ys, 3)
        cands = [a.real * F1 + (1 - a.real) * F2 for a in np.roots(coef) if abs(a.imag) < 1e-9]
    for F in cands:
        F = TB.T @ F @ TA
        nrm = np.linalg.norm(F)
        if nrm > 0 and np.isfinite(F).all():
            out.append(F / nrm)
    return out


def epipolar_errors(F: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(N,) symmetric epipolar distances (pixels) of rows ``xA yA xB yB`` under ``F_B_from_A``."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 4)
    xA = np.hstack([pts[:, :2], np.ones((len(pts), 1))])
    xB = np.hstack([pts[:, 2:], np.ones((len(pts), 1))])
    Fx = xA @ F.T  # lines in B
    Ftx = xB @ F  # lines in A
    num = np.einsum("ij,ij->i", xB, Fx) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.sqrt(num * (1.0 / (Fx[:, 0] ** 2 + Fx[:, 1] ** 2) + 1.0 / (Ftx[:, 0] ** 2 + Ftx[:, 1] ** 2)))
    return np.where(np.isfinite(e), e, np.inf)


def leave_one_out_errors(pts: np.ndarray) -> np.ndarray | None:
    """(N,) error of each correspondence under F fitted to all the others (pixels).

    None below :data:`MIN_POINTS_F` points. With exactly 8 points each fit uses the 7-point
    algorithm, which can give up to three matrices: the smallest error over them is reported
    (an optimistic error, so a flagged point is certainly inconsistent)."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 4)
    n = len(pts)
    if n < MIN_POINTS_F:
        return None
    out = np.full(n, np.inf)
    keep = np.ones(n, dtype=bool)
    for i in range(n):
        keep[i] = False
        Fs = fit_fundamental(pts[keep])
        keep[i] = True
        if Fs:
            out[i] = min(float(epipolar_errors(F, pts[i : i + 1])[0]) for F in Fs)
    return out


def epipolar_line(F: np.ndarray, side: str, x: float, y: float) -> np.ndarray:
    """The line (a, b, c), ``a u + b v + c = 0``, in the *other* image of the point (x, y) of
    ``side``: ``F x`` in B for a point of A, ``F^T x`` in A for a point of B."""
    h = np.array([x, y, 1.0])
    return F @ h if side == "A" else F.T @ h


def clip_line(line: np.ndarray, size: tuple[int, int]) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The segment of ``line`` inside the image rectangle [0, W] x [0, H], or None."""
    a, b, c = (float(v) for v in line)
    W, H = size
    pts: list[tuple[float, float]] = []
    if abs(b) > 1e-12:
        for u in (0.0, float(W)):
            v = -(a * u + c) / b
            if 0.0 <= v <= H:
                pts.append((u, v))
    if abs(a) > 1e-12:
        for v in (0.0, float(H)):
            u = -(b * v + c) / a
            if 0.0 <= u <= W:
                pts.append((u, v))
    if len(pts) < 2:
        return None
    # the two points farthest apart (corners can be found twice)
    best = max(((p, q) for i, p in enumerate(pts) for q in pts[i + 1 :]),
               key=lambda pq: (pq[0][0] - pq[1][0]) ** 2 + (pq[0][1] - pq[1][1]) ** 2)
    return best


def error_band(err: float | None, cfg: CheckCfg = CheckCfg()) -> str:
    """``none`` (no check yet), ``good``, ``warn``, ``bad`` or ``outlier``."""
    if err is None:
        return "none"
    if err < cfg.good_px:
        return "good"
    if err < cfg.warn_px:
        return "warn"
    if err < cfg.outlier_px:
        return "bad"
    return "outlier"
