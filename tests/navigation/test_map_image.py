"""The map picture: cell colours, overlays, orientation (+y up), and PNG output."""

import numpy as np
import pytest

from fetchd.drivers.types import Pose2D
from fetchd.navigation import map_image
from fetchd.navigation.frontiers import Frontier
from fetchd.navigation.grid import OccupancyGrid

from nav_helpers import cfg


def small_grid():
    g = OccupancyGrid(cfg(grid_size=40))
    g.log_odds[5:35, 5:35] = -1.0          # free room
    g.log_odds[30, 5:35] = 1.0             # a wall near the top (high y)
    g.log_odds[30, 20] = 1.0
    g.certain[30, 20:25] = True
    return g


def pixel(img, g, row, col, scale):
    """Colour at the centre of cell (row, col); image rows run downwards from the top (high y)."""
    n = g.size
    return tuple(int(v) for v in img[(n - 1 - row) * scale + scale // 2, col * scale + scale // 2])


def test_cells_are_coloured_by_state_with_y_up():
    g = small_grid()
    img = map_image.render(g, scale=3)
    assert img.shape == (120, 120, 3) and img.dtype == np.uint8
    assert pixel(img, g, 1, 1, 3) == map_image.UNKNOWN
    assert pixel(img, g, 10, 10, 3) == map_image.FREE
    assert pixel(img, g, 30, 10, 3) == map_image.OCCUPIED
    assert pixel(img, g, 30, 22, 3) == map_image.CERTAIN


def test_overlays_are_drawn():
    g = small_grid()
    plain = map_image.render(g, scale=2)
    f = Frontier((20, 30), g.cell_to_world(20, 30), 10, 2.0, 1.0, 2.0)
    img = map_image.render(g, robot=Pose2D(*g.cell_to_world(10, 10), 0.0),
                           path=[g.cell_to_world(10, 10), g.cell_to_world(25, 25)],
                           frontiers=[f], target=g.cell_to_world(25, 25), scale=2)
    diff = np.any(img != plain, axis=-1)
    assert diff.sum() > 100
    assert pixel(img, g, 10, 10, 2) == map_image.ROBOT
    assert (img == np.array(map_image.PATH, np.uint8)).all(axis=-1).any()
    assert (img == np.array(map_image.FRONTIER, np.uint8)).all(axis=-1).any()
    assert (img == np.array(map_image.TARGET, np.uint8)).all(axis=-1).any()


def test_png_is_written_and_errors_name_the_path(tmp_path):
    import cv2
    img = map_image.render(small_grid(), scale=1)
    out = map_image.save_png(tmp_path / "map.png", img)
    assert np.array_equal(cv2.imread(str(out)), img)
    with pytest.raises(ValueError, match="not end in .png"):
        map_image.save_png(tmp_path / "map.jpg", img)
    with pytest.raises(OSError, match="cannot write the map picture to .*nodir"):
        map_image.save_png(tmp_path / "nodir" / "map.png", img)
    with pytest.raises(ValueError, match="scale must be at least 1"):
        map_image.render(small_grid(), scale=0)
