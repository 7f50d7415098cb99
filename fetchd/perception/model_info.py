"""What an ONNX detection model says about itself: input, output, class names.

Ultralytics writes its metadata as ONNX ``metadata_props``; the class names are
the string form of a Python dict (``"{0: 'person', 1: 'bicycle', ...}"``), not
JSON, so they are parsed with ``ast.literal_eval``, which evaluates literals
only and so is safe on a file of unknown origin. Anything missing or
malformed falls back (names to COCO, see :mod:`.coco`) rather than failing,
because the tensors, not the metadata, decide whether the model can run.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

from .coco import fallback_names


@dataclass(frozen=True)
class ModelInfo:
    """The facts the detector needs from a loaded model."""

    path: str
    input_name: str
    input_shape: tuple[int, int]      # network (height, width)
    num_classes: int
    names: tuple[str, ...]            # index = class id
    names_from_metadata: bool
    dynamic_input: bool
    metadata: dict[str, str]


def parse_names(text: str | None) -> tuple[str, ...] | None:
    """Class names from the metadata string, or None when absent or unparseable.

    Accepts the Ultralytics dict form (ids 0..N-1, in any order) and a plain
    list; anything else (gaps in the ids, non-string names) is rejected, since
    a wrong mapping from id to name would make the robot fetch the wrong thing.
    """
    if not text:
        return None
    try:
        value = ast.literal_eval(text)
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        return None
    if isinstance(value, (list, tuple)):
        names = list(value)
    elif isinstance(value, dict):
        try:
            ids = sorted(int(k) for k in value)
        except (TypeError, ValueError):
            return None
        if ids != list(range(len(ids))):
            return None
        names = [value[k] for k in sorted(value, key=int)]
    else:
        return None
    if not names or not all(isinstance(n, str) and n for n in names):
        return None
    return tuple(names)


def _dim(d) -> int | None:
    return d if isinstance(d, int) and d > 0 else None


def parse_imgsz(text: str | None) -> tuple[int, int] | None:
    """``"[640, 640]"`` (or ``"640"``) from the metadata as (height, width)."""
    if not text:
        return None
    try:
        value = ast.literal_eval(text)
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        return None
    if isinstance(value, int) and value > 0:
        return value, value
    if (isinstance(value, (list, tuple)) and len(value) == 2
            and all(isinstance(v, int) and v > 0 for v in value)):
        return int(value[0]), int(value[1])
    return None


def read_model_info(session, path: str, default_imgsz: int) -> ModelInfo:
    """Inspect an ``onnxruntime.InferenceSession``; raises ValueError on a non-YOLOv8 layout."""
    inputs = session.get_inputs()
    outputs = session.get_outputs()
    if len(inputs) != 1:
        raise ValueError(f"expected one input tensor, found {len(inputs)}")
    inp = inputs[0]
    if len(inp.shape) != 4:
        raise ValueError(f"expected a 4-D image input (1×3×H×W), found shape {inp.shape}")
    channels = _dim(inp.shape[1])
    if channels not in (None, 3):
        raise ValueError(f"expected 3 input channels, found {inp.shape[1]}")
    meta = dict(session.get_modelmeta().custom_metadata_map or {})
    if meta.get("end2end", "").lower() == "true" or meta.get("task", "detect") != "detect":
        raise ValueError(
            f"this is a task={meta.get('task', '?')!r}, end2end={meta.get('end2end', 'False')} export; "
            "fetchd expects a plain detection export (task detect, no NMS inside the graph, "
            "output 1×(4+classes)×anchors)")
    h, w = _dim(inp.shape[2]), _dim(inp.shape[3])
    dynamic = h is None or w is None
    if dynamic:
        h, w = parse_imgsz(meta.get("imgsz")) or (default_imgsz, default_imgsz)
    out_shape = outputs[0].shape
    if len(out_shape) != 3:
        raise ValueError(f"expected a 3-D output (1×(4+classes)×anchors), found shape {out_shape}")
    rows = _dim(out_shape[1])
    names = parse_names(meta.get("names"))
    if rows is None:
        if names is None:
            raise ValueError("the output's class dimension is dynamic and the metadata has no names")
        rows = 4 + len(names)
    if rows <= 4:
        raise ValueError(f"expected at least 5 rows per anchor (4 box + classes), found {rows}")
    nc = rows - 4
    from_meta = names is not None and len(names) == nc
    if not from_meta:
        names = fallback_names(nc)
    return ModelInfo(path=path, input_name=inp.name, input_shape=(int(h), int(w)), num_classes=nc,
                     names=names, names_from_metadata=from_meta, dynamic_input=dynamic, metadata=meta)
