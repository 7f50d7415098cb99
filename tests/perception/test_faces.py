"""Faces: enrolment, recognition at a small face size, unknowns, refusals, the cache, the CLI.

People: ``skimage.data.astronaut()`` (cropped to the head: the full photo has a
second face-like patch on the suit) and matplotlib's ``grace_hopper.jpg``,
whose encodings are ~0.70 apart. A third person comes from scikit-image's
bundled LFW subset (image 49, > 0.8 from both); the non-face is Chelsea the
cat. Everything runs on the real face_recognition engine; the rate limiter
and name checks, which need no engine, run even without it.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from fetchd.drivers.types import Intrinsics, RGBDFrame
from fetchd.perception.face_store import (CACHE_NAME, EnrolmentError, FaceSetError, FaceStore, KnownFaces,
                                          validate_name)
from fetchd.perception.faces import UNKNOWN, FaceRecogniser, RateLimiter

try:
    import face_recognition  # noqa: F401
    HAVE_FR = True
except (ImportError, SystemExit):   # SystemExit: face_recognition without its models
    HAVE_FR = False

needs_fr = pytest.mark.skipif(not HAVE_FR, reason="face_recognition is not importable: pip install "
                              "dlib-bin 'setuptools<81' && pip install --no-deps face_recognition "
                              "face_recognition_models Click")


# ---------------------------------------------------------------- images

def _astronaut_head() -> np.ndarray:
    skdata = pytest.importorskip("skimage.data", reason="needs scikit-image (pip install scikit-image)")
    return np.ascontiguousarray(skdata.astronaut()[10:240, 110:330])


def _hopper() -> np.ndarray:
    cbook = pytest.importorskip("matplotlib.cbook", reason="needs matplotlib")
    path = cbook.get_sample_data("grace_hopper.jpg", asfileobj=False)
    return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)


def _stranger() -> np.ndarray:
    skdata = pytest.importorskip("skimage.data")
    face = (skdata.lfw_subset()[49] * 255).astype(np.uint8)
    return np.dstack([cv2.resize(face, (150, 150), interpolation=cv2.INTER_CUBIC)] * 3)


def _cat() -> np.ndarray:
    skdata = pytest.importorskip("skimage.data")
    return skdata.chelsea()


def _save(path: Path, rgb: np.ndarray) -> Path:
    assert cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return path


def _scene(*faces: tuple[np.ndarray, float, int, int]) -> np.ndarray:
    """640×480 grey noise with each (image, scale, x, y) pasted in."""
    rng = np.random.default_rng(11)
    img = rng.integers(90, 150, (480, 640, 3), dtype=np.uint8)
    for face, scale, x, y in faces:
        small = cv2.resize(face, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        h, w = small.shape[:2]
        img[y:y + h, x:x + w] = small
    return img


class CountingEncoder:
    """The real encoder, counting how often it encodes (to prove the cache is used)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.settings = inner.settings
        self.encodes = 0

    def locate(self, rgb):
        return self.inner.locate(rgb)

    def encode(self, rgb, boxes):
        self.encodes += 1
        return self.inner.encode(rgb, boxes)


@pytest.fixture(scope="module")
def encoder():
    if not HAVE_FR:
        pytest.skip("face_recognition is not importable")
    from fetchd.perception.faces import DlibFaceEncoder
    return DlibFaceEncoder(model="hog", upsample=1, jitters=1)


@pytest.fixture(scope="module")
def enrolled(tmp_path_factory, encoder):
    """A face set with the astronaut and Grace Hopper enrolled through FaceStore.add."""
    tmp = tmp_path_factory.mktemp("faces")
    photos = tmp / "photos"
    photos.mkdir()
    store = FaceStore(tmp / "set")
    a = store.add("astronaut", _save(photos / "eileen.png", _astronaut_head()), encoder)
    h = store.add("Grace Hopper", _save(photos / "hopper.jpg", _hopper()), encoder)
    return store, a, h, photos


# ---------------------------------------------------------------- tests

@needs_fr
def test_enrolment_stores_photos_and_cached_encodings(enrolled, encoder):
    store, a, h, _ = enrolled
    assert set(store.people()) == {"astronaut", "Grace Hopper"}
    assert a.parent == store.root / "astronaut" and a.suffix == ".png"
    assert (store.root / CACHE_NAME).is_file()
    counting = CountingEncoder(encoder)
    known = store.load(counting)
    assert counting.encodes == 0 and known.reused == 2 and known.computed == 0
    assert sorted(known.people) == ["Grace Hopper", "astronaut"]
    assert store.cached_status() == {"astronaut": (1, 1), "Grace Hopper": (1, 1)}


@needs_fr
def test_recognition_at_a_small_face_size(enrolled, encoder):
    store, *_ = enrolled
    rec = FaceRecogniser(store, encoder, tolerance=0.6)
    # faces about 45 and 50 px tall in a 640×480 frame
    scene = _scene((_astronaut_head(), 0.5, 60, 150), (_hopper(), 0.27, 420, 120))
    found = rec.recognise(scene, stamp=1.0)
    assert sorted(f.name for f in found) == ["Grace Hopper", "astronaut"]
    for f in found:
        assert f.box[3] - f.box[1] < 70          # it really is a small face
        assert f.confidence == pytest.approx(1.0 - f.distance) and f.confidence > 0.4
        assert f.stamp == 1.0
    by_name = {f.name: f for f in found}
    assert by_name["astronaut"].box[0] < 320 < by_name["Grace Hopper"].box[0]


