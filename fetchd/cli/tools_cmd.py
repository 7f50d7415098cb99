"""``fetchd model export|check``, ``fetchd detect`` and ``fetchd sim snapshot``.

Thin command-line shells over :mod:`fetchd.perception.model_tools` and
:mod:`fetchd.sim_driver.snapshot`; heavy imports happen inside the handlers so
``fetchd run`` never pays for them and a missing extra is a clear message.
"""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import FetchdError
from .commands import command


def _fail(exc: Exception) -> int:
    print(f"fetchd: {exc}", file=sys.stderr)
    return 1


def _model_args(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    e = sub.add_parser("export", help="convert Ultralytics weights (.pt) to ONNX (needs the 'export' extra)")
    e.add_argument("--weights", required=True, help="e.g. yolov8n.pt")
    e.add_argument("--imgsz", type=int, default=640, help="network input size (default 640)")
    e.add_argument("--out", help="output .onnx path (default: the model directory, $FETCHD_MODEL_DIR or ~/.local/share/fetchd/models, where `fetchd demo` finds it)")
    c = sub.add_parser("check", help="print a model's input size and classes, time a test inference")
    c.add_argument("path")
    c.add_argument("--threads", type=int, default=2)
    c.add_argument("--json", action="store_true")


@command("model", "export or check a YOLO detection model", _model_args)
def model(args: argparse.Namespace) -> int:
    from ..perception import model_tools
    try:
        if args.action == "export":
            if args.imgsz < 32 or args.imgsz % 32:
                return _fail(ValueError(f"--imgsz {args.imgsz}: must be a multiple of 32, at least 32"))
            result = model_tools.export_model(args.weights, args.imgsz, args.out)
            print(f"exported {result.path}")
            return 0
        check = model_tools.check_model(args.path, threads=args.threads)
    except FetchdError as exc:
        return _fail(exc)
    print(json.dumps(check.to_dict(), indent=2) if args.json else check.format())
    return 0


def _detect_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("image", help="a photo (JPEG, PNG, ...)")
    p.add_argument("--model", help="ONNX model (default: perception.model from --config)")
    p.add_argument("--config", help="config file whose perception.model to use")
    p.add_argument("--conf", type=float, default=0.25, help="confidence threshold (default 0.25)")
    p.add_argument("--json", action="store_true", help="print [{class, confidence, box}] as JSON")
    p.add_argument("--save", metavar="PATH", help="write a copy with the boxes drawn")


@command("detect", "print the objects YOLO finds in a photo", _detect_args)
def detect(args: argparse.Namespace) -> int:
    from .. import config as config_mod
    from ..perception import model_tools
    try:
        model_path = args.model or config_mod.load(args.config)["perception"]["model"]
        if not model_path:
            raise FetchdError("no model: pass --model PATH or set perception.model in --config "
                              "(get one with `fetchd model export --weights yolov8n.pt`)")
        if not 0.0 <= args.conf <= 1.0:
            raise FetchdError(f"--conf {args.conf}: must be in [0, 1]")
        result = model_tools.detect_image(args.image, model_path, conf=args.conf, save=args.save)
    except FetchdError as exc:
        return _fail(exc)
    if args.json:
        print(json.dumps([d.to_dict() for d in result.detections]))
    else:
        for d in result.detections:
            x1, y1, x2, y2 = d.box
            print(f"{d.class_name:15s} {d.confidence:.2f}  [{x1:.0f}, {y1:.0f}, {x2:.0f}, {y2:.0f}]")
        t = result.timing
        print(f"{len(result.detections)} objects; preprocess {t.preprocess_ms:.1f} ms, inference "
              f"{t.inference_ms:.1f} ms, postprocess {t.postprocess_ms:.1f} ms"
              + (f"; annotated copy: {args.save}" if args.save else ""))
    return 0


def _sim_args(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    s = sub.add_parser("snapshot", help="write the camera's colour and depth and a top-down picture")
    s.add_argument("--world", default="home-1", help="home-1 or random")
    s.add_argument("--seed", type=int, default=1, help="seed for --world random")
    s.add_argument("--out", required=True, metavar="DIR")


@command("sim", "simulator tools (needs the 'sim' extra)", _sim_args)
def sim(args: argparse.Namespace) -> int:
    try:
        from ..sim_driver.snapshot import write_snapshot
    except ModuleNotFoundError as exc:
        return _fail(FetchdError(f"the simulator needs '{exc.name}': pip install '.[sim]'"))
    try:
        paths = write_snapshot(args.world, args.seed, args.out)
    except FetchdError as exc:
        return _fail(exc)
    for name, path in paths.items():
        print(f"{name:10s} {path}")
    return 0
