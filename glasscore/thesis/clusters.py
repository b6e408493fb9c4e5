"""Clusters stage of the thesis method: DBSCAN in metres per region, the best cluster
(thesis §4.2.10-4.2.11, §5.3.8-5.3.9).

Input: the points (N, 3), the scanner (3,) and one region's point indices (K,) from
:func:`glasscore.frustum.region_indices`. Output: the best-scoring cluster's member
indices, score, features and plane (:func:`best_cluster`); the features and the score
are :mod:`glasscore.thesis.scoring`'s.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from glasscore.params import DbscanParams, Params
from glasscore.thesis.scoring import cluster_score, features_from_eigen, pca


def dbscan_labels(points: NDArray[np.floating], /, *, params: DbscanParams) -> NDArray[np.int64]:
    """DBSCAN labels (-1 = noise) of points in metres.

    With ``params.voxel_m > 0`` the points are first grouped into cubic voxels; DBSCAN
    runs on the voxel centroids with their point counts as ``sample_weight`` (so
    ``min_samples`` still counts points) and every point takes its voxel's label.
    """
    # scikit-learn on first use: importing it adds 64 MB of resident memory to every
    # run, and only the thesis method clusters
    from sklearn.cluster import DBSCAN

    pts = np.asarray(points, dtype=np.float64)
    if len(pts) == 0:
        return np.zeros(0, dtype=np.int64)
    if params.voxel_m <= 0:
        lab = DBSCAN(eps=params.eps_m, min_samples=params.min_samples).fit_predict(pts)
        return np.asarray(lab, dtype=np.int64)
    key = np.floor((pts - pts.min(axis=0)) / params.voxel_m).astype(np.int64)
    dims = key.max(axis=0) + 1
    flat = (key[:, 0] * dims[1] + key[:, 1]) * dims[2] + key[:, 2]
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums = np.column_stack([np.bincount(inverse, weights=pts[:, k]) for k in range(3)])
    centroids = sums / counts[:, None].astype(np.float64)
    lab = DBSCAN(eps=params.eps_m, min_samples=params.min_samples).fit_predict(
        centroids, sample_weight=counts)
    return np.asarray(lab, dtype=np.int64)[inverse]


def best_cluster(pts: NDArray[np.float64], scanner: NDArray[np.float64],
                 idx: NDArray[np.int64], /, *, params: Params) -> tuple[
                     NDArray[np.int64], float, dict[str, float],
                     NDArray[np.float64], NDArray[np.float64]] | None:
    """The region's best-scoring DBSCAN cluster: members, score, features, plane.

    ``idx`` (K,) are the region's point indices. Returns the member indices, the score,
    the five features, the cluster's centroid (3,) relative to the scanner and its PCA
    normal (3,), or None where no cluster reaches ``score.min_score``.
    """
    if len(idx) < params.dbscan.min_samples:
        return None
    rel = pts[idx] - scanner
    labels = dbscan_labels(rel, params=params.dbscan)
    best: tuple[NDArray[np.int64], float, dict[str, float],
                NDArray[np.float64], NDArray[np.float64]] | None = None
    for lab in np.unique(labels[labels >= 0]):
        sel = labels == lab
        if int(sel.sum()) < 3:
            continue
        centroid, vals, vecs = pca(rel[sel])
        feats = features_from_eigen(vals, vecs)
        sc = cluster_score(feats, params=params.score)
        if sc < params.score.min_score:
            continue
        if best is None or sc > best[1]:
            best = (idx[sel], sc, feats, centroid, vecs[:, 2].copy())
    return best
