"""``write_snapshot`` writes readable colour, depth and top-down images of a world."""

from __future__ import annotations

import cv2
import numpy as np

from fetchd.sim_driver.snapshot import write_snapshot


def test_snapshot_writes_colour_depth_and_topdown(tmp_path):
    paths = write_snapshot("home-1", 1, tmp_path, width=160, height=120)
    colour = cv2.imread(str(paths["color"]))
    depth = cv2.imread(str(paths["depth"]))
    topdown = cv2.imread(str(paths["topdown"]))
    assert colour.shape == (120, 160, 3) and depth.shape == (120, 160, 3)
    assert topdown.shape[0] > 400 and topdown.shape[1] > 500
    metres = np.load(paths["depth_npy"])
    assert metres.dtype == np.float32 and np.isfinite(metres).mean() > 0.5
    assert colour.std() > 10, "a blank picture"
