"""Generated meshes for the graspable objects and textured plates, written as OBJ.

pybullet_data ships only a mug among COCO-like household objects, so the others
are generated: a white lathed ``bowl``, a green lathed ``bottle`` and a yellow
curved tapered tube for ``banana``. Shape, proportion and colour are what make
YOLO name them in the tiny renderer's flat shading, so the profiles are real
objects' proportions scaled to fit a 30–74 mm parallel gripper (the bottle's
body, the banana's girth, the bowl's rim).

Every mesh has its origin at the centre of its footprint on the surface it
rests on, so placing an object at (x, y, surface height) sets it down without
dropping it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

SEGMENTS = 24

BOWL_PROFILE = [(0.0, 0.0), (0.030, 0.0), (0.045, 0.010), (0.057, 0.028), (0.062, 0.050),
                (0.057, 0.050), (0.052, 0.031), (0.041, 0.016), (0.025, 0.009), (0.0, 0.008)]
BOTTLE_PROFILE = [(0.0, 0.0), (0.029, 0.0), (0.030, 0.004), (0.030, 0.130), (0.027, 0.148),
                  (0.015, 0.172), (0.012, 0.182), (0.012, 0.200), (0.0135, 0.201), (0.0135, 0.214),
                  (0.0, 0.214)]


def lathe(profile: list[tuple[float, float]], segments: int = SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Revolve an (r, z) profile about z; faces wind outward when the solid is on the profile's left."""
    rings = []
    for r, z in profile:
        a = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
        rings.append(np.stack([r * np.cos(a), r * np.sin(a), np.full(segments, z)], axis=1))
    verts = np.concatenate(rings)
    faces = []
    for i in range(len(profile) - 1):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            c, d = a + segments, b + segments
            faces.append((a, b, c))
            faces.append((c, b, d))
    return verts, np.array(faces, dtype=np.int64)


def banana(length: float = 0.20, girth: float = 0.036, bend_deg: float = 95.0,
           rings: int = 28, segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """A curved tapered tube lying on its side, curving in the floor plane.

    The centre line is an arc of ``bend_deg`` whose length is ``length``; the
    radius follows ``sin(pi s)**0.6`` so the ends taper to stalk and tip.
    """
    span = math.radians(bend_deg)
    radius = length / span
    s = np.linspace(0.0, 1.0, rings)
    ang = (s - 0.5) * span
    centre = np.stack([radius * np.sin(ang), radius * (1 - np.cos(ang)), np.zeros_like(s)], axis=1)
    tangent = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(s)], axis=1)
    normal = np.stack([-np.sin(ang), np.cos(ang), np.zeros_like(s)], axis=1)
    r = np.maximum(girth / 2 * np.sin(np.pi * s) ** 0.6, 0.003)
    a = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    up = np.array([0.0, 0.0, 1.0])
    verts = []
    for k in range(rings):
        ring = centre[k] + r[k] * (np.cos(a)[:, None] * normal[k] + np.sin(a)[:, None] * up)
        verts.append(ring)
    verts = np.concatenate(verts)
    caps = np.stack([centre[0] - tangent[0] * 0.002, centre[-1] + tangent[-1] * 0.002])
    start_cap, end_cap = len(verts), len(verts) + 1
    verts = np.concatenate([verts, caps])
    faces = []
    for k in range(rings - 1):
        for j in range(segments):
            p, q = k * segments + j, k * segments + (j + 1) % segments
            faces.append((p, p + segments, q))
            faces.append((q, p + segments, q + segments))
    for j in range(segments):
        faces.append((start_cap, j, (j + 1) % segments))
        last = (rings - 1) * segments
        faces.append((end_cap, last + (j + 1) % segments, last + j))
    faces = np.array(faces, dtype=np.int64)
    faces = _orient_outward(verts, faces, centre, r)
    verts[:, 2] -= verts[:, 2].min()
    verts[:, :2] -= (verts[:, :2].max(0) + verts[:, :2].min(0)) / 2
    return verts, faces


def _orient_outward(verts, faces, centre, r) -> np.ndarray:
    """Flip the winding if the first tube face's normal points into the tube."""
    tri = verts[faces[0]]
    n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    mid = tri.mean(0)
    nearest = centre[np.argmin(np.linalg.norm(centre - mid, axis=1))]
    if np.dot(n, mid - nearest) < 0:
        return faces[:, ::-1].copy()
    return faces


def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (smooth shading)."""
    tri = verts[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    vn = np.zeros_like(verts)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    norm[norm == 0] = 1.0
    return vn / norm


def write_obj(path: Path, verts: np.ndarray, faces: np.ndarray, uvs: np.ndarray | None = None) -> Path:
    """Write a triangle mesh with smooth normals (and optional per-vertex UVs) as OBJ."""
    normals = vertex_normals(verts, faces)
    lines = [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in verts]
    lines += [f"vn {x:.4f} {y:.4f} {z:.4f}" for x, y, z in normals]
    if uvs is not None:
        lines += [f"vt {u:.4f} {v:.4f}" for u, v in uvs]
        lines += [f"f {a+1}/{a+1}/{a+1} {b+1}/{b+1}/{b+1} {c+1}/{c+1}/{c+1}" for a, b, c in faces]
    else:
        lines += [f"f {a+1}//{a+1} {b+1}//{b+1} {c+1}//{c+1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def plate(width: float, height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A textured rectangle in the y–z plane facing +x (for tags and faces), centred at the origin."""
    w, h = width / 2, height / 2
    verts = np.array([[0.0, w, -h], [0.0, -w, -h], [0.0, -w, h], [0.0, w, h]])
    uvs = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    faces = np.array([[0, 2, 1], [0, 3, 2]])
    return verts, faces, uvs


def write_object_meshes(out: Path) -> dict[str, Path]:
    """Write the generated object meshes into ``out``; returns class name → OBJ path."""
    out.mkdir(parents=True, exist_ok=True)
    return {
        "bowl": write_obj(out / "bowl.obj", *lathe(BOWL_PROFILE)),
        "bottle": write_obj(out / "bottle.obj", *lathe(BOTTLE_PROFILE)),
        "banana": write_obj(out / "banana.obj", *banana()),
    }
