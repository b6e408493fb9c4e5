"""Empty bins on a wall: lost returns or rays through (`rays.lost_returns`)."""

from __future__ import annotations

import numpy as np

from glasscore.physics.rays import LOST_RUN_BINS, lost_returns

H, W = 40, 60


def _scene() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A wall (rows 10-30, columns 5-55) with a window that has returns behind it (rows
    15-24, columns 20-34) and a hole without any (rows 15-24, columns 40-50); around the
    wall, floor and ceiling with returns."""
    wall = np.full((H, W), -1, dtype=np.int16)
    wall[10:31, 5:56] = 0
    n_all = np.full((H, W), 5, dtype=np.int32)
    window = np.zeros((H, W), dtype=bool)
    window[15:25, 20:35] = True
    n_all[15:25, 40:51] = 0
    return wall, n_all, window, np.ones((H, W), dtype=bool)


def _lost(wall: np.ndarray, n_all: np.ndarray, window: np.ndarray,
          covered: np.ndarray) -> np.ndarray:
    # what `classify` calls through: the window, and every empty bin on the wall
    through = (wall >= 0) & (window | (n_all == 0))
    return lost_returns(through.reshape(-1), n_all.reshape(-1), wall.reshape(-1),
                        covered.reshape(-1), H, W).reshape(H, W)


def test_a_hole_without_lost_returns_stays_through() -> None:
    lost = _lost(*_scene())
    assert not lost.any()


def test_single_lost_pulses_take_their_neighbours_side() -> None:
    wall, n_all, window, covered = _scene()
    n_all[27, 10] = 0  # on the wall
    n_all[22, 25] = 0  # in the window
    lost = _lost(wall, n_all, window, covered)
    assert lost[27, 10]
    assert not lost[22, 25]
    assert lost.sum() == 1


def test_a_lost_strip_inside_the_wall_stays_wall_and_window_stays_window() -> None:
    wall, n_all, window, covered = _scene()
    n_all[18:18 + LOST_RUN_BINS, 8:53] = 0  # runs in scan order, across window, wall and hole
    lost = _lost(wall, n_all, window, covered)
    strip = np.zeros((H, W), dtype=bool)
    strip[18:18 + LOST_RUN_BINS, 8:53] = True
    in_window = strip & window
    in_hole = np.zeros((H, W), dtype=bool)
    in_hole[15:25, 40:51] = True
    # within reach of the hole or the window (a box of 2 * LOST_RUN_BINS + 1 bins), the
    # strip is read as their ragged edge
    near = np.zeros((H, W), dtype=bool)
    near[:, 40 - LOST_RUN_BINS:51 + LOST_RUN_BINS] = True
    near[:, 20 - LOST_RUN_BINS:35 + LOST_RUN_BINS] = True
    assert lost[strip & ~near].all()
    assert lost[strip & ~near].sum() == 3 * 9  # columns 8-16
    assert not lost[in_window].any()
    assert not lost[in_hole].any()


def test_a_thicker_run_inside_the_wall_is_a_hole() -> None:
    wall, n_all, window, covered = _scene()
    n_all[12:12 + LOST_RUN_BINS + 1, 8:18] = 0  # four rows: a hole, not a lost strip
    lost = _lost(wall, n_all, window, covered)
    assert not lost.any()


def test_a_strip_across_the_whole_view_is_lost_except_across_openings() -> None:
    wall, n_all, window, covered = _scene()
    n_all[:, 8:14] = 0   # a lost packet of a spinning lidar: six columns of every ring
    n_all[:, 27:33] = 0  # and one across the window
    n_all[12, :] = 0     # a whole row lost too
    n_all[18, :] = 0     # and one across the window and the hole
    lost = _lost(wall, n_all, window, covered)
    on_wall = wall >= 0
    assert lost[on_wall & (n_all == 0) & ~window & (np.arange(W) < 36)[None, :]].all()
    # across the window the strips stay window, except where two lost strips cross
    crossing = np.zeros((H, W), dtype=bool)
    crossing[18, 27:33] = True
    assert not lost[window & ~crossing].any()
    # the hole (rows 15-24, columns 40-50) stays a hole, the lost row across it too
    assert not lost[15:25, 40:51].any()


def test_a_narrow_pane_between_mullions_is_no_lost_strip() -> None:
    """A pane three bins wide, mostly without returns but with a few that went through
    it, between mullions that return: as thin as a lost strip, but not one."""
    wall, n_all, window, covered = _scene()
    window[:] = False
    n_all[12:29, 30:33] = 0
    # a return through the pane every few rows of each of its columns
    through_returns = [(y, x) for x in range(30, 33) for y in range(12 + (x - 30), 29, 4)]
    for y, x in through_returns:
        n_all[y, x] = 2
        window[y, x] = True
    lost = _lost(wall, n_all, window, covered)
    assert not lost[12:29, 30:33].any()
    # the same strip without a return of its own is lost
    n_all[12:29, 30:33] = 0
    window[:] = False
    lost = _lost(wall, n_all, window, covered)
    assert lost[12:29, 30:33].all()


def test_a_pane_of_scattered_returns_on_its_plane_stays_a_hole() -> None:
    """Glass that returns from its own plane here and there (a return on the wall's plane,
    not through it) over a hole: the empty bins are the majority around each."""
    wall, n_all, window, covered = _scene()
    rng = np.random.default_rng(0)
    pane = np.zeros((H, W), dtype=bool)
    pane[12:29, 8:18] = True
    n_all[pane & (rng.random((H, W)) < 0.75)] = 0
    lost = _lost(wall, n_all, window, covered)
    inner = np.zeros((H, W), dtype=bool)
    inner[14:27, 10:16] = True
    assert not lost[inner & (n_all == 0)].any()
