#!/usr/bin/python3
"""mp68_register.py - derives the 468 -> 68 point correspondence of MediaPipe's mesh.

The procedure (the project's own; no third-party index table is copied):
1. MediaPipe's canonical face geometry (468 vertices, cm, +Y up, face +Z;
   geometry_pipeline_metadata_landmarks.binarypb from the same package as the
   network, read here by a small protobuf wire-format walker) is registered
   to an annotated head: ICT-FaceKit's generic neutral mesh with its
   published 68 Multi-PIE landmark vertex ids (landmarks68.json), also cm,
   +Y up, face +Z. Start: nose tips (the frontmost vertex of each) together,
   scale 1; then 40 rounds of similarity ICP (each canonical vertex to its
   nearest head vertex, Umeyama's closed form), the worst 20 % of pairs left
   out each round (the canonical mesh's rim reaches past the head's face).
2. Each of the head's 68 landmark vertices is projected onto the registered
   canonical surface (closest point over its triangles) and written as the
   triangle's 3 vertex ids and barycentric weights: a landmark is that blend
   of MediaPipe's predicted points.
The jaw (0-16) comes out on MediaPipe's face oval: the head's jaw landmarks
lie on the jaw's edge, which is where the oval runs.

usage: mp68_register.py GEOMETRY.binarypb ICT_DIR OUT.c
"""
import json
import os
import struct
import sys

import numpy as np
from scipy.spatial import cKDTree


def varint(b, i):
    r = s = 0
    while True:
        c = b[i]
        i += 1
        r |= (c & 0x7F) << s
        s += 7
        if c < 0x80:
            return r, i


def fields(b):
    """Protobuf wire format: [(field, value)] (bytes for length-delimited)."""
    i, out = 0, []
    while i < len(b):
        k, i = varint(b, i)
        f, t = k >> 3, k & 7
        if t == 0:
            v, i = varint(b, i)
        elif t == 1:
            v, i = struct.unpack_from("<d", b, i)[0], i + 8
        elif t == 2:
            n, i = varint(b, i)
            v, i = b[i:i + n], i + n
        elif t == 5:
            v, i = struct.unpack_from("<f", b, i)[0], i + 4
        else:
            raise ValueError("wire type %d" % t)
        out.append((f, v))
    return out


def canonical(path):
    """GeometryPipelineMetadata.canonical_mesh (field 1): Mesh3d with
    vertex_buffer (3: x y z u v per vertex) and index_buffer (4)."""
    meta = fields(open(path, "rb").read())
    mesh = [v for f, v in meta if f == 1][0]
    vb, ib = [], []
    for f, v in fields(mesh):
        if f == 3:
            vb += [v] if isinstance(v, float) else list(struct.unpack("<%df" % (len(v) // 4), v))
        elif f == 4:
            if isinstance(v, int):
                ib.append(v)
            else:
                j = 0
                while j < len(v):
                    x, j = varint(v, j)
                    ib.append(x)
    verts = np.array(vb, float).reshape(-1, 5)[:, :3]
    tris = np.array(ib, int).reshape(-1, 3)
    if verts.shape[0] != 468:
        raise ValueError("%s: %d canonical vertices, expected 468" % (path, verts.shape[0]))
    return verts, tris


def load_obj(path):
    v = []
    for line in open(path):
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:4]])
    return np.array(v)


def umeyama(src, dst):
    ms, md = src.mean(0), dst.mean(0)
    a, b = src - ms, dst - md
    u, s, vt = np.linalg.svd(b.T @ a / len(src))
    d = np.eye(3)
    d[2, 2] = np.sign(np.linalg.det(u @ vt))
    r = u @ d @ vt
    scale = np.trace(np.diag(s) @ d) / (a ** 2).sum(1).mean()
    return scale, r, md - scale * r @ ms