@needs_fr
def test_a_face_too_small_for_the_frame_pass_is_found_in_the_persons_head_region(enrolled, encoder):
    store, *_ = enrolled
    rec = FaceRecogniser(store, encoder, tolerance=0.6)
    x, y, scale = 300, 100, 0.12                # a face about 28 px across: a person 3-4 m away
    scene = _scene((_hopper(), scale, x, y))
    assert rec.recognise(scene) == [], "HOG at upsample 1 misses a face this small"
    h, w = (int(round(d * scale)) for d in _hopper().shape[:2])
    person = (x - 10, y - 5, x + w + 10, y + 5 * h)    # the detector's person box: head at its top
    found = rec.recognise(scene, people=[person])
    assert [f.name for f in found] == ["Grace Hopper"]
    fx1, fy1, fx2, fy2 = found[0].box
    assert x - 5 <= fx1 < fx2 <= x + w + 5 and y - 5 <= fy1 < fy2 <= y + h + 5, "box in frame pixels"
    again = rec.recognise(scene, people=[person, person])
    assert len(again) == 1, "one face found twice is kept once"


def test_head_regions_are_the_top_of_person_boxes_and_skip_big_ones():
    from fetchd.perception.faces import HEAD_MAX_PX, head_region
    assert head_region((100, 50, 200, 450), (480, 640, 3)) == (85, 30, 215, 170)
    assert head_region((0, 0, 5, 5), (480, 640, 3)) is None, "too small to hold a face"
    big = head_region((0, 0, HEAD_MAX_PX + 100, 479), (480, 640, 3))
    assert big is None, "a near person's head is big enough for the full-frame pass"
    edge = head_region((600, 10, 700, 300), (480, 640, 3))
    assert edge[2] == 640 and edge[1] == 0, "clipped to the image"


@needs_fr
def test_a_stranger_is_unknown_and_a_cat_is_no_face(enrolled, encoder):
    store, *_ = enrolled
    rec = FaceRecogniser(store, encoder, tolerance=0.6)
    [f] = rec.recognise(_scene((_stranger(), 1.0, 200, 150)))
    assert f.name == UNKNOWN and f.distance > 0.6 and f.confidence < 0.4
    assert rec.recognise(_scene((_cat(), 0.8, 100, 60))) == []


@needs_fr
def test_no_face_and_two_faces_are_refused(enrolled, encoder, tmp_path):
    store, *_ = enrolled
    cat = _save(tmp_path / "cat.png", _cat())
    with pytest.raises(EnrolmentError, match="no face found"):
        store.add("Chelsea", cat, encoder)
    head = cv2.resize(_astronaut_head(), (220, 230))
    hop = cv2.resize(_hopper(), (220, 258))[14:244]
    two = _save(tmp_path / "two.png", np.hstack([head, hop]))
    with pytest.raises(EnrolmentError, match="found 2 faces"):
        store.add("astronaut", two, encoder)
    assert "Chelsea" not in store.people() and len(store.people()["astronaut"]) == 1


@needs_fr
def test_cache_is_reused_and_refreshed_when_a_photo_changes(tmp_path, encoder):
    store = FaceStore(tmp_path / "set")
    (tmp_path / "set" / "astronaut").mkdir(parents=True)
    (tmp_path / "set" / "Grace Hopper").mkdir()
    a = _save(tmp_path / "set" / "astronaut" / "a.png", _astronaut_head())
    h = _save(tmp_path / "set" / "Grace Hopper" / "h.png", _hopper())
    os.chmod(store.root, 0o750)                  # as systemd-tmpfiles creates it
    first = CountingEncoder(encoder)
    k1 = store.load(first)
    assert first.encodes == 2 and k1.computed == 2
    assert store.cache_path.stat().st_mode & 0o777 == 0o640   # group (fetchctl users) may read
    again = CountingEncoder(encoder)
    assert store.load(again).reused == 2 and again.encodes == 0
    # the Grace Hopper photo is replaced by a stranger's: only it is re-encoded
    _save(h, _stranger())
    os.utime(h, ns=(os.stat(h).st_atime_ns, os.stat(h).st_mtime_ns + 10**9))
    third = CountingEncoder(encoder)
    k3 = store.load(third)
    assert third.encodes == 1 and k3.reused == 1 and k3.computed == 1
    assert not np.allclose(k3.encodings[k3.names.index("Grace Hopper")],
                           k1.encodings[k1.names.index("Grace Hopper")])
    # a photo without a face is remembered as such, not re-examined each time
    _save(a, _cat())
    k4 = store.load(CountingEncoder(encoder))
    assert k4.problems == [("astronaut/a.png", "no face found")] and "astronaut" not in k4.names
    fourth = CountingEncoder(encoder)
    assert store.load(fourth).reused == 2 and fourth.encodes == 0
    # a removed photo leaves the cache
    h.unlink()
    k5 = store.load(CountingEncoder(encoder))
    assert k5.names == [] and k5.reused == 1
    with np.load(store.cache_path) as z:
        assert list(z["keys"]) == ["astronaut/a.png"]


