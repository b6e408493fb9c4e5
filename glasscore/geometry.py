"""Stage 7: a window as a plane rectangle (corners, centre, normal, width, height).

The plane is the chosen cluster's PCA plane (centroid, normal ``e3`` turned towards the
scanner). The candidate's four contour corners are cast as rays from the scanner and
intersected with that plane; the rectangle is their bounding box in the plane's own
axes: ``u`` horizontal (to the right as seen from the scanner), ``v`` up the plane.
All inputs are relative to the scanner; callers add the scanner position back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from glasscore.projection import direction_of


@dataclass(frozen=True)
class Rectangle:
    """A plane rectangle relative to the scanner. ``corners`` (4, 3): BL, BR, TR, TL."""

    corners: NDArray[np.float64]
    center: NDArray[np.float64]
    normal: NDArray[np.float64]
    u: NDArray[np.float64]
    v: NDArray[np.float64]
    width_m: float
    height_m: float


def plane_axes(normal: NDArray[np.float64], /) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """In-plane unit axes: ``u`` horizontal (``ez x n``), ``v = n x u``.

    For a near-horizontal plane (``|n_z| > 0.9``) ``u`` is taken along x instead.
    """
    n = normal / np.linalg.norm(normal)
    ref = np.array([0.0, 0.0, 1.0]) if abs(n[2]) <= 0.9 else np.array([0.0, -1.0, 0.0])
    u = np.cross(ref, n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    return u, v


def orient_towards_scanner(normal: NDArray[np.float64],
                           point_rel: NDArray[np.float64], /) -> NDArray[np.float64]:
    """``normal`` flipped if needed so it points from ``point_rel`` towards the origin."""
    n = normal / np.linalg.norm(normal)
    return -n if float(np.dot(n, point_rel)) > 0 else n


def rectangle_from_polygon(polygon_px: NDArray[np.floating], deg_per_px: float, /, *,
                           plane_point: NDArray[np.float64],
                           plane_normal: NDArray[np.float64]) -> Rectangle | None:
    """Cast a pixel polygon's corners onto a plane; None if a ray misses the plane.

    Parameters
    ----------
    polygon_px : ndarray of shape (K, 2), (col, row) pixels; pixel centres are at +0.5
    plane_point, plane_normal : ndarray of shape (3,), relative to the scanner
    """
    poly = np.asarray(polygon_px, dtype=np.float64)
    d = direction_of(poly[:, 0] + 0.5, poly[:, 1] + 0.5, deg_per_px)
    n = orient_towards_scanner(plane_normal, plane_point)
    denom = d @ n
    if np.any(np.abs(denom) < 1e-6):
        return None
    t = float(np.dot(plane_point, n)) / denom
    if np.any(t <= 0):
        return None
    hits = d * t[:, None]
    return rectangle_from_points(hits, plane_point=plane_point, plane_normal=n)


def rectangle_from_points(points_rel: NDArray[np.float64], /, *,
                          plane_point: NDArray[np.float64],
                          plane_normal: NDArray[np.float64]) -> Rectangle:
    """Bounding rectangle of points in the plane's (u, v) axes."""
    n = orient_towards_scanner(plane_normal, plane_point)
    u, v = plane_axes(n)
    rel = points_rel - plane_point
    pu, pv = rel @ u, rel @ v
    u0, u1, v0, v1 = float(pu.min()), float(pu.max()), float(pv.min()), float(pv.max())
    corners = np.array([plane_point + u * a + v * b
                        for a, b in ((u0, v0), (u1, v0), (u1, v1), (u0, v1))])
    center = corners.mean(axis=0)
    return Rectangle(corners=corners, center=center, normal=n, u=u, v=v,
                     width_m=u1 - u0, height_m=v1 - v0)


def in_rectangle_slab(points_rel: NDArray[np.floating], rect: Rectangle, /, *, grow_m: float,
                      slab_m: float) -> NDArray[np.bool_]:
    """Points within ``slab_m`` of the rectangle's plane and inside it grown by ``grow_m``."""
    rel = np.asarray(points_rel, dtype=np.float64) - rect.center
    du, dv, dn = rel @ rect.u, rel @ rect.v, rel @ rect.normal
    return ((np.abs(dn) <= slab_m) & (np.abs(du) <= rect.width_m / 2 + grow_m)
            & (np.abs(dv) <= rect.height_m / 2 + grow_m))


