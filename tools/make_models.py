#!/usr/bin/env python3
"""Writes the simulated world's landmark models, assets/models/*.glb.

Plain glTF 2.0 binaries, flat-shaded (every face has its own vertices and normal), one
primitive per material, each material a base colour only. Units are metres; glTF's axes:
+Y up, origin at the centre of the model's base. The viewer stands each model on the
ground below its landmark's anchor so that the model's top is the anchor.

    python3 tools/make_models.py          # rewrites assets/models/
"""

import json
import math
import os
import struct

OUT = os.path.join(os.path.dirname(__file__), "..", "assets", "models")


def quad(a, b, c, d):
    return [(a, b, c), (a, c, d)]


def box(cx, cz, w, d, y0, y1):
    """Faces of an axis-aligned box (counter-clockwise seen from outside)."""
    x0, x1, z0, z1 = cx - w / 2, cx + w / 2, cz - d / 2, cz + d / 2
    p = lambda x, y, z: (x, y, z)
    return (
        quad(p(x0, y0, z1), p(x1, y0, z1), p(x1, y1, z1), p(x0, y1, z1))  # +z
        + quad(p(x1, y0, z0), p(x0, y0, z0), p(x0, y1, z0), p(x1, y1, z0))  # -z
        + quad(p(x1, y0, z1), p(x1, y0, z0), p(x1, y1, z0), p(x1, y1, z1))  # +x
        + quad(p(x0, y0, z0), p(x0, y0, z1), p(x0, y1, z1), p(x0, y1, z0))  # -x
        + quad(p(x0, y1, z1), p(x1, y1, z1), p(x1, y1, z0), p(x0, y1, z0))  # top
    )


def frustum(cx, cz, r0, r1, y0, y1, sides, top=True):
    """A prism or pyramid frustum about the vertical through (cx, cz)."""
    faces = []
    ring = lambda r, y: [
        (cx + r * math.cos(2 * math.pi * k / sides + math.pi / sides), y,
         cz + r * math.sin(2 * math.pi * k / sides + math.pi / sides))
        for k in range(sides)
    ]
    lo, hi = ring(r0, y0), ring(r1, y1)
    for k in range(sides):
        j = (k + 1) % sides
        if r1 > 1e-9:
            faces += quad(lo[j], lo[k], hi[k], hi[j])
        else:
            faces.append((lo[j], lo[k], hi[k]))
    if top and r1 > 1e-9:
        faces += [(hi[0], hi[k + 1], hi[k]) for k in range(1, sides - 1)]
    return faces


def gable(cx, cz, w, d, y0, y1):
    """A pitched roof along z over a w × d footprint, eaves at y0, ridge at y1."""
    x0, x1, z0, z1 = cx - w / 2, cx + w / 2, cz - d / 2, cz + d / 2
    return (
        quad((x1, y0, z1), (x1, y0, z0), (cx, y1, z0), (cx, y1, z1))
        + quad((x0, y0, z0), (x0, y0, z1), (cx, y1, z1), (cx, y1, z0))
        + [((x0, y0, z1), (x1, y0, z1), (cx, y1, z1)), ((x1, y0, z0), (x0, y0, z0), (cx, y1, z0))]
    )


def horizontal_cone(x0, x1, y, r0, r1, sides):
    """A frustum lying along +x (the windsock)."""
    faces = []
    ring = lambda r, x: [(x, y + r * math.cos(2 * math.pi * k / sides), r * math.sin(2 * math.pi * k / sides))
                         for k in range(sides)]
    a, b = ring(r0, x0), ring(r1, x1)
    for k in range(sides):
        j = (k + 1) % sides
        faces += quad(a[k], a[j], b[j], b[k])
    return faces


def normal(t):
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = t
    u = (bx - ax, by - ay, bz - az)
    v = (cx - ax, cy - ay, cz - az)
    n = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
    m = math.sqrt(sum(c * c for c in n)) or 1.0
    return tuple(c / m for c in n)