@needs_fr
def test_a_face_that_stays_put_is_not_re_encoded_every_frame(enrolled, encoder):
    store, *_ = enrolled
    counting = CountingEncoder(encoder)
    rec = FaceRecogniser(store, counting, tolerance=0.6, reuse_s=1.0)
    still = _scene((_astronaut_head(), 0.8, 60, 120))
    names = [[f.name for f in rec.recognise(still, stamp=i / 10)] for i in range(13)]
    assert names == [["astronaut"]] * 13
    assert counting.encodes == 2                  # at t = 0 and again at t = 1.1, after reuse_s
    moved = _scene((_astronaut_head(), 0.8, 380, 160))
    [f] = rec.recognise(moved, stamp=1.3)         # somewhere else: a fresh encoding
    assert f.name == "astronaut" and counting.encodes == 3
    assert rec.encoded == 3 and rec.reused == 11
    rec.recognise(moved)                          # no stamp: always encodes
    assert counting.encodes == 4


class _NoFaces:
    settings = "none"

    def locate(self, rgb):
        return []

    def encode(self, rgb, boxes):
        return np.zeros((0, 128))


def test_rate_limiter_holds_recognition_to_ten_hertz(tmp_path):
    rec = FaceRecogniser(FaceStore(tmp_path), _NoFaces(), rate_hz=10.0)
    rec.known = KnownFaces(["someone"], np.zeros((1, 128)))   # nobody enrolled would skip every frame
    intr = Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)
    ran = 0
    for i in range(91):                     # 3 s of frames at 30 Hz
        frame = RGBDFrame(np.zeros((48, 64, 3), np.uint8), np.zeros((48, 64), np.float32), intr,
                          np.eye(4), i / 30.0)
        ran += rec.process(frame) is not None
    assert ran == 31                        # t = 0, 0.1, …, 3.0
    lim = RateLimiter(10.0)
    assert lim.ready(5.0) and not lim.ready(5.05) and lim.ready(5.1)
    assert lim.ready(0.0)                   # the clock went back: start again


@pytest.mark.parametrize("bad", ["", "../etc", ".hidden", "a/b", "x" * 65, "trailing.", "-dash", "a\\b"])
def test_person_names_must_be_safe_folder_names(bad):
    with pytest.raises(FaceSetError, match="invalid person name"):
        validate_name(bad)


def test_good_names_pass():
    assert validate_name(" Grace Hopper ") == "Grace Hopper"
    assert validate_name("O'Brien-2") == "O'Brien-2"


# ---------------------------------------------------------------- fetchctl faces

def _fetchctl(*argv: str) -> tuple[int, str, str]:
    import fetchd.cli.faces_cmd  # noqa: F401  (registers the subcommand)
    from fetchd.cli.fetchctl import main
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), out=out, err=err)
    return code, out.getvalue(), err.getvalue()


def test_fetchctl_faces_import_is_light():
    import subprocess
    import sys
    code = ("import sys, fetchd.cli.fetchctl, fetchd.cli.faces_cmd; "
            "heavy = [m for m in ('numpy', 'cv2', 'dlib', 'face_recognition') if m in sys.modules]; "
            "print(','.join(heavy))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == ""


def test_fetchctl_faces_needs_an_action_and_a_good_name(tmp_path):
    code, _, err = _fetchctl("faces", "--dir", str(tmp_path))
    assert code == 2 and "list or add" in err
    code, _, err = _fetchctl("faces", "--dir", str(tmp_path), "add", "../evil", "x.jpg")
    assert code == 1 and "invalid person name '../evil'" in err
    code, out, _ = _fetchctl("faces", "--dir", str(tmp_path / "none"), "list")
    assert code == 0 and "no faces enrolled" in out


@needs_fr
def test_fetchctl_faces_add_and_list(tmp_path):
    d = tmp_path / "set"
    head = _save(tmp_path / "eileen.png", _astronaut_head())
    cat = _save(tmp_path / "cat.png", _cat())
    code, out, err = _fetchctl("faces", "--dir", str(d), "add", "astronaut", str(head))
    assert code == 0, err
    assert "enrolled astronaut" in out and "(1 photo)" in out
    code, _, err = _fetchctl("faces", "--dir", str(d), "add", "Chelsea", str(cat))
    assert code == 1 and "refused" in err and "no face found" in err
    code, out, _ = _fetchctl("faces", "--dir", str(d), "list")
    assert code == 0 and "astronaut  1 photo (1 encoded)" in out
    code, out, _ = _fetchctl("--json", "faces", "--dir", str(d), "list")
    import json
    data = json.loads(out)
    assert data["people"][0]["name"] == "astronaut" and data["people"][0]["encoded"] == 1