def pane_layer(points_rel: NDArray[np.floating], rect: Rectangle, /, *, tol: float,
               slab_m: float) -> NDArray[np.bool_]:
    """Which of the points (all within ``slab_m`` of ``rect``'s plane) lie on the pane:
    the most populated layer of their distances from the plane, within the spread of
    its own points.

    The layer is found among the points inside the rectangle (all points where fewer
    than 10 lie inside): the peak of their distances in bins of ``tol`` / 2 (three bins
    summed), refined to the median of the points within ``tol`` of it. Its band is
    three robust standard deviations (1.4826 x the median absolute deviation of the
    points within ``2 tol``) of those points, at least ``tol`` and at most ``slab_m``.
    So the band follows the scan's own range noise (2 mm on a TLS, 2-3 cm on a ring
    lidar) and the pane's own place: a shop window's glass 0.1-0.2 m behind the
    facade's plane, a curtain wall's in it. What else the slab holds (the wall around
    the rectangle, frames and mullions before the glass, reflections and the room close
    behind it) is not the pane's.
    """
    rel = np.asarray(points_rel, dtype=np.float64) - rect.center
    d = rel @ rect.normal
    if len(d) == 0:
        return np.zeros(0, dtype=bool)
    inside = ((np.abs(rel @ rect.u) <= rect.width_m / 2)
              & (np.abs(rel @ rect.v) <= rect.height_m / 2))
    base = d[inside] if np.count_nonzero(inside) >= 10 else d
    step = tol / 2
    edges = np.arange(-slab_m - step, slab_m + 2 * step, step)
    hist, _ = np.histogram(base, bins=edges)
    peak = int(np.argmax(np.convolve(hist, np.ones(3), mode="same")))
    d0 = (edges[peak] + edges[peak + 1]) / 2
    near = base[np.abs(base - d0) <= tol]
    d0 = float(np.median(near)) if len(near) else d0
    close = base[np.abs(base - d0) <= 2 * tol]
    sigma = 1.4826 * float(np.median(np.abs(close - d0))) if len(close) else 0.0
    band = min(max(3.0 * sigma, tol), slab_m)
    return np.asarray(np.abs(d - d0) <= band)


def weighted_median(values: NDArray[np.float64], weights: NDArray[np.float64]) -> float:
    """The median of ``values`` weighted by ``weights``."""
    order = np.argsort(values)
    cum = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cum, 0.5 * cum[-1])])


@dataclass(frozen=True)
class Neighbourhoods:
    """Each point's ``k`` nearest neighbours (itself first): their distances (N, k), the
    neighbourhood's centroid (N, 3), and the eigenvalues (N, 3, ascending) and
    eigenvectors (N, 3, 3; column 0 the normal) of its scatter matrix."""

    dist: NDArray[np.float64]
    centroid: NDArray[np.float64]
    evals: NDArray[np.float64]
    evecs: NDArray[np.float64]

    def planar(self, max_share: float) -> NDArray[np.bool_]:
        """Where the smallest eigenvalue is below ``max_share`` of their sum."""
        return np.asarray(self.evals[:, 0] / np.maximum(self.evals.sum(axis=1), 1e-18)
                          < max_share)


def neighbourhoods(points: NDArray[np.float64], k: int, /) -> Neighbourhoods:
    """Local PCA of every point over its ``k`` nearest neighbours (a k-d tree)."""
    from scipy.spatial import cKDTree

    dist, idx = cKDTree(points).query(points, k=k)
    nb = points[idx]
    centroid = nb.mean(axis=1)
    centred = nb - centroid[:, None, :]
    evals, evecs = np.linalg.eigh(np.einsum("nki,nkj->nij", centred, centred))
    return Neighbourhoods(dist=dist, centroid=centroid, evals=evals, evecs=evecs)