def write_glb(name, parts):
    """parts: [(material name, rgba, faces)]."""
    binary = bytearray()
    accessors, views, primitives, materials = [], [], [], []
    for mat_name, rgba, faces in parts:
        pos, nrm, idx = [], [], []
        for t in faces:
            n = normal(t)
            for p in t:
                idx.append(len(pos))
                pos.append(p)
                nrm.append(n)
        for data, kind, comp, count, extra in (
            (b"".join(struct.pack("<3f", *p) for p in pos), "VEC3", 5126, len(pos),
             {"min": [min(p[i] for p in pos) for i in range(3)],
              "max": [max(p[i] for p in pos) for i in range(3)]}),
            (b"".join(struct.pack("<3f", *n) for n in nrm), "VEC3", 5126, len(nrm), {}),
            (b"".join(struct.pack("<H", i) for i in idx), "SCALAR", 5123, len(idx), {}),
        ):
            while len(binary) % 4:
                binary.append(0)
            views.append({"buffer": 0, "byteOffset": len(binary), "byteLength": len(data),
                          "target": 34963 if kind == "SCALAR" else 34962})
            binary += data
            accessors.append(dict({"bufferView": len(views) - 1, "componentType": comp,
                                   "count": count, "type": kind}, **extra))
        base = len(accessors) - 3
        materials.append({"name": mat_name, "pbrMetallicRoughness": {
            "baseColorFactor": list(rgba), "metallicFactor": 0.0, "roughnessFactor": 0.9}})
        primitives.append({"attributes": {"POSITION": base, "NORMAL": base + 1},
                           "indices": base + 2, "material": len(materials) - 1})
    while len(binary) % 4:
        binary.append(0)
    doc = {
        "asset": {"version": "2.0", "generator": "sightline tools/make_models.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": name}],
        "meshes": [{"name": name, "primitives": primitives}],
        "materials": materials,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(binary)}],
    }
    js = json.dumps(doc, separators=(",", ":")).encode()
    while len(js) % 4:
        js += b" "
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(binary), 0x004E4942) + binary
    with open(os.path.join(OUT, name + ".glb"), "wb") as f:
        f.write(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)


WALL = (0.86, 0.82, 0.74, 1.0)
ROOF = (0.55, 0.30, 0.22, 1.0)
GREY = (0.62, 0.64, 0.66, 1.0)
RED = (0.85, 0.18, 0.15, 1.0)
WHITE = (0.95, 0.95, 0.95, 1.0)
ORANGE = (1.0, 0.5, 0.1, 1.0)
DARK = (0.30, 0.32, 0.34, 1.0)


def main():
    os.makedirs(OUT, exist_ok=True)
    # A low office block, 30 x 18 m and 12 m tall, with a darker roof plant.
    write_glb("building", [
        ("walls", WALL, box(0, 0, 30, 18, 0, 12)),
        ("plant", DARK, box(4, 0, 8, 6, 12, 14)),
    ])
    # A mast or control tower: a tapered square shaft 45 m tall with a red cab on top.
    write_glb("tower", [
        ("shaft", GREY, frustum(0, 0, 4.0, 1.6, 0, 40, 4)),
        ("cab", RED, frustum(0, 0, 3.0, 3.0, 40, 45, 8)),
    ])
    # A chapel: a 10 x 24 m nave under a pitched roof, and a bell tower with a spire.
    write_glb("chapel", [
        ("walls", WALL, box(0, 0, 10, 24, 0, 8) + box(0, 14, 5, 5, 0, 18)),
        ("roof", ROOF, gable(0, 0, 11, 24, 8, 13) + frustum(0, 14, 3.6, 0, 18, 28, 4)),
    ])
    # A windsock: a 6 m pole and an orange and white sock.
    write_glb("windsock", [
        ("pole", GREY, frustum(0, 0, 0.12, 0.08, 0, 6, 6)),
        ("sock", ORANGE, horizontal_cone(0.1, 1.2, 5.6, 0.45, 0.4, 8) + horizontal_cone(2.3, 3.4, 5.6, 0.34, 0.3, 8)),
        ("band", WHITE, horizontal_cone(1.2, 2.3, 5.6, 0.4, 0.34, 8)),
    ])
    # Anything else: a 15 m obelisk.
    write_glb("generic", [
        ("stone", WHITE, frustum(0, 0, 2.0, 1.4, 0, 12, 4, top=False) + frustum(0, 0, 1.4, 0, 12, 15, 4)),
    ])


if __name__ == "__main__":
    main()
