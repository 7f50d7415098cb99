"""Faces as a new user meets them: a photo with two faces, enrolment into a running daemon,
and the simulated world's people enrolled by default."""

from __future__ import annotations

import io
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from fetchd.drivers.types import Intrinsics, RGBDFrame
from fetchd.perception.face_store import EnrolmentError, FaceStore
from tests.perception.test_faces import _astronaut_head, _save, _scene, needs_fr


def _full_astronaut() -> np.ndarray:
    skdata = pytest.importorskip("skimage.data")
    return skdata.astronaut()          # Eileen Collins and the flag patch's faces: two faces


@pytest.fixture(scope="module")
def encoder():
    from fetchd.perception.faces import DlibFaceEncoder
    return DlibFaceEncoder(model="hog", upsample=1, jitters=1)


def _frame(rgb, stamp) -> RGBDFrame:
    h, w = rgb.shape[:2]
    return RGBDFrame(rgb, np.full((h, w), 2.0, np.float32), Intrinsics.from_fov(w, h, 60.0), np.eye(4),
                     stamp)


@needs_fr
def test_a_photo_with_two_faces_is_refused_with_where_they_are_then_largest_takes_one(tmp_path, encoder):
    photo = _save(tmp_path / "astronaut.png", _full_astronaut())
    store = FaceStore(tmp_path / "set")
    with pytest.raises(EnrolmentError, match=r"found 2 faces \(\d+x\d+ px at .*--largest"):
        store.enrol("astronaut", photo, encoder)
    done = store.enrol("astronaut", photo, encoder, largest=True)
    assert len(done.boxes) == 2 and done.chosen == 0
    (t, r, b, l), (t2, r2, b2, l2) = done.boxes
    assert (r - l) * (b - t) > (r2 - l2) * (b2 - t2)
    # the stored copy is cropped to the chosen face: re-encoding it later finds exactly one
    from fetchd.perception.face_store import read_rgb
    assert len(encoder.locate(read_rgb(done.path))) == 1
    known = store.load(encoder)
    assert known.names == ["astronaut"] and not known.problems


@needs_fr
def test_fetchctl_faces_add_largest_shows_each_face(tmp_path):
    from fetchd.cli.fetchctl import main
    import fetchd.cli.faces_cmd  # noqa: F401
    photo = _save(tmp_path / "astronaut.png", _full_astronaut())
    out, err = io.StringIO(), io.StringIO()
    assert main(["faces", "--dir", str(tmp_path / "set"), "add", "astronaut", str(photo)], out=out, err=err) == 1
    assert "found 2 faces" in err.getvalue() and "--largest" in err.getvalue()
    out, err = io.StringIO(), io.StringIO()
    assert main(["faces", "--dir", str(tmp_path / "set"), "add", "--largest", "astronaut", str(photo)],
                out=out, err=err) == 0, err.getvalue()
    text = out.getvalue()
    assert "found 2 faces; took the largest" in text and text.count(" px at (") == 2 and "  * " in text


@needs_fr
def test_an_enrolment_reaches_a_running_recogniser_without_a_restart(tmp_path, encoder):
    from fetchd.perception.faces import WATCH_S, FaceRecogniser
    store = FaceStore(tmp_path / "set")
    rec = FaceRecogniser(store, encoder)
    scene = _scene((_astronaut_head(), 1.0, 200, 100))
    assert rec.process(_frame(scene, 10.0)) is None          # nobody enrolled: nothing spent
    store.add("astronaut", _save(tmp_path / "eileen.png", _astronaut_head()), encoder)
    assert rec.process(_frame(scene, 10.0 + WATCH_S / 4)) is None   # not looked yet
    found = rec.process(_frame(scene, 10.0 + WATCH_S + 0.01))
    assert rec.reloads == 1 and [f.name for f in found] == ["astronaut"]


@needs_fr
def test_the_simulated_worlds_people_are_enrolled_by_default(tmp_path, caplog):
    from fetchd import config as config_mod
    from fetchd.daemon.perception_setup import _faces
    from fetchd.sim_driver.textures import face_photo
    pytest.importorskip("matplotlib")
    cfg = config_mod.load(overrides={"faces": {"dir": str(tmp_path / "mine")},
                                     "daemon": {"state_dir": str(tmp_path / "state")}})
    provider = SimpleNamespace(known_faces=lambda: {n: face_photo(n) for n in ("astronaut", "grace_hopper")})
    drivers = SimpleNamespace(providers={"sim": provider})
    with caplog.at_level("WARNING"):
        rec = _faces(cfg, drivers)
    assert sorted(rec.known.people) == ["astronaut", "grace_hopper"]
    assert "enrolled in the sim face set" in caplog.text and "astronaut, grace_hopper" in caplog.text
    assert sorted(FaceStore(Path(cfg["daemon"]["state_dir"]) / "sim-faces").people()) == ["astronaut",
                                                                                          "grace_hopper"]
    off = config_mod.load(overrides={"faces": {"dir": str(tmp_path / "mine"), "sim_enrol": False},
                                     "daemon": {"state_dir": str(tmp_path / "state2")}})
    assert _faces(off, drivers).known.names == []


def test_with_nobody_enrolled_the_recogniser_starts_only_when_someone_is(tmp_path):
    """No dlib at start-up for an empty face set: the stand-in looks at the listing every WATCH_S
    of frame time and builds the real recogniser once a photo is there."""
    from fetchd.perception.face_store import KnownFaces
    from fetchd.perception.face_watch import WATCH_S, LazyFaceRecogniser
    built = []

    class Real:
        known = KnownFaces(["astronaut"], np.zeros((1, 128)))

        def process(self, frame, people=()):
            return ["seen"]

    lazy = LazyFaceRecogniser(lambda: built.append(1) or Real(), [FaceStore(tmp_path / "set")])
    frame = _frame(np.zeros((48, 64, 3), np.uint8), 10.0)
    assert lazy.process(frame) is None and not lazy.started and lazy.known.names == []
    (tmp_path / "set" / "astronaut").mkdir(parents=True)
    _save(tmp_path / "set" / "astronaut" / "a.png", np.zeros((20, 20, 3), np.uint8))
    assert lazy.process(_frame(frame.color, 10.0 + WATCH_S / 2)) is None      # not looked again yet
    assert lazy.process(_frame(frame.color, 10.0 + WATCH_S)) == ["seen"]
    assert built == [1] and lazy.known.names == ["astronaut"]
