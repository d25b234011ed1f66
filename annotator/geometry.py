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


def trimmed_fit(pts: np.ndarray, *, floor_px: float = 2.0) -> list[np.ndarray]:
    """:func:`fit_fundamental`, then refits without the worst point while its error exceeds
    ``max(3 x median error, floor_px)`` (at most a quarter of the points are dropped, and at
    least 8 are kept). One wrong click then no longer drags the fit, so it is not blamed on
    its neighbours."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 4)
    Fs = fit_fundamental(pts)
    keep = np.ones(len(pts), dtype=bool)
    for _ in range(len(pts) // 4):
        if len(Fs) != 1 or keep.sum() <= MIN_POINTS_F:
            break
        e = np.where(keep, epipolar_errors(Fs[0], pts), -np.inf)
        worst = int(np.argmax(e))
        if e[worst] <= max(3.0 * float(np.median(e[keep])), floor_px):
            break
        keep[worst] = False
        Fs = fit_fundamental(pts[keep]) or Fs
    return Fs


def leave_one_out_errors(pts: np.ndarray, *, floor_px: float = 2.0) -> np.ndarray | None:
    """(N,) error of each correspondence under F fitted to all the others (pixels), each fit
    trimmed of the others' gross errors as :func:`trimmed_fit` does.

    None below :data:`MIN_POINTS_F` points. With exactly 8 points each fit uses the 7-point
    algorithm, which can give up to three matrices: the smallest error over them is reported
    (an optimistic error, so a flagged point is certainly inconsistent). From 9 points on, the
    N fits are solved together (one Hartley normalisation of all points, a batched 9 x 9
    eigen-solve per trimming round): a few milliseconds for 28 points."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 4)
    n = len(pts)
    if n < MIN_POINTS_F:
        return None
    if n == MIN_POINTS_F:
        out = np.full(n, np.inf)
        for i in range(n):
            Fs = fit_fundamental(np.delete(pts, i, axis=0))
            if Fs:
                out[i] = min(float(epipolar_errors(F, pts[i : i + 1])[0]) for F in Fs)
        return out
    hA, TA = _normalize(pts[:, :2])
    hB, TB = _normalize(pts[:, 2:])
    M = _design(hA, hB)  # (n, 9)
    outer = M[:, :, None] * M[:, None, :]  # (n, 9, 9): fit k solves sum over its points
    keep = ~np.eye(n, dtype=bool)  # row k: the points of fit k
    F = _batched_fit(keep, outer, TA, TB)  # (n, 3, 3)
    E = _batched_errors(F, pts)  # (n fits, n points)
    rows = np.arange(n)
    for _ in range(n // 4):
        cnt = keep.sum(axis=1)
        En = np.where(keep, E, -np.inf)
        worst = np.argmax(En, axis=1)
        srt = np.sort(np.where(keep, E, np.inf), axis=1)
        med = 0.5 * (srt[rows, (cnt - 1) // 2] + srt[rows, cnt // 2])  # per-row median
        drop = (En[rows, worst] > np.maximum(3.0 * med, floor_px)) & (cnt > MIN_POINTS_F)
        drop &= cnt > (n - 1) - (n - 1) // 4  # at most a quarter dropped
        if not drop.any():
            break
        k = np.flatnonzero(drop)
        keep[k, worst[k]] = False
        F[k] = _batched_fit(keep[k], outer, TA, TB)  # refit only the fits that changed
        E[k] = _batched_errors(F[k], pts)
    return E[rows, rows]


def _batched_fit(keep: np.ndarray, outer: np.ndarray, TA: np.ndarray, TB: np.ndarray) -> np.ndarray:
    """F (k, 3, 3) of the 8-point least-squares fits to the point sets ``keep[k]`` (rank 2,
    unit norm, pixels)."""
    A = (keep.astype(np.float64) @ outer.reshape(len(outer), 81)).reshape(-1, 9, 9)
    _, vecs = np.linalg.eigh(A)
    F = vecs[:, :, 0].reshape(-1, 3, 3)
    U, S, Vt = np.linalg.svd(F)
    S[:, 2] = 0.0
    F = TB.T @ ((U * S[:, None, :]) @ Vt) @ TA
    return F / np.linalg.norm(F, axis=(1, 2), keepdims=True)


def _batched_errors(F: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(k, n) symmetric epipolar distances of every point under every F of (k, 3, 3)."""
    xA = np.hstack([pts[:, :2], np.ones((len(pts), 1))])
    xB = np.hstack([pts[:, 2:], np.ones((len(pts), 1))])
    Fx = xA @ F.transpose(0, 2, 1)  # (k, n, 3): lines in B
    Ftx = xB @ F  # lines in A
    num = (Fx * xB).sum(axis=2) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.sqrt(num * (1.0 / (Fx[..., 0] ** 2 + Fx[..., 1] ** 2) + 1.0 / (Ftx[..., 0] ** 2 + Ftx[..., 1] ** 2)))
    return np.where(np.isfinite(e), e, np.inf)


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
