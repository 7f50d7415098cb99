"""Model chores behind the CLI: export weights to ONNX, check a model, detect in a photo.

``fetchd model export``, ``fetchd model check`` and ``fetchd detect`` are thin
wrappers around :func:`export_model`, :func:`check_model` and
:func:`detect_image`. Export needs ultralytics and torch (the ``export``
extra), which the daemon never imports: it is imported lazily, inside
:func:`export_model` only, so a robot without the extra still checks models
and detects.
"""

from __future__ import annotations

import os
import shutil
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..errors import FetchdError
from .annotate import draw_detections
from .detector import DetectorSettings, YoloDetector
from .errors import ModelError
from .results import DetectionResult

EXPORT_EXTRA_HINT = ("model export needs ultralytics and torch, which fetchd does not install by default: "
                     "install the export extra (pip install 'fetchd[export]'), in a separate virtualenv "
                     "if the robot's should stay small")


class ExportUnavailable(FetchdError):
    """The export extra (ultralytics, onnx) is not installed."""


class ImageError(FetchdError):
    """An image file is missing or not a picture OpenCV can read."""


@dataclass(frozen=True)
class ExportResult:
    """Where an export went and what the file says about itself."""

    path: Path
    imgsz: tuple[int, int]
    names: tuple[str, ...]
    names_from_metadata: bool


@dataclass(frozen=True)
class ModelCheck:
    """What ``fetchd model check`` prints: the model's facts and a timed test inference."""

    path: Path
    input_shape: tuple[int, int]
    names: tuple[str, ...]
    names_from_metadata: bool
    load_ms: float
    inference_ms: float                   # median of the timed runs
    runs: int
    threads: int
    metadata: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"path": str(self.path), "input": list(self.input_shape), "classes": len(self.names),
                "names": list(self.names), "names_from_metadata": self.names_from_metadata,
                "load_ms": round(self.load_ms, 2), "inference_ms": round(self.inference_ms, 2),
                "runs": self.runs, "threads": self.threads}

    def format(self) -> str:
        src = "from the model's metadata" if self.names_from_metadata else "fallback (no names in the model)"
        return "\n".join([
            f"model:     {self.path}",
            f"input:     {self.input_shape[1]}x{self.input_shape[0]} (width x height)",
            f"classes:   {len(self.names)} ({src})",
            f"           {', '.join(self.names)}",
            f"load:      {self.load_ms:.1f} ms",
            f"inference: {self.inference_ms:.1f} ms (median of {self.runs}, {self.threads} threads)",
        ])


def _import_ultralytics():
    try:
        from ultralytics import YOLO   # heavy: pulls in torch, so only here
    except ImportError as exc:
        raise ExportUnavailable(f"{EXPORT_EXTRA_HINT} ({exc})") from exc
    return YOLO


def model_dir() -> Path:
    """Where exported models go and where ``fetchd demo`` looks for one: ``$FETCHD_MODEL_DIR``,
    else ``$XDG_DATA_HOME/fetchd/models`` (``~/.local/share/fetchd/models``)."""
    if os.environ.get("FETCHD_MODEL_DIR"):
        return Path(os.environ["FETCHD_MODEL_DIR"]).expanduser()
    base = Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share")
    return base / "fetchd" / "models"


def find_model() -> Path | None:
    """The newest ``.onnx`` model in :func:`model_dir`, or None."""
    d = model_dir()
    found = sorted(d.glob("*.onnx"), key=lambda p: p.stat().st_mtime, reverse=True) if d.is_dir() else []
    return found[0] if found else None


def export_model(weights: str | os.PathLike, imgsz: int = 640, out: str | os.PathLike | None = None,
                 opset: int | None = None) -> ExportResult:
    """Convert Ultralytics weights (``.pt``) to a static-shape ONNX detection model.

    ``weights`` may also be an architecture file such as ``yolov8n.yaml`` (randomly
    initialised; only good for tests). The file lands at ``out`` (default: the
    standard model directory, :func:`model_dir`, same stem, ``.onnx``), with Ultralytics' metadata, class names
    included; the result is loaded back with fetchd's own detector before this
    returns, so a successful export is one the daemon can run.

    The ONNX graph is exported without Ultralytics' optional simplifier (which
    would try to install onnxslim) and without NMS inside, which fetchd does itself.
    """
    os.environ.setdefault("YOLO_OFFLINE", "1")   # never reach for the network from a robot
    w = Path(weights).expanduser()
    is_arch = w.suffix.lower() in (".yaml", ".yml")
    if not is_arch and not w.is_file():
        raise ModelError(f"weights file {str(w)!r} does not exist (fetchd never downloads weights; "
                         "copy the .pt file to this machine first)")
    if not isinstance(imgsz, int) or isinstance(imgsz, bool) or imgsz < 32 or imgsz % 32:
        raise ModelError(f"imgsz {imgsz!r} must be a positive multiple of 32 (the network's stride)")
    YOLO = _import_ultralytics()
    target = Path(out).expanduser() if out else model_dir() / f"{w.stem}.onnx"
    try:
        model = YOLO(str(w))       # an architecture name not on disk resolves to ultralytics' own
        if getattr(model, "task", "detect") != "detect":
            raise ModelError(f"{str(w)!r} is a {model.task!r} model; fetchd runs detection models only")
        kwargs = {"format": "onnx", "imgsz": imgsz, "dynamic": False, "simplify": False,
                  "nms": False, "half": False, "device": "cpu"}
        if opset is not None:
            kwargs["opset"] = int(opset)
        produced = Path(model.export(**kwargs))
    except FetchdError:
        raise
    except Exception as exc:
        raise ModelError(f"exporting {str(w)!r} to ONNX failed: {type(exc).__name__}: {exc}") from exc
    target.parent.mkdir(parents=True, exist_ok=True)
    if produced.resolve() != target.resolve():
        shutil.move(str(produced), str(target))
    _ensure_names_metadata(target, model.names)
    det = YoloDetector(target, DetectorSettings(threads=1, imgsz=imgsz))
    return ExportResult(path=target, imgsz=det.input_shape, names=det.names,
                        names_from_metadata=det.info.names_from_metadata)


