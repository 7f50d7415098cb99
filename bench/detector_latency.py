#!/usr/bin/env python3
"""Detector latency: fetchd's YOLO pipeline against Ultralytics' predictor, same file, same image.

Per-frame latency split into preprocess, inference and postprocess, at the
model's 640×640 input, with 1 and 2 onnxruntime threads, for fetchd's
``YoloDetector`` and, in the same run, ``ultralytics.YOLO(onnx).predict`` on
the same ONNX file and the same decoded image (a frame in memory, as the
daemon gets it). The two are called alternately, frame by frame, so that load
from other processes on the machine hits both alike. Ultralytics builds its
onnxruntime session with default options (one thread per core); for each
thread count its session is rebuilt from the same file with that
``intra_op_num_threads``, so inference is compared like for like and only the
code around it differs. On a shared machine the inference time swings with
other processes' load, far more than the code around it costs; the report
therefore also gives, per frame, the time outside inference (end-to-end minus
inference), which is the part the two implementations actually differ in.

    .venv-export/bin/python bench/detector_latency.py           # with the Ultralytics peer
    .venv/bin/python bench/detector_latency.py                  # fetchd alone (no ultralytics there)
    ... --runs 50 --threads 1,2 --model M.onnx --image I.jpg --json

Goals (issue 4): fetchd's end-to-end median below Ultralytics', identical
detections, and fetchd's pre- plus post-processing under 10% of its inference.
Exit status 1 when the detections differ (a correctness failure); the timing
goals are reported, not enforced, since they depend on the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from fetchd.perception.detector import DetectorSettings, YoloDetector

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def _stats(xs: list[float]) -> dict:
    xs = sorted(xs)
    return {"median": statistics.median(xs), "p90": xs[min(len(xs) - 1, int(0.9 * len(xs)))],
            "min": xs[0]}


def _load_ultralytics():
    # torch's OpenMP pool spin-waits after each of Ultralytics' small pre/post ops and would steal
    # a core from the next onnxruntime call (ours and theirs alike); passive waiting keeps the
    # interleaved measurements independent. It must be set before torch is imported.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    os.environ.setdefault("YOLO_OFFLINE", "1")
    os.environ.setdefault("YOLO_CONFIG_DIR", tempfile.mkdtemp(prefix="yolo-config-"))
    try:
        import ultralytics
    except ImportError:
        return None
    return ultralytics


def _ultralytics_model(ultralytics, model_path: Path, threads: int, image: np.ndarray, imgsz: int):
    """A YOLO on the ONNX file whose onnxruntime session has ``threads`` intra-op threads."""
    import onnxruntime as ort

    yolo = ultralytics.YOLO(str(model_path), task="detect")
    yolo.predict(image, imgsz=imgsz, verbose=False)          # builds the predictor and its backend
    backend = yolo.predictor.model.backend
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    backend.session = ort.InferenceSession(str(model_path), opts, providers=["CPUExecutionProvider"])
    return yolo


def _as_rows_fetchd(result):
    return sorted(((d.class_id, d.confidence, d.box) for d in result), key=lambda r: (r[0], -r[1]))


def _as_rows_ultra(result):
    b = result.boxes
    rows = [(int(c), float(s), tuple(float(v) for v in xyxy))
            for c, s, xyxy in zip(b.cls.cpu().numpy(), b.conf.cpu().numpy(), b.xyxy.cpu().numpy())]
    return sorted(rows, key=lambda r: (r[0], -r[1]))


def _agreement(ours, theirs) -> dict:
    same = len(ours) == len(theirs) and all(a[0] == b[0] for a, b in zip(ours, theirs))
    if not same:
        return {"identical_classes": False, "n_fetchd": len(ours), "n_ultralytics": len(theirs)}
    dc = max((abs(a[1] - b[1]) for a, b in zip(ours, theirs)), default=0.0)
    dp = max((float(np.max(np.abs(np.subtract(a[2], b[2])))) for a, b in zip(ours, theirs)), default=0.0)
    return {"identical_classes": True, "n_fetchd": len(ours), "n_ultralytics": len(theirs),
            "max_conf_diff": dc, "max_corner_px": dp}


def run(model_path: Path, image_path: Path, threads_list: list[int], runs: int, warmup: int,
        conf: float, iou: float, with_peer: bool) -> dict:
    image = cv2.imread(str(image_path))
    if image is None:
        raise SystemExit(f"cannot read {image_path}")
    ultralytics = _load_ultralytics() if with_peer else None
    report = {"model": str(model_path), "image": str(image_path), "image_shape": list(image.shape[:2]),
              "runs": runs, "conf": conf, "iou": iou, "cases": []}
    for threads in threads_list:
        det = YoloDetector(model_path, DetectorSettings(conf_threshold=conf, iou_threshold=iou,
                                                        threads=threads))
        imgsz = det.input_shape[0]
        yolo = _ultralytics_model(ultralytics, model_path, threads, image, imgsz) if ultralytics else None
        f_pre, f_inf, f_post, f_e2e = [], [], [], []
        u_pre, u_inf, u_post, u_e2e = [], [], [], []
        ours = theirs = None
        for i in range(warmup + runs):
            t0 = time.perf_counter()
            res = det.detect(image, bgr=True)
            t1 = time.perf_counter()
            if i >= warmup:
                f_pre.append(res.timing.preprocess_ms)
                f_inf.append(res.timing.inference_ms)
                f_post.append(res.timing.postprocess_ms)
                f_e2e.append((t1 - t0) * 1000.0)
            ours = res
            if yolo is not None:
                t0 = time.perf_counter()
                r = yolo.predict(image, conf=conf, iou=iou, imgsz=imgsz, verbose=False)[0]
                t1 = time.perf_counter()
                if i >= warmup:
                    u_pre.append(r.speed["preprocess"])
                    u_inf.append(r.speed["inference"])
                    u_post.append(r.speed["postprocess"])
                    u_e2e.append((t1 - t0) * 1000.0)
                theirs = r
        case = {"threads": threads, "input": list(det.input_shape),
                "fetchd": {"preprocess_ms": _stats(f_pre), "inference_ms": _stats(f_inf),
                           "postprocess_ms": _stats(f_post), "end_to_end_ms": _stats(f_e2e),
                           "overhead_ms": _stats([e - i for e, i in zip(f_e2e, f_inf)])},
                "detections": [d.to_dict() for d in ours]}
        if yolo is not None:
            case["ultralytics"] = {"preprocess_ms": _stats(u_pre), "inference_ms": _stats(u_inf),
                                   "postprocess_ms": _stats(u_post), "end_to_end_ms": _stats(u_e2e),
                                   "overhead_ms": _stats([e - i for e, i in zip(u_e2e, u_inf)])}
            case["agreement"] = _agreement(_as_rows_fetchd(ours), _as_rows_ultra(theirs))
        f = case["fetchd"]
        case["fetchd_glue_fraction"] = ((f["preprocess_ms"]["median"] + f["postprocess_ms"]["median"])
                                        / f["inference_ms"]["median"])
        report["cases"].append(case)
    if ultralytics is not None:
        report["ultralytics_version"] = ultralytics.__version__
    return report


def _print(report: dict) -> bool:
    print(f"detector latency: {report['model']}")
    print(f"image {report['image']} ({report['image_shape'][1]}x{report['image_shape'][0]}), "
          f"{report['runs']} timed runs per case, medians (p90) in ms")
    ok = True
    header = f"{'':24}{'preprocess':>16}{'inference':>16}{'postprocess':>16}{'end-to-end':>16}"
    for case in report["cases"]:
        print(f"\n-- {case['threads']} thread(s), input {case['input'][1]}x{case['input'][0]}")
        print(header)
        for who in ("fetchd", "ultralytics"):
            if who not in case:
                continue
            s = case[who]
            cells = "".join(f"{s[k]['median']:>9.2f} ({s[k]['p90']:>5.1f})"
                            for k in ("preprocess_ms", "inference_ms", "postprocess_ms", "end_to_end_ms"))
            name = who if who == "fetchd" else f"ultralytics {report.get('ultralytics_version', '')}"
            print(f"{name:24}{cells}")
        glue = case["fetchd_glue_fraction"]
        print(f"fetchd pre+post = {100 * glue:.1f}% of inference (goal < 10%): "
              f"{'met' if glue < 0.10 else 'NOT met'}")
        if "ultralytics" in case:
            fe, ue = case["fetchd"]["end_to_end_ms"]["median"], case["ultralytics"]["end_to_end_ms"]["median"]
            print(f"end-to-end median fetchd {fe:.1f} ms vs ultralytics {ue:.1f} ms: "
                  f"{'fetchd faster' if fe < ue else 'fetchd NOT faster'} ({ue - fe:+.1f} ms)")
            fo, uo = case["fetchd"]["overhead_ms"]["median"], case["ultralytics"]["overhead_ms"]["median"]
            print(f"time outside inference per frame (end-to-end - inference, the code that differs): "
                  f"fetchd {fo:.2f} ms vs ultralytics {uo:.2f} ms")
            a = case["agreement"]
            if a["identical_classes"]:
                print(f"detections: {a['n_fetchd']} each, same classes, max |Δconf| {a['max_conf_diff']:.2e}, "
                      f"max corner gap {a['max_corner_px']:.4f} px")
                if a["max_conf_diff"] > 0.02 or a["max_corner_px"] > 1.0:
                    ok = False
            else:
                print(f"detections DIFFER: fetchd {a['n_fetchd']} vs ultralytics {a['n_ultralytics']}")
                ok = False
        else:
            print("(ultralytics not importable here: run with .venv-export/bin/python for the peer)")
        print("fetchd detections: " + ", ".join(f"{d['class']} {d['confidence']:.2f}"
                                                for d in case["detections"]))
    return ok


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", type=Path, default=SHARED / "models" / "yolov8n_coco_int8.onnx")
    ap.add_argument("--image", type=Path, default=SHARED / "images" / "bus.jpg")
    ap.add_argument("--threads", default="1,2", help="comma-separated onnxruntime thread counts")
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--conf", type=float, default=0.25)
    ap.add_argument("--iou", type=float, default=0.45)
    ap.add_argument("--no-peer", action="store_true", help="skip Ultralytics even if it is installed")
    ap.add_argument("--json", action="store_true", help="print the report as JSON")
    args = ap.parse_args(argv)
    threads = [int(t) for t in args.threads.split(",") if t.strip()]
    report = run(args.model, args.image, threads, args.runs, args.warmup, args.conf, args.iou,
                 with_peer=not args.no_peer)
    if args.json:
        print(json.dumps(report, indent=2))
        ok = all(c.get("agreement", {"identical_classes": True})["identical_classes"] for c in report["cases"])
    else:
        ok = _print(report)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
