"""A ring lidar's rows when its rings smear (`physics/grid.auto_grid`): a frame placed
from the sensor's pose at each moment and seen from one position (a de-skewed frame of
a walking sensor, the ``motion`` stress) moves each return off its ring's cone by up to
``v t / r``, and the rows between rings are no longer empty, only thin."""

from __future__ import annotations

from pathlib import Path

from tests.glasscore.scenes import read_scene


def _found(s, result) -> int:  # type: ignore[no-untyped-def]
    from glasscore.evaluation.matching import rect_iou

    return sum(any(rect_iou(w.corners, r.rect) >= 0.5 for w in result.windows)
               for r in s.truth.glass_regions)


def test_smeared_rings_keep_their_rows_and_the_hall_its_windows(ring_hall: Path,
                                                                 tmp_path: Path):
    from glasscore.evaluation.simulate.stress import stress_scene
    from glasscore.physics.grid import auto_grid
    from glasscore.pipeline import detect

    moved = stress_scene(ring_hall, tmp_path / "motion", "motion")
    s = read_scene(moved, "hall")
    g = auto_grid(s.points, s.scanner, points_per_px=4.0)
    # the rings lie about 1.6 degrees apart: square bins of the scan's step leave a row
    # without a ring now and then, which would read as rays through every wall
    assert g.deg_el > 1.1 * g.deg_az, g
    result = detect(s.points, scanner=s.scanner, intensity=s.intensity,
                    return_number=s.return_number)
    clean = read_scene(ring_hall, "hall")
    found_clean = _found(clean, detect(clean.points, scanner=clean.scanner,
                                       intensity=clean.intensity,
                                       return_number=clean.return_number))
    assert found_clean >= 30
    # on square bins 19 of the clean scan's 32 panes were found
    assert _found(s, result) >= 0.75 * found_clean, (_found(s, result), found_clean)
