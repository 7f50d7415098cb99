"""``fetchctl faces list`` and ``fetchctl faces add NAME IMAGE``.

These work on the face-set directory itself (``--dir``, else ``faces.dir`` from
``--config``, else the built-in default ``/var/lib/fetchd/faces``), not through
the daemon's socket. The face set is plain files that the daemon re-reads
(its cache notices new photos by size and modification time), so enrolment
needs no running daemon, works while the robot is off, and keeps dlib's
few-hundred-millisecond encode off the daemon's workers; what it needs
instead is write access to the directory (run as the fetchd user, or be in
its group). A daemon that is running picks the new person up on its next
face-set reload.

Importing this module registers the subcommand and imports nothing heavy:
numpy, OpenCV and dlib load only when a faces command runs.
"""

from __future__ import annotations

import argparse

from .fetchctl import EXIT_OK, EXIT_REMOTE_ERROR, Ctl, UsageError, register_subcommand

DEFAULT_DIR = "/var/lib/fetchd/faces"


def _configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--dir", metavar="DIR",
                   help=f"face-set directory (default: faces.dir from --config, else {DEFAULT_DIR})")
    p.add_argument("--config", metavar="PATH", help="fetchd config file to take faces.* settings from")
    sub = p.add_subparsers(dest="faces_action", metavar="ACTION")
    sub.add_parser("list", help="list enrolled people, their photos and which are encoded",
                   description="List enrolled people, their photos and which are encoded.")
    add = sub.add_parser("add", help="enrol a photo showing exactly one face (or the largest, --largest)",
                         description="Enrol a photo of NAME: it must show exactly one face, or with "
                                     "--largest the largest face is taken (and stored cropped). A "
                                     "running daemon picks the enrolment up within seconds.")
    add.add_argument("name", metavar="NAME", help="the person's name (becomes their folder's name)")
    add.add_argument("image", metavar="IMAGE", help="photo file (.jpg, .jpeg, .png, .bmp, .webp)")
    add.add_argument("--largest", action="store_true",
                     help="if the photo shows several faces, take the largest instead of refusing it")


def _faces_config(args: argparse.Namespace) -> dict:
    from .. import config as config_mod
    cfg = config_mod.load(args.config)["faces"]
    if args.dir:
        cfg["dir"] = args.dir
    return cfg


def _list(args: argparse.Namespace, ctl: Ctl, cfg: dict) -> int:
    from ..perception.face_store import FaceStore
    store = FaceStore(cfg["dir"])
    status = store.cached_status()
    people = store.people()
    result = {"dir": str(store.root), "people": [
        {"name": name, "photos": [p.name for p in photos], "encoded": status[name][0]}
        for name, photos in people.items()]}

    def render(r: dict) -> str:
        if not r["people"]:
            return f"no faces enrolled in {r['dir']} (add one with: fetchctl faces add NAME IMAGE)"
        width = max(len(p["name"]) for p in r["people"])
        lines = [f"{r['dir']}:"]
        for p in r["people"]:
            n = len(p["photos"])
            lines.append(f"  {p['name'].ljust(width)}  {n} photo{'s' if n != 1 else ''}"
                         f" ({p['encoded']} encoded)")
        return "\n".join(lines)

    ctl.emit(result, render)
    return EXIT_OK


def _add(args: argparse.Namespace, ctl: Ctl, cfg: dict) -> int:
    from ..perception.face_store import FaceStore, validate_name
    name = validate_name(args.name)        # refuse a bad name before loading dlib
    from ..perception.faces import DlibFaceEncoder
    store = FaceStore(cfg["dir"])
    done = store.enrol(name, args.image, DlibFaceEncoder.from_config(cfg), largest=args.largest)
    photos = len(store.people().get(name, []))

    def render(r: dict) -> str:
        lines = [f"enrolled {r['name']}: {r['photo']} ({r['photos']} photo{'s' if r['photos'] != 1 else ''})"]
        if len(r["faces"]) > 1:
            lines.append(f"  found {len(r['faces'])} faces; took the largest:")
            for i, f in enumerate(r["faces"]):
                lines.append(f"  {'*' if i == r['chosen'] else ' '} {f['right'] - f['left']}x"
                             f"{f['bottom'] - f['top']} px at ({f['left']}, {f['top']})")
        return "\n".join(lines)

    ctl.emit({"name": name, **done.to_dict(), "photos": photos}, render)
    return EXIT_OK


def _run(args: argparse.Namespace, ctl: Ctl) -> int:
    from ..errors import FetchdError
    action = getattr(args, "faces_action", None)
    if action is None:
        raise UsageError("faces needs an action: list or add (try fetchctl faces --help)")
    try:
        cfg = _faces_config(args)
        return (_list if action == "list" else _add)(args, ctl, cfg)
    except FetchdError as exc:   # a refused photo, a bad name, a bad config, no dlib
        print(f"fetchctl: faces {action}: {exc}", file=ctl.err)
        return EXIT_REMOTE_ERROR
    except OSError as exc:       # e.g. no write access to the face-set directory
        print(f"fetchctl: faces {action}: {exc.strerror or exc}: {exc.filename or ''} "
              "(the face set belongs to the fetchd user: run as it or join its group)", file=ctl.err)
        return EXIT_REMOTE_ERROR


register_subcommand("faces", "list or enrol known faces (works on the face-set directory, "
                    "not the socket)", _run, _configure)
