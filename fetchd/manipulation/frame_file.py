"""A grasp's RGB-D frame and detection box on disk, to plan it again later.

Why: a refusal in the field ("too narrow", "hidden") is only understood with
the frame the planner saw, and a fix to the planner is only proven on that
same frame. The manipulator saves one ``.npz`` beside each grasp picture
(``manipulation.save_frames``); ``fetchd grasp FILE`` replans it with the
current planner and draws the picture again.

The file is a plain NumPy archive (no pickle): ``color`` (H×W×3 uint8),
``depth`` (H×W float32 m, NaN unknown), ``intrinsics`` (width, height, fx, fy,
cx, cy), ``camera_pose`` (4×4), ``stamp``, ``seq``, ``box`` (x1, y1, x2, y2 px)
and ``label``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..drivers.types import Intrinsics, RGBDFrame
from ..errors import FetchdError

#: the arrays a grasp frame file must hold
KEYS = ("color", "depth", "intrinsics", "camera_pose", "stamp", "seq", "box", "label")


@dataclass(frozen=True)
class GraspFrame:
    """A frame, the detection box the planner was given in it, and the target's label."""

    frame: RGBDFrame
    box: tuple[float, float, float, float]
    label: str


def save_grasp_frame(path: str | Path, frame: RGBDFrame, box, label: str) -> Path:
    """Write ``frame`` and ``box`` to ``path`` (compressed; written to a temporary name first,
    so a crash never leaves half a file under the real one)."""
    path = Path(path)
    k = frame.intrinsics
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez_compressed(
            fh, color=np.asarray(frame.color, dtype=np.uint8), depth=np.asarray(frame.depth, dtype=np.float32),
            intrinsics=np.array([k.width, k.height, k.fx, k.fy, k.cx, k.cy], dtype=np.float64),
            camera_pose=np.asarray(frame.camera_pose, dtype=np.float64), stamp=np.float64(frame.stamp),
            seq=np.int64(frame.seq), box=np.asarray(box, dtype=np.float64).reshape(4), label=np.str_(label))
    tmp.replace(path)
    return path


def load_grasp_frame(path: str | Path) -> GraspFrame:
    """Read a file :func:`save_grasp_frame` wrote; a missing, foreign or malformed file is a
    :class:`~fetchd.errors.FetchdError` saying what was wrong."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in KEYS if k not in data.files]
            if missing:
                raise FetchdError(f"{path}: not a grasp frame file: no {', '.join(missing)} "
                                  f"(expected the arrays {', '.join(KEYS)})")
            arrays = {k: data[k] for k in KEYS}
    except (OSError, ValueError) as exc:
        raise FetchdError(f"{path}: cannot read a grasp frame: {exc}") from exc
    w, h, fx, fy, cx, cy = (float(v) for v in arrays["intrinsics"].reshape(6))
    frame = RGBDFrame(color=arrays["color"], depth=arrays["depth"],
                      intrinsics=Intrinsics(int(w), int(h), fx, fy, cx, cy),
                      camera_pose=arrays["camera_pose"], stamp=float(arrays["stamp"]), seq=int(arrays["seq"]))
    try:
        frame.validate()
    except ValueError as exc:
        raise FetchdError(f"{path}: malformed grasp frame: {exc}") from exc
    box = tuple(float(b) for b in arrays["box"].reshape(4))
    return GraspFrame(frame, box, str(arrays["label"]))
