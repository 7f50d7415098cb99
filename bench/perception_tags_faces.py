#!/usr/bin/env python3
"""AprilTag and face recognition time per 640×480 frame, each against its peer in the same run.

Tags: fetchd's ``TagDetector.detect`` (pupil-apriltags with pose, world pose
and destination names) on a scene with two tag36h11 markers drawn by
cv2.aruco at known poses, against OpenCV's own ``cv2.aruco.ArucoDetector``
(``DICT_APRILTAG_36h11``, AprilTag corner refinement) plus ``solvePnP`` per
marker for the pose, on the same image. Both must find the same ids.

Faces: fetchd's ``FaceRecogniser.recognise`` against the straight
face_recognition recipe (``face_locations`` + ``face_encodings`` +
``compare_faces``/``face_distance``) on the same frame with the same known
encodings and settings, every face encoded in every frame, so those figures
compare the code around dlib. Two more rows show what fetchd's settings buy:
no upsampling (faces under ~80 px are lost), and a 10 Hz stream of a scene
where people stand still, where ``faces.reuse_s`` keeps identities instead of
re-encoding (dlib's encoder, ~80 ms a face here, is the dear part). The
face set's start-up is timed too: encoding the photos from scratch (what the
straight recipe does each time a program starts) against loading fetchd's
on-disk cache. Both must give the same names.

Calls alternate frame by frame so that load from other processes on a
shared machine hits both alike; figures are medians and 90th percentiles.

    .venv/bin/python bench/perception_tags_faces.py [--runs 20] [--json]

Exit status 1 when fetchd and the peer disagree (a correctness failure);
timings are reported, not enforced.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from fetchd.drivers.types import Intrinsics

INTR = Intrinsics(640, 480, 614.0, 614.0, 319.5, 239.5)
TAG_SIZE = 0.173


def _stats(xs: list[float]) -> dict:
    xs = sorted(xs)
    return {"median_ms": statistics.median(xs), "p90_ms": xs[min(len(xs) - 1, int(0.9 * len(xs)))],
            "min_ms": xs[0], "n": len(xs)}


def _ms(f) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = f()
    return (time.perf_counter() - t0) * 1000.0, out


# ---------------------------------------------------------------- scenes

def _rot(yaw: float, pitch: float) -> np.ndarray:
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    return np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]]) @ np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])


def tag_scene() -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """Noise-textured background with tags 2 and 5 warped in at known camera-frame poses."""
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:480, 0:640]
    grey = np.clip(90 + 60 * np.sin(xx / 37.0) * np.cos(yy / 53.0) + rng.normal(0, 6, xx.shape), 0, 255)
    scene = np.dstack([grey.astype(np.uint8)] * 3)
    poses = {2: (_rot(math.radians(25), math.radians(-10)), np.array([-0.35, 0.05, 1.6])),
             5: (_rot(math.radians(-15), 0.0), np.array([0.45, -0.1, 2.3]))}
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    cell = 12
    truth = {}
    for tag_id, (r, t) in poses.items():
        marker = cv2.copyMakeBorder(cv2.aruco.generateImageMarker(dictionary, tag_id, 8 * cell),
                                    2 * cell, 2 * cell, 2 * cell, 2 * cell, cv2.BORDER_CONSTANT, value=255)
        n = marker.shape[0]
        half = TAG_SIZE * 12 / 8 / 2
        plate = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]])
        cam = plate @ r.T + t
        dst = np.float32(np.stack([cam[:, 0] / cam[:, 2] * INTR.fx + INTR.cx,
                                   cam[:, 1] / cam[:, 2] * INTR.fy + INTR.cy], 1))
        src = np.float32([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]])
        h = cv2.getPerspectiveTransform(src, dst)
        warped = cv2.warpPerspective(marker, h, (640, 480), flags=cv2.INTER_AREA)
        mask = cv2.warpPerspective(np.full_like(marker, 255), h, (640, 480), flags=cv2.INTER_NEAREST) > 0
        scene[mask] = warped[mask][:, None]
        truth[tag_id] = t
    return scene, truth


def _faces() -> dict[str, np.ndarray]:
    import skimage.data
    from matplotlib import cbook
    hopper = cv2.cvtColor(cv2.imread(str(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False))),
                          cv2.COLOR_BGR2RGB)
    return {"astronaut": np.ascontiguousarray(skimage.data.astronaut()[10:240, 110:330]),
            "Grace Hopper": hopper}


def face_scene(faces: dict[str, np.ndarray]) -> np.ndarray:
    """640×480 noise with the astronaut (face ~70 px) and Grace Hopper (face ~75 px) pasted in."""
    rng = np.random.default_rng(11)
    img = rng.integers(90, 150, (480, 640, 3), dtype=np.uint8)
    for (name, scale, x, y) in (("astronaut", 0.8, 40, 120), ("Grace Hopper", 0.4, 400, 100)):
        small = cv2.resize(faces[name], None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        img[y:y + small.shape[0], x:x + small.shape[1]] = small
    return img


# ---------------------------------------------------------------- tags

def bench_tags(runs: int, warmup: int) -> dict:
    from fetchd.perception.tags import Destinations, TagDetector
    scene, truth = tag_scene()
    gray = cv2.cvtColor(scene, cv2.COLOR_RGB2GRAY)
    dests = Destinations([{"id": 2, "name": "banana bin"}, {"id": 5, "name": "toy box"}])
    ours = {d: TagDetector("tag36h11", TAG_SIZE, destinations=dests, threads=1, decimate=d)
            for d in (1.0, 2.0)}
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_APRILTAG
    aruco = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), params)
    k = INTR.matrix()
    half = TAG_SIZE / 2
    obj = np.array([[-half, half, 0], [half, half, 0], [half, -half, 0], [-half, -half, 0]], np.float32)

    def peer():
        corners, ids, _ = aruco.detectMarkers(gray)
        out = {}
        for c, i in zip(corners, [] if ids is None else ids.ravel()):
            ok, _, tvec = cv2.solvePnP(obj, c.reshape(4, 2), k, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            out[int(i)] = float(np.linalg.norm(tvec))
        return out

    times: dict[str, list[float]] = {"fetchd decimate 1": [], "fetchd decimate 2": [],
                                     "cv2.aruco + solvePnP": []}
    res = {}
    for i in range(warmup + runs):
        t1, r1 = _ms(lambda: ours[1.0].detect(scene, INTR))
        t2, r2 = _ms(lambda: ours[2.0].detect(scene, INTR))
        t3, r3 = _ms(peer)
        if i >= warmup:
            times["fetchd decimate 1"].append(t1)
            times["fetchd decimate 2"].append(t2)
            times["cv2.aruco + solvePnP"].append(t3)
        res = {"fetchd decimate 1": {t.tag_id: t.distance for t in r1},
               "fetchd decimate 2": {t.tag_id: t.distance for t in r2}, "cv2.aruco + solvePnP": r3}
    true_dist = {i: float(np.linalg.norm(t)) for i, t in truth.items()}
    rows = {}
    for name, ts in times.items():
        found = res[name]
        rows[name] = {**_stats(ts), "ids": sorted(found),
                      "max_distance_error_pct": max((100 * abs(found[i] - true_dist[i]) / true_dist[i]
                                                     for i in found if i in true_dist), default=None)}
    agree = all(r["ids"] == sorted(truth) for r in rows.values())
    return {"image": "640x480 synthetic, tags 2 and 5 at 1.6 m and 2.3 m", "rows": rows, "agree": agree}


# ---------------------------------------------------------------- faces

def bench_faces(runs: int, warmup: int) -> dict:
    import face_recognition as fr
    from fetchd.perception.face_store import FaceStore
    from fetchd.perception.faces import DlibFaceEncoder, FaceRecogniser
    faces = _faces()
    frame = face_scene(faces)
    tol, upsample = 0.6, 1
    with tempfile.TemporaryDirectory() as tmp:
        photos = Path(tmp) / "photos"
        photos.mkdir()
        paths = {}
        for name, rgb in faces.items():
            paths[name] = photos / f"{name.replace(' ', '_')}.png"
            cv2.imwrite(str(paths[name]), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        enc = DlibFaceEncoder("hog", upsample, 1)
        store = FaceStore(Path(tmp) / "set")
        for name, p in paths.items():
            (store.root / name).mkdir(parents=True, exist_ok=True)
            (store.root / name / p.name).write_bytes(p.read_bytes())

        # start-up: the straight recipe encodes every photo; fetchd encodes once, then loads the cache
        def straight_startup():
            names, encs = [], []
            for name, p in paths.items():
                img = fr.load_image_file(str(p))
                e = fr.face_encodings(img, fr.face_locations(img, upsample))
                names.append(name)
                encs.append(e[0])
            return names, encs
        t_cold, _ = _ms(lambda: store.load(enc))
        t_straight_start, (known_names, known_encs) = _ms(straight_startup)
        t_warm, _ = _ms(lambda: store.load(enc))
        rec = FaceRecogniser(store, enc, tolerance=tol)
        # the same pipeline without upsampling: ~4x less HOG work, but faces under ~80 px vanish
        store0 = FaceStore(Path(tmp) / "set0")
        for name, p in paths.items():
            (store0.root / name).mkdir(parents=True, exist_ok=True)
            (store0.root / name / p.name).write_bytes(p.read_bytes())
        rec0 = FaceRecogniser(store0, DlibFaceEncoder("hog", 0, 1), tolerance=tol)

        def straight():
            locs = fr.face_locations(frame, upsample)
            encs = fr.face_encodings(frame, locs)
            out = []
            for e in encs:
                hits = fr.compare_faces(known_encs, e, tol)
                dist = fr.face_distance(known_encs, e)
                j = int(np.argmin(dist))
                out.append(known_names[j] if hits[j] else "unknown")
            return sorted(out)

        t_ours, t_peer, t_zero, t_reuse = [], [], [], []
        names_ours = names_peer = names_zero = names_reuse = []
        for i in range(warmup + runs):
            a, r = _ms(lambda: rec.recognise(frame))                       # no stamp: encode all
            b, names_peer = _ms(straight)
            c, r0 = _ms(lambda: rec0.recognise(frame))
            d, rr = _ms(lambda: rec.recognise(frame, stamp=i * 0.1))        # a 10 Hz stream
            names_ours = sorted(f.name for f in r)
            names_zero = sorted(f.name for f in r0)
            names_reuse = sorted(f.name for f in rr)
            if i >= warmup:
                t_ours.append(a)
                t_peer.append(b)
                t_zero.append(c)
                t_reuse.append(d)
    return {"image": "640x480 synthetic, astronaut and Grace Hopper (faces ~70-75 px), upsample 1",
            "rows": {"fetchd FaceRecogniser.recognise": {**_stats(t_ours), "names": names_ours},
                     "face_recognition straight": {**_stats(t_peer), "names": names_peer},
                     "fetchd, upsample 0 (info)": {**_stats(t_zero), "names": names_zero},
                     "fetchd, 10 Hz stream, reuse_s 1": {**_stats(t_reuse), "names": names_reuse}},
            "startup_ms": {"fetchd first load (encode + write cache)": t_cold,
                           "fetchd cached load": t_warm, "face_recognition encode photos": t_straight_start},
            "agree": names_ours == names_peer == names_reuse == ["Grace Hopper", "astronaut"]}


# ---------------------------------------------------------------- report

def _print_rows(title: str, rep: dict, extra_key: str) -> None:
    print(f"\n{title}: {rep['image']}")
    print(f"{'':34}{'median ms':>10}{'p90 ms':>9}{'min ms':>9}   result")
    for name, r in rep["rows"].items():
        extra = r[extra_key]
        if extra_key == "ids" and r.get("max_distance_error_pct") is not None:
            extra = f"{extra}  max distance error {r['max_distance_error_pct']:.2f}%"
        print(f"{name:34}{r['median_ms']:>10.2f}{r['p90_ms']:>9.2f}{r['min_ms']:>9.2f}   {extra}")
    print("agreement: " + ("same result" if rep["agree"] else "RESULTS DIFFER"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=20, help="timed frames per case (default 20)")
    ap.add_argument("--warmup", type=int, default=2, help="untimed frames first (default 2)")
    ap.add_argument("--json", action="store_true", help="print the report as JSON")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)   # compare single-threaded code; the daemon shares 2 cores with YOLO
    report = {"tags": bench_tags(args.runs, args.warmup)}
    try:
        report["faces"] = bench_faces(args.runs, args.warmup)
    except ImportError as exc:
        report["faces"] = {"skipped": f"face_recognition/scikit-image/matplotlib not importable: {exc}"}
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print_rows("AprilTags (tag36h11, 1 thread)", report["tags"], "ids")
        if "skipped" in report["faces"]:
            print(f"\nfaces: skipped ({report['faces']['skipped']})")
        else:
            _print_rows("Faces (HOG)", report["faces"], "names")
            print("face-set start-up: " + ", ".join(f"{k} {v:.0f} ms"
                                                     for k, v in report["faces"]["startup_ms"].items()))
    ok = report["tags"]["agree"] and report["faces"].get("agree", True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
