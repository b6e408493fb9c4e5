"""Empty bins in the shadow of a thinned near surface (`physics/rays.behind_sparse_front`):
a cloud thinned after the scan keeps one point per cell on a near occluder, whose bins
are smaller than the cell, so most of them are empty; they are no rays through the
wall behind."""

from __future__ import annotations

import numpy as np

from glasscore.physics.rays import behind_sparse_front

H, W = 20, 30


def _wall() -> tuple[np.ndarray, ...]:
    """A wall over the whole view, a window in columns 8-21 (its bins went through, with
    returns behind the plane), and every other bin on the wall."""
    through = np.zeros((H, W), dtype=bool)
    front = np.zeros((H, W), dtype=bool)
    n_all = np.full((H, W), 4, dtype=np.int32)
    through[:, 8:22] = True
    pix_wall = np.zeros((H, W), dtype=np.int16)
    return through, front, n_all, pix_wall


def _hidden(through, front, n_all, pix_wall) -> np.ndarray:  # type: ignore[no-untyped-def]
    return behind_sparse_front(through.reshape(-1), front.reshape(-1), n_all.reshape(-1),
                               pix_wall.reshape(-1), H, W).reshape(H, W)


def test_a_thinned_column_in_front_of_a_window_is_no_ray_through_it():
    through, front, n_all, pix_wall = _wall()
    # a column in front of the window's middle, columns 11-18: one bin in three kept a
    # return, in front of the wall; the rest are empty (read as through so far)
    col = np.zeros((H, W), dtype=bool)
    col[:, 11:19] = True
    kept = col & (np.arange(H * W).reshape(H, W) % 3 == 0)
    n_all[col] = 0
    n_all[kept] = 1
    front[kept] = True
    through[kept] = False
    hidden = _hidden(through, front, n_all, pix_wall)
    # its middle, where the bins around hold more of the column than of the window
    inner = np.zeros((H, W), dtype=bool)
    inner[:, 13:17] = True
    assert hidden[inner & ~kept].all()
    # the window's own bins, with returns behind the plane, stay through
    assert not hidden[:, 8:11].any() and not hidden[:, 19:22].any()


def test_lost_returns_in_a_window_with_nothing_in_front_stay_through():
    through, front, n_all, pix_wall = _wall()
    rng = np.random.default_rng(0)
    lost = through & (rng.random((H, W)) < 0.3)
    n_all[lost] = 0
    assert not _hidden(through, front, n_all, pix_wall).any()


def test_one_front_return_does_not_hide_the_window_around_it():
    through, front, n_all, pix_wall = _wall()
    # a glass window to the sky: its rays bring nothing back, and a single stray return
    # in front of it (a fly, a lamp's cord) in its middle
    n_all[:, 8:22] = 0
    n_all[10, 15] = 1
    front[10, 15] = True
    through[10, 15] = False
    hidden = _hidden(through, front, n_all, pix_wall)
    assert not hidden.any()
