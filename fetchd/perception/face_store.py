"""The face set on disk: one folder per person, their photos, and a cache of encodings.

Layout (``faces.dir``, default ``/var/lib/fetchd/faces``)::

    faces/
      Grace Hopper/          one folder per person; the folder name is the name
        hopper-1a2b3c4d.jpg  one or more photos, any of .jpg .jpeg .png .bmp .webp
      astronaut/
        eileen.png
      .encodings.npz         the cache (dot-named, so it is never taken for a person)

A person is added by dropping photos into a folder or with ``fetchctl faces
add NAME IMAGE``, which refuses a photo with no face or with several (the
encoding would belong to nobody, or to the wrong person) — unless told to take
the largest (``--largest``), when the stored copy is cropped to that face. Encoding a photo
takes dlib a few hundred milliseconds, so encodings are computed once and kept
in the cache keyed by the photo's relative path, size and modification time:
a changed, added or removed photo is noticed on the next :meth:`FaceStore.load`
and only that photo is re-encoded. The cache also records the encoder's
settings and is rebuilt when they change. It is written atomically (temporary
file, then rename), so a crash or a concurrent reader never sees half of it.

Nothing here imports dlib: listing the set (``fetchctl faces list``) works
without the faces extra; computing encodings takes an encoder object (see
:class:`~.faces.DlibFaceEncoder`) with ``locate`` and ``encode`` methods.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import shutil
import stat
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, Sequence

import cv2
import numpy as np

from ..errors import FetchdError

log = logging.getLogger(__name__)

__all__ = ["FaceStore", "FaceSetError", "EnrolmentError", "Enrolment", "KnownFaces", "FaceEncoder",
           "validate_name", "read_rgb", "PHOTO_SUFFIXES", "CACHE_NAME"]

PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".webp")
CACHE_NAME = ".encodings.npz"
CACHE_VERSION = 1
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9 _.'-]{0,63}")


class FaceSetError(FetchdError):
    """The face-set directory or a name in it cannot be used."""


class EnrolmentError(FaceSetError):
    """A photo offered for enrolment shows no face, or more than one."""


class FaceEncoder(Protocol):
    """What the store needs from a face engine (:class:`~.faces.DlibFaceEncoder` is the real one)."""

    settings: str

    def locate(self, rgb: np.ndarray) -> list[tuple[int, int, int, int]]:
        """Face boxes as (top, right, bottom, left) pixels."""

    def encode(self, rgb: np.ndarray, boxes: Sequence[tuple[int, int, int, int]]) -> np.ndarray:
        """One 128-d encoding per box (N×128)."""


def validate_name(name: str) -> str:
    """A person's name as a safe folder name, or :class:`FaceSetError` saying what is allowed.

    Letters, digits, spaces and ``_ . ' -``, starting with a letter or digit, at
    most 64 characters: no path separators, no ``..``, no hidden names, so a
    name can never reach outside the face-set directory.
    """
    text = str(name).strip()
    if not _NAME.fullmatch(text) or ".." in text or text.endswith((".", " ")):
        raise FaceSetError(
            f"invalid person name {name!r}: use 1–64 letters, digits, spaces or _ . ' - "
            "(starting with a letter or digit, no '..', no '/')")
    return text


def read_rgb(path: str | os.PathLike) -> np.ndarray:
    """An image file as H×W×3 uint8 RGB (EXIF orientation applied), or :class:`FaceSetError`."""
    import cv2
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise FaceSetError(f"cannot read {path} as an image (is it a .jpg/.png photo?)")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


@dataclass
class KnownFaces:
    """The encodings of the face set: ``names[i]`` is the person of ``encodings[i]``.

    ``problems`` lists photos that gave no usable encoding and why (no face,
    several faces, unreadable), for ``fetchctl faces list`` and the logs.
    """

    names: list[str]
    encodings: np.ndarray
    problems: list[tuple[str, str]] = field(default_factory=list)
    reused: int = 0
    computed: int = 0

    @property
    def people(self) -> list[str]:
        return sorted(set(self.names))


@dataclass(frozen=True)
class _Entry:
    size: int
    mtime_ns: int
    encoding: np.ndarray | None       # None: the photo has no usable face
    problem: str = ""


class FaceStore:
    """A face-set directory (created on first :meth:`add`)."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)

    @property
    def cache_path(self) -> Path:
        return self.root / CACHE_NAME

    # ---------------------------------------------------------------- listing (no dlib)

    def people(self) -> dict[str, list[Path]]:
        """Each person's photos, sorted; folders with an invalid name are skipped with a warning."""
        if not self.root.is_dir():
            return {}
        out: dict[str, list[Path]] = {}
        for d in sorted(self.root.iterdir()):
            if not d.is_dir() or d.name.startswith("."):
                continue
            try:
                validate_name(d.name)
            except FaceSetError:
                log.warning("face set %s: ignoring folder %r (not a valid person name)", self.root, d.name)
                continue
            out[d.name] = sorted(p for p in d.iterdir()   # dot-files: a half-written enrolment
                                 if p.is_file() and not p.name.startswith(".")
                                 and p.suffix.lower() in PHOTO_SUFFIXES)
        return out

    def cached_status(self) -> dict[str, tuple[int, int]]:
        """Per person (photos encoded with a face, photos) from the cache as it stands, without
        computing anything; photos changed since the cache was written count as not encoded."""
        cache = self._read_cache(settings=None)
        out = {}
        for name, photos in self.people().items():
            good = 0
            for p in photos:
                e = cache.get(self._key(p))
                st = p.stat()
                if e is not None and e.encoding is not None and (e.size, e.mtime_ns) == (st.st_size, st.st_mtime_ns):
                    good += 1
            out[name] = (good, len(photos))
        return out

    # ---------------------------------------------------------------- encodings

    def load(self, encoder: FaceEncoder) -> KnownFaces:
        """All encodings, reusing the cache for unchanged photos and refreshing it on disk."""
        cache = self._read_cache(encoder.settings)
        fresh: dict[str, _Entry] = {}
        names, encs, problems = [], [], []
        reused = computed = 0
        for name, photos in self.people().items():
            for p in photos:
                key = self._key(p)
                st = p.stat()
                e = cache.get(key)
                if e is not None and (e.size, e.mtime_ns) == (st.st_size, st.st_mtime_ns):
                    reused += 1
                else:
                    e = self._encode_photo(p, st, encoder)
                    computed += 1
                fresh[key] = e
                if e.encoding is None:
                    problems.append((key, e.problem))
                else:
                    names.append(name)
                    encs.append(e.encoding)
        if computed or set(fresh) != set(cache):
            self._write_cache(fresh, encoder.settings)
        for key, why in problems:
            log.warning("face set %s: %s gives no encoding: %s", self.root, key, why)
        arr = np.stack(encs) if encs else np.zeros((0, 128))
        return KnownFaces(names, arr, problems, reused, computed)

    def signature(self) -> tuple:
        """What the set is made of — each photo's path, size and modification time — to notice
        a change (an enrolment, a photo dropped in or removed) without encoding anything."""
        out = []
        for name, photos in self.people().items():
            for p in photos:
                try:
                    st = p.stat()
                except OSError:
                    continue
                out.append((name, p.name, st.st_size, st.st_mtime_ns))
        return tuple(out)

    def add(self, name: str, image: str | os.PathLike, encoder: FaceEncoder) -> Path:
        """Enrol one photo of ``name`` showing exactly one face; the stored photo's path."""
        return self.enrol(name, image, encoder).path

    def enrol(self, name: str, image: str | os.PathLike, encoder: FaceEncoder,
              largest: bool = False) -> "Enrolment":
        """Enrol one photo of ``name``, copied into the person's folder.

        The photo must show exactly one face, or with ``largest`` the largest of
        several is taken (a group photo, a portrait with a face on a badge) and
        the stored copy is cropped to it, so the set never holds an ambiguous
        photo. The photo is encoded here (that is how faces are counted) and the
        encoding goes straight into the cache.
        """
        name = validate_name(name)
        src = Path(image)
        if not src.is_file():
            raise FaceSetError(f"no such image file: {src}")
        if src.suffix.lower() not in PHOTO_SUFFIXES:
            raise FaceSetError(f"{src}: photos must be one of {', '.join(PHOTO_SUFFIXES)}")
        rgb = read_rgb(src)
        boxes = encoder.locate(rgb)
        if not boxes:
            raise EnrolmentError(
                f"refused {src}: no face found; use a photo where {name}'s face is clearly "
                "visible, frontal and at least about 80 pixels tall")
        boxes = sorted(boxes, key=_box_area, reverse=True)
        if len(boxes) > 1 and not largest:
            raise EnrolmentError(
                f"refused {src}: found {len(boxes)} faces ({describe_boxes(boxes)}); use a photo "
                f"showing only {name}, crop it to their face, or pass --largest to take the largest")
        chosen = boxes[0]
        digest = hashlib.sha256(src.read_bytes()).hexdigest()[:8]
        folder = self.root / name
        folder.mkdir(parents=True, exist_ok=True)
        if len(boxes) > 1:
            # store only the chosen face (with a margin), so re-encoding the photo later finds one
            rgb, chosen = _crop_to(rgb, chosen)
            dst = folder / f"{_safe_stem(src.stem)}-{digest}-face.png"
            tmp = dst.with_name(f".{dst.stem}.tmp.png")     # imwrite picks the format by extension
            if not cv2.imwrite(str(tmp), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 3]):
                raise FaceSetError(f"could not write {tmp}")
            located = encoder.locate(rgb)
            chosen = max(located, key=_box_area) if located else chosen
        else:
            dst = folder / f"{_safe_stem(src.stem)}-{digest}{src.suffix.lower()}"
            tmp = dst.with_name(f".{dst.name}.tmp")
            shutil.copyfile(src, tmp)
        enc = encoder.encode(rgb, [chosen])[0]
        os.replace(tmp, dst)
        cache = self._read_cache(encoder.settings)
        st = dst.stat()
        cache[self._key(dst)] = _Entry(st.st_size, st.st_mtime_ns, np.asarray(enc, dtype=np.float64))
        self._write_cache(cache, encoder.settings)
        return Enrolment(dst, tuple(tuple(int(v) for v in b) for b in boxes), 0)

    # ---------------------------------------------------------------- internals

    def _key(self, photo: Path) -> str:
        return photo.relative_to(self.root).as_posix()

    def _encode_photo(self, photo: Path, st: os.stat_result, encoder: FaceEncoder) -> _Entry:
        try:
            rgb = read_rgb(photo)
        except FaceSetError as exc:
            return _Entry(st.st_size, st.st_mtime_ns, None, str(exc))
        boxes = encoder.locate(rgb)
        if len(boxes) != 1:
            why = "no face found" if not boxes else f"{len(boxes)} faces (cannot tell which is the person)"
            return _Entry(st.st_size, st.st_mtime_ns, None, why)
        return _Entry(st.st_size, st.st_mtime_ns, np.asarray(encoder.encode(rgb, boxes)[0], np.float64))

    def _read_cache(self, settings: str | None) -> dict[str, _Entry]:
        """The cached entries, or {} if absent, unreadable, of another version or other settings."""
        path = self.cache_path
        if not path.is_file():
            return {}
        try:
            with np.load(path, allow_pickle=False) as z:
                if int(z["version"]) != CACHE_VERSION:
                    return {}
                if settings is not None and str(z["settings"]) != settings:
                    log.info("face cache %s: encoder settings changed; re-encoding", path)
                    return {}
                keys, sizes, mtimes = z["keys"], z["sizes"], z["mtimes"]
                has, encs, probs = z["has_face"], z["encodings"], z["problems"]
        except (OSError, KeyError, ValueError) as exc:
            log.warning("face cache %s is unreadable (%s); re-encoding", path, exc)
            return {}
        return {str(k): _Entry(int(s), int(m), encs[i].copy() if has[i] else None, str(pr))
                for i, (k, s, m, pr) in enumerate(zip(keys, sizes, mtimes, probs))}

    def _write_cache(self, entries: dict[str, _Entry], settings: str) -> None:
        keys = sorted(entries)
        encs = np.zeros((len(keys), 128))
        for i, k in enumerate(keys):
            if entries[k].encoding is not None:
                encs[i] = entries[k].encoding
        self.root.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".encodings-", suffix=".npz.tmp", dir=self.root)
        try:
            # mkstemp makes 0600; the daemon and fetchctl run as different users of one group,
            # so give the cache the directory's read/write bits (0750 from tmpfiles → 0640)
            os.chmod(fd, stat.S_IMODE(self.root.stat().st_mode) & 0o666)
            with os.fdopen(fd, "wb") as f:
                np.savez(f, version=np.int64(CACHE_VERSION), settings=np.str_(settings),
                         keys=np.array(keys, dtype=np.str_),
                         sizes=np.array([entries[k].size for k in keys], dtype=np.int64),
                         mtimes=np.array([entries[k].mtime_ns for k in keys], dtype=np.int64),
                         has_face=np.array([entries[k].encoding is not None for k in keys], dtype=bool),
                         encodings=encs,
                         problems=np.array([entries[k].problem for k in keys], dtype=np.str_))
            os.replace(tmp, self.cache_path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


@dataclass(frozen=True)
class Enrolment:
    """One enrolled photo: where it is stored, every face found (largest first, ``(top, right,
    bottom, left)`` pixels as face_recognition gives them) and which one was taken."""

    path: Path
    boxes: tuple[tuple[int, int, int, int], ...]
    chosen: int

    def to_dict(self) -> dict:
        return {"photo": str(self.path), "faces": [dict(zip(("top", "right", "bottom", "left"), b))
                                                    for b in self.boxes], "chosen": self.chosen}


def _box_area(box) -> int:
    top, right, bottom, left = box
    return max(0, bottom - top) * max(0, right - left)


def describe_boxes(boxes) -> str:
    """``"160x170 px at (150, 30), 90x90 px at (400, 60)"``: where each face is, for people."""
    return ", ".join(f"{r - l}x{b - t} px at ({l}, {t})" for t, r, b, l in boxes)


def _crop_to(rgb: np.ndarray, box, margin: float = 0.6) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """The image cropped round ``box`` with ``margin`` of its size on each side; the box in the crop."""
    top, right, bottom, left = box
    h, w = rgb.shape[:2]
    mh, mw = int((bottom - top) * margin), int((right - left) * margin)
    r0, r1, c0, c1 = max(0, top - mh), min(h, bottom + mh), max(0, left - mw), min(w, right + mw)
    return np.ascontiguousarray(rgb[r0:r1, c0:c1]), (top - r0, right - c0, bottom - r0, left - c0)


def _safe_stem(stem: str) -> str:
    """A photo's stem reduced to safe characters (it becomes part of a file name we create)."""
    s = re.sub(r"[^A-Za-z0-9_.-]+", "-", stem).strip(".-") or "photo"
    return s[:40]