def closest_on_triangle(p, a, b, c):
    """Barycentric (u, v, w) of the point of triangle abc closest to p (Ericson)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ab @ ap, ac @ ap
    if d1 <= 0 and d2 <= 0:
        return 1.0, 0.0, 0.0
    bp = p - b
    d3, d4 = ab @ bp, ac @ bp
    if d3 >= 0 and d4 <= d3:
        return 0.0, 1.0, 0.0
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        v = d1 / (d1 - d3)
        return 1 - v, v, 0.0
    cp = p - c
    d5, d6 = ab @ cp, ac @ cp
    if d6 >= 0 and d5 <= d6:
        return 0.0, 0.0, 1.0
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        w = d2 / (d2 - d6)
        return 1 - w, 0.0, w
    va = d3 * d6 - d5 * d4
    if va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return 0.0, 1 - w, w
    den = 1 / (va + vb + vc)
    v, w = vb * den, vc * den
    return 1 - v - w, v, w


def main(argv):
    if len(argv) != 4:
        sys.stderr.write(__doc__.split("usage: ")[1])
        return 2
    cv, ct = canonical(argv[1])
    head = load_obj(os.path.join(argv[2], "generic_neutral_mesh.obj"))
    ids = json.load(open(os.path.join(argv[2], "landmarks68.json")))["indices"]
    lm = head[ids]
    # the face region of the head (in front of the ears) for the nearest-point search
    face = head[(head[:, 2] > lm[:, 2].min() - 3.0) & (head[:, 1] > lm[:, 1].min() - 4.0) &
                (head[:, 1] < lm[:, 1].max() + 6.0)]
    tree = cKDTree(face)
    s, r, t = 1.0, np.eye(3), face[np.argmax(face[:, 2])] - cv[np.argmax(cv[:, 2])]
    for _ in range(40):
        cur = s * cv @ r.T + t
        d, j = tree.query(cur)
        keep = d <= np.quantile(d, 0.8)
        s, r, t = umeyama(cv[keep], face[j[keep]])
    reg = s * cv @ r.T + t
    d, _ = tree.query(reg)
    rows, resid = [], []
    for k, p in enumerate(lm):
        best = None
        for tri in ct:
            a, b, c = reg[tri]
            u, v, w = closest_on_triangle(p, a, b, c)
            q = u * a + v * b + w * c
            dist = np.linalg.norm(q - p)
            if best is None or dist < best[0]:
                best = (dist, tri, (u, v, w))
        rows.append(best)
        resid.append(best[0] * 10)
    with open(argv[3], "w") as f:
        f.write("/* landmarks_mp68_table.c - MediaPipe's 468 points -> the 68 Multi-PIE landmarks.\n"
                " *\n * GENERATED by host/landmarks/model/mp68_register.py (see its procedure:\n"
                " * the canonical face geometry registered to ICT-FaceKit's annotated head,\n"
                " * each landmark a barycentric blend of one canonical triangle). Do not edit;\n"
                " * re-run: host/landmarks/model/mp68_register.py \\\n"
                " *   models/geometry_pipeline_metadata_landmarks.binarypb \\\n"
                " *   ../shared/data/ict-facekit host/landmarks/landmarks_mp68_table.c\n"
                " * Registration: scale %.4f, canonical vertices to the head: median %.2f mm;\n"
                " * landmarks to the canonical surface: median %.2f mm, max %.2f mm.\n */\n"
                % (s, np.median(d) * 10, np.median(resid), max(resid)))
        f.write('#include "host/landmarks/landmarks_mp68.h"\n\n'
                "const struct landmarks_mp68 landmarks_mp68_table[LANDMARKS_COUNT] = {\n")
        for k, (dist, tri, bc) in enumerate(rows):
            f.write("\t{ { %3d, %3d, %3d }, { %.4f, %.4f, %.4f } },\t/* %2d: %.1f mm off */\n"
                    % (tri[0], tri[1], tri[2], bc[0], bc[1], bc[2], k, dist * 10))
        f.write("};\n")
    print("mp68_register: scale %.4f, ICP median %.2f mm, landmarks to surface median %.2f "
          "mm max %.2f mm -> %s" % (s, np.median(d) * 10, np.median(resid), max(resid), argv[3]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