def _ensure_names_metadata(path: Path, names) -> None:
    """Write the ``names`` metadata if the exporter left it out (older Ultralytics did for some tasks)."""
    import onnx

    model = onnx.load(str(path))
    if any(p.key == "names" for p in model.metadata_props):
        return
    entry = model.metadata_props.add()
    entry.key = "names"
    entry.value = str(dict(names) if isinstance(names, dict) else dict(enumerate(names)))
    onnx.save(model, str(path))


def _test_image(shape: tuple[int, int]) -> np.ndarray:
    """A deterministic textured picture at the model's input size, for timing only."""
    h, w = shape
    rng = np.random.default_rng(0)
    img = cv2.resize(rng.integers(0, 256, (h // 8 + 1, w // 8 + 1, 3), dtype=np.uint8), (w, h),
                     interpolation=cv2.INTER_LINEAR)
    return img


def check_model(path: str | os.PathLike, threads: int = 2, runs: int = 5) -> ModelCheck:
    """Load a model, report its input size and classes, and time a test inference.

    The first run (which allocates onnxruntime's buffers) is a warm-up and is
    not counted; ``inference_ms`` is the median of ``runs`` further runs.
    """
    t0 = time.perf_counter()
    det = YoloDetector(path, DetectorSettings(threads=threads))
    load_ms = (time.perf_counter() - t0) * 1000.0
    img = _test_image(det.input_shape)
    blob, _ = det.preprocess(img)
    det.infer(blob)
    times = []
    for _ in range(max(1, runs)):
        t = time.perf_counter()
        out = det.infer(blob)
        times.append((time.perf_counter() - t) * 1000.0)
    expected_rows = 4 + len(det.names)
    if out.ndim != 3 or out.shape[1] != expected_rows:
        raise ModelError(f"detection model {str(det.path)!r} produced output of shape {out.shape}; "
                         f"expected 1×{expected_rows}×anchors")
    return ModelCheck(path=det.path, input_shape=det.input_shape, names=det.names,
                      names_from_metadata=det.info.names_from_metadata, load_ms=load_ms,
                      inference_ms=statistics.median(times), runs=len(times), threads=threads,
                      metadata=det.info.metadata)


def read_image(image_path: str | os.PathLike) -> np.ndarray:
    """A BGR uint8 image from a file, or an :class:`ImageError` naming it."""
    p = Path(image_path).expanduser()
    if not p.is_file():
        raise ImageError(f"image {str(p)!r} does not exist")
    img = cv2.imread(str(p), cv2.IMREAD_COLOR)
    if img is None:
        raise ImageError(f"image {str(p)!r} is not a picture OpenCV can read (JPEG, PNG, BMP, TIFF, ...)")
    return img


def detect_image(image_path: str | os.PathLike, model_path: str | os.PathLike, conf: float = 0.25,
                 save: str | os.PathLike | None = None, iou: float = 0.45,
                 threads: int = 2) -> DetectionResult:
    """Detect objects in a photo; with ``save``, also write a copy with the boxes drawn.

    ``[d.to_dict() for d in result]`` is the ``--json`` form: class,
    confidence and box ``[x1, y1, x2, y2]`` in the photo's pixels.
    """
    img = read_image(image_path)
    det = YoloDetector(model_path, DetectorSettings(conf_threshold=conf, iou_threshold=iou, threads=threads))
    result = det.detect(img, bgr=True)
    if save is not None:
        s = Path(save).expanduser()
        s.parent.mkdir(parents=True, exist_ok=True)
        try:
            ok = cv2.imwrite(str(s), draw_detections(img, result))
        except cv2.error as exc:
            raise ImageError(f"cannot write the annotated image {str(s)!r}: {exc}") from exc
        if not ok:
            raise ImageError(f"cannot write the annotated image {str(s)!r} (unknown extension or "
                             "unwritable directory)")
    return result
