"""Opening an ONNX model with onnxruntime on the CPU, with errors a user can act on.

onnxruntime's own exceptions ("[ONNXRuntimeError] : 7 : INVALID_PROTOBUF")
name neither the file nor a remedy; every failure here becomes a
:class:`ModelError` that names the path, says what is wrong with it and how to
get a working model.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import HOW_TO_GET_A_MODEL, ModelError


def resolve_model_path(path: str | os.PathLike) -> Path:
    """Expand ``~`` and check the file exists and is readable; raise ModelError otherwise."""
    if path is None or str(path) == "":
        raise ModelError(f"no detection model configured (perception.model is empty); {HOW_TO_GET_A_MODEL}")
    p = Path(path).expanduser()
    if not p.exists():
        raise ModelError(f"detection model {str(p)!r} does not exist; {HOW_TO_GET_A_MODEL}")
    if p.is_dir():
        raise ModelError(f"detection model {str(p)!r} is a directory, not an .onnx file; {HOW_TO_GET_A_MODEL}")
    if not os.access(p, os.R_OK):
        raise ModelError(f"detection model {str(p)!r} is not readable by this user "
                         f"(uid {os.getuid()}); fix its permissions or {HOW_TO_GET_A_MODEL}")
    if p.suffix.lower() == ".pt":
        raise ModelError(f"detection model {str(p)!r} is PyTorch weights, which fetchd does not run; "
                         f"convert it with `fetchd model export --weights {p}` and point "
                         "perception.model at the .onnx it writes")
    return p


def open_session(path: str | os.PathLike, threads: int = 0, optimize: bool = True):
    """An ``onnxruntime.InferenceSession`` on the CPU provider.

    ``threads`` sets ``intra_op_num_threads`` (0: onnxruntime's default, one per
    core). Inter-op parallelism stays at 1 because a YOLO graph is a chain, and
    extra pools would only compete with the control loop for the cores.
    ``optimize=False`` skips graph optimisation, for callers that only read
    metadata.
    """
    import onnxruntime as ort

    p = resolve_model_path(path)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = int(threads)
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = (ort.GraphOptimizationLevel.ORT_ENABLE_ALL if optimize
                                     else ort.GraphOptimizationLevel.ORT_DISABLE_ALL)
    opts.log_severity_level = 3
    try:
        return ort.InferenceSession(str(p), sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises several unrelated pybind types
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"detection model {str(p)!r} cannot be loaded (corrupt, truncated or not an "
                         f"ONNX file: {reason}); {HOW_TO_GET_A_MODEL}") from exc
