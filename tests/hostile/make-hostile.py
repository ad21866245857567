#!/usr/bin/env python3
"""make-hostile.py - generates a directory of hostile input files from real seeds.

usage: make-hostile.py SEEDS OUT

SEEDS holds files written by the product itself (tests/integration/hostile_files.sh
makes them with scanfit fit/export on a texture + scan metadata):
  head.txt (thesis text export of the fitted head), scan.ppm + scan.json (a texture and
  its scan metadata), s.session.json (a fitted session), corr.json (correspondences).
Small model seeds (PLY ascii/binary, OBJ, thesis, glb) are cut from head.txt (its first
triangles), small image seeds (PNG, TIFF, PPM) from scan.ppm, so that each hostile file
stays cheap to run.

OUT receives the files and OUT/manifest.tsv, one case a line:
  ACTION<TAB>FILE<TAB>CODES<TAB>WHY<TAB>NAMED<TAB>TIER
ACTION says how the test feeds FILE to scanfit (info, info-unchecked, fit-model, fit-texture, fit-meta,
fit-corr, fit-annot, render, export); CODES the exit codes allowed ("3", or "0|3" for a
mutation that may leave a valid file, e.g. a bit flip inside a float); WHY the mutation.
Every mutation is deterministic (fixed offsets and a seeded PRNG) so that a failure can
be reproduced. NAMED is the file the error message must name (FILE itself, or the file a
hostile session points to); TIER "core" (run by make test) or "extra" (HOSTILE_ALL=1). Python 3 standard library only.
"""
import json
import os
import random
import struct
import sys
import zlib

SEEDS, OUT = sys.argv[1], sys.argv[2]
os.makedirs(OUT, exist_ok=True)
rng = random.Random(14)
cases = []
# Variants that repeat a failure path another case already covers: written to the
# manifest as tier "extra", run only with HOSTILE_ALL=1 (make test runs the "core" tier
# so that the shell test stays well under a minute per build).
EXTRA = {
    "ply_trunc_header.ply", "ply_flip2.ply", "ply_flip_header.ply", "ply_count_less_v.ply",
    "ply_count_4e9.ply", "ply_count_neg.ply", "ply_negindex.ply", "ply_inf.ply",
    "ply_wrong_magic.ply", "ply_wrong_type.ply", "glb_magic.glb", "glb_bin_short.glb",
    "glb_wrong_type.glb", "glb_deep.glb", "glb_zero.glb", "obj_trunc.obj",
    "obj_huge_index.obj", "obj_zero.obj", "obj_wrong_type.obj", "thesis_count_lie.txt",
    "thesis_badindex.txt", "thesis_nan.txt", "png_magic.png", "png_zero.png", "tif_flip.tif",
    "ppm_huge.ppm", "ppm_is_text.ppm", "meta_inf.json", "meta_neg.json", "meta_zero.json",
    "meta_type.json", "corr_landmark_oob.json", "corr_huge.json", "corr_zero.json",
    "annot_nan.json", "annot_deep.json", "sess_trunc_small.session.json",
    "sess_type.session.json", "sess_zero.session.json", "ply_flip1.ply",
    "ply_count_more_v.ply", "glb_flip.glb", "png_flip.png", "corr_type.json",
    "sess_count.session.json",
}


def put(name, data, action, codes, why, named=None):
    """One case; named: the file the error must name (default: this one)."""
    path = os.path.join(OUT, name)
    with open(path, "wb") as f:
        f.write(data if isinstance(data, (bytes, bytearray)) else data.encode())
    cases.append((action, name, codes, why, named or name, "extra" if name in EXTRA else "core"))


def flips(data, n, lo=0):
    """n bit flips at PRNG positions at or after lo."""
    b = bytearray(data)
    for _ in range(n):
        i = rng.randrange(lo, len(b))
        b[i] ^= 1 << rng.randrange(8)
    return bytes(b)


def nest(depth):
    return "[" * depth + "]" * depth


# ---- model seeds cut from the product's own thesis export ----------------------------
with open(os.path.join(SEEDS, "head.txt")) as f:
    words = f.read().split()
nv, nt = int(words[0]), int(words[1])
verts = [tuple(float(x) for x in words[2 + 3 * i:5 + 3 * i]) for i in range(nv)]
tris_all = []
p = 2 + 3 * nv
for _ in range(nt):
    k = int(words[p])
    tris_all.append(tuple(int(x) for x in words[p + 1:p + 1 + k]))
    p += 1 + k
used, remap, tris = [], {}, []
for t in tris_all[:200]:
    for v in t:
        if v not in remap:
            remap[v] = len(used)
            used.append(verts[v])
    tris.append(tuple(remap[v] for v in t))
V, T = used, tris


def ply_ascii(vs, ts, nv=None, nf=None, extra=""):
    h = ("ply\nformat ascii 1.0\ncomment cut from a scanfit export\n"
         f"element vertex {len(vs) if nv is None else nv}\n"
         "property float x\nproperty float y\nproperty float z\n"
         f"element face {len(ts) if nf is None else nf}\n"
         "property list uchar int vertex_indices\n" + extra + "end_header\n")
    body = "".join("%.6g %.6g %.6g\n" % v for v in vs)
    body += "".join("%d %s\n" % (len(t), " ".join(map(str, t))) for t in ts)
    return h + body


def ply_binary(vs, ts, nv=None, nf=None):
    h = ("ply\nformat binary_little_endian 1.0\n"
         f"element vertex {len(vs) if nv is None else nv}\n"
         "property float x\nproperty float y\nproperty float z\n"
         f"element face {len(ts) if nf is None else nf}\n"
         "property list uchar int vertex_indices\nend_header\n").encode()
    body = b"".join(struct.pack("<3f", *v) for v in vs)
    body += b"".join(struct.pack("<B%di" % len(t), len(t), *t) for t in ts)
    return h, h + body


def obj(vs, ts):
    return ("# cut from a scanfit export\n" + "".join("v %.6g %.6g %.6g\n" % v for v in vs) +
            "".join("f %s\n" % " ".join(str(i + 1) for i in t) for t in ts))


def thesis(vs, ts, nv=None, nt=None):
    return (f"{len(vs) if nv is None else nv}\n{len(ts) if nt is None else nt}\n" +
            "".join("%.6f %.6f %.6f\n" % v for v in vs) +
            "".join("3 %d %d %d\n" % t for t in ts))


def glb(vs, ts, gltf_patch=None, bin_cut=None):
    pos = b"".join(struct.pack("<3f", *v) for v in vs)
    idx = b"".join(struct.pack("<3I", *t) for t in ts)
    binc = pos + idx
    mn = [min(v[k] for v in vs) for k in range(3)]
    mx = [max(v[k] for v in vs) for k in range(3)]
    g = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
         "nodes": [{"mesh": 0}],
         "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
         "buffers": [{"byteLength": len(binc)}],
         "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(pos)},
                         {"buffer": 0, "byteOffset": len(pos), "byteLength": len(idx)}],
         "accessors": [{"bufferView": 0, "componentType": 5126, "count": len(vs),
                        "type": "VEC3", "min": mn, "max": mx},
                       {"bufferView": 1, "componentType": 5125, "count": 3 * len(ts),
                        "type": "SCALAR"}]}
    if gltf_patch:
        gltf_patch(g)
    js = json.dumps(g).encode()
    js += b" " * (-len(js) % 4)
    binc += b"\0" * (-len(binc) % 4)
    if bin_cut is not None:
        binc = binc[:bin_cut]
    body = (struct.pack("<II", len(js), 0x4E4F534A) + js +
            struct.pack("<II", len(binc), 0x004E4942) + binc)
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


# valid seeds: these must load (exit 0), which proves the harness can pass
ascii_seed = ply_ascii(V, T)
bhead, bin_seed = ply_binary(V, T)
glb_seed = glb(V, T)
put("seed_ascii.ply", ascii_seed, "info", "0", "seed: ASCII PLY")
put("seed_binary.ply", bin_seed, "info", "0", "seed: binary PLY")
put("seed.obj", obj(V, T), "info", "0", "seed: OBJ")
put("seed.txt", thesis(V, T), "info", "0", "seed: thesis text")
put("seed.glb", glb_seed, "info", "0", "seed: glb")

# PLY
put("ply_trunc_half.ply", bin_seed[:len(bin_seed) // 2], "info", "3", "binary PLY cut to half")
put("ply_trunc_header.ply", bin_seed[:len(bhead) - 5], "info", "3", "cut inside the header")
put("ply_trunc_ascii.ply", ascii_seed[:len(ascii_seed) * 2 // 3], "fit-model", "3",
    "ASCII PLY cut at 2/3")
for i in range(3):
    put(f"ply_flip{i}.ply", flips(bin_seed, 4, len(bhead)), "info", "0|3",
        "4 bit flips in the binary data")
put("ply_flip_header.ply", flips(bin_seed[:len(bhead)], 3) + bin_seed[len(bhead):], "info",
    "0|3", "3 bit flips in the header")
put("ply_count_more_v.ply", ply_binary(V, T, nv=len(V) + 50)[1], "info", "3",
    "vertex count 50 more than the data")
put("ply_count_less_v.ply", ply_binary(V, T, nv=len(V) - 50)[1], "info", "3",
    "vertex count 50 less than the data")
put("ply_count_more_f.ply", ply_ascii(V, T, nf=len(T) * 10), "info", "3",
    "face count 10x the data")
put("ply_count_1e9.ply", ply_ascii(V, T, nv=10**9), "fit-model", "3", "1e9 vertices declared")
put("ply_count_4e9.ply", ply_binary(V, T, nv=4 * 10**9)[1], "info", "3",
    "4e9 vertices declared")
put("ply_count_neg.ply", ply_ascii(V, T, nf=-1), "info", "3", "negative face count")
put("ply_face0.ply", ply_ascii(V, [T[0], ()] + T[1:]), "info", "3", "a face with 0 corners")
b = bytearray(bin_seed)
b[len(bhead) + 12 * len(V)] = 255    # the first face's corner count
put("ply_face255.ply", bytes(b), "info", "3", "a face claiming 255 corners")
# the same two with the PLY check switched off (SCANFIT_PLY_CHECK=0): assimp itself
# aborts / crashes on them, and the sandbox must turn that into the message
put("raw_face0.ply", ply_ascii(V, [T[0], ()] + T[1:]), "info-unchecked", "3",
    "0-corner face straight to assimp (it aborts)")
put("raw_face255.ply", bytes(b), "info-unchecked", "3",
    "255-corner face straight to assimp (it crashes)")
put("ply_badindex.ply", ply_ascii(V, T[:7] + [(0, 1, len(V) + 7)] + T[8:]), "fit-model", "3",
    "face 7 references a missing vertex")
put("ply_negindex.ply", ply_ascii(V, T[:3] + [(0, -5, 2)] + T[4:]), "info", "3",
    "a negative vertex index")
put("ply_nan.ply", ply_ascii(V[:4] + [(float("nan"), 0, 0)] + V[5:], T), "info", "3",
    "a NaN coordinate")
put("ply_inf.ply", ply_ascii(V[:4] + [(float("inf"), 0, 0)] + V[5:], T), "info", "3",
    "an infinite coordinate")
put("ply_no_end_header.ply", ascii_seed.replace("end_header\n", ""), "info", "3",
    "no end_header")
put("ply_wrong_magic.ply", "plx" + ascii_seed[3:], "info", "3", "wrong magic")
put("ply_wrong_type.ply", ascii_seed.replace("property float y", "property quaternion y"),
    "info", "3", "an unknown property type")
put("ply_text_in_number.ply", ascii_seed.replace("\n3 ", "\n3 x", 1), "info", "3",
    "a word where a face index belongs")
put("ply_zero.ply", b"", "info", "3", "zero-size file")
put("ply_is_png.ply", b"\x89PNG\r\n\x1a\n" + bytes(100), "info", "3", "a PNG named .ply")

# glb
put("glb_trunc.glb", glb_seed[:len(glb_seed) // 2], "info", "3", "glb cut to half")
put("glb_flip.glb", flips(glb_seed, 6, 20), "info", "0|3", "6 bit flips")
put("glb_magic.glb", b"glTX" + glb_seed[4:], "info", "3", "wrong magic")
put("glb_count_lie.glb", glb(V, T, lambda g: g["accessors"][0].update(count=10**9)),
    "info", "3", "accessor count 1e9")
put("glb_index_oob.glb", glb(V, T[:5] + [(0, 1, 9999)] + T[6:]), "fit-model", "3",
    "an index past the vertices")
put("glb_bin_short.glb", glb(V, T, bin_cut=64), "info", "3", "BIN chunk shorter than the views")
put("glb_wrong_type.glb", glb(V, T, lambda g: g["accessors"][0].update(type=7)), "info", "0|3",
    "accessor type is a number (assimp may read it as VEC3; the mesh is validated)")
put("glb_nan.glb", glb(V[:2] + [(float("nan"), 0, 0)] + V[3:], T), "info", "3",
    "a NaN position")
put("glb_deep.glb", glb(V, T, lambda g: g.update(extras=json.loads(nest(500)))), "info", "0|3",
    "500-deep nested extras")
put("glb_zero.glb", b"", "info", "3", "zero-size file")

# OBJ (our own reader)
o = obj(V, T)
put("obj_trunc.obj", o[:len(o) // 2 - 3], "info", "0|3", "OBJ cut mid-file")
put("obj_badindex.obj", o + "f 1 2 %d\n" % (len(V) + 40), "fit-model", "3",
    "a face past the vertices")
put("obj_nan.obj", o.replace("v ", "v nan ", 1), "info", "3", "a NaN coordinate")
put("obj_wrong_type.obj", o.replace("f ", "f a b c ", 1), "info", "3", "words for indices")
put("obj_huge_index.obj", o + "f 1 2 99999999999999999999\n", "info", "3", "a 20-digit index")
put("obj_zero.obj", b"", "info", "3", "zero-size file")
put("obj_binary.obj", flips(bytes(2000), 300), "info", "3", "binary noise named .obj")

# thesis text format
th = thesis(V, T)
put("thesis_trunc.txt", th[:len(th) // 2], "info", "3", "thesis text cut to half")
put("thesis_count_lie.txt", thesis(V, T, nv=len(V) + 10), "info", "3", "vertex count lies")
put("thesis_count_huge.txt", thesis(V, T, nt=4 * 10**9), "fit-model", "3",
    "4e9 triangles declared")
put("thesis_nan.txt", thesis(V[:1] + [(0, float("inf"), 0)] + V[2:], T), "info", "3",
    "an infinite coordinate")
put("thesis_badindex.txt", thesis(V, T[:2] + [(0, 1, len(V))] + T[3:]), "info", "3",
    "index equal to the vertex count")

# ---- images cut from the product's texture ----------------------------------------------
with open(os.path.join(SEEDS, "scan.ppm"), "rb") as f:
    ppm = f.read()
hdr_end = 0
for _ in range(3):      # "P6", "W H", "255": three lines in our writer's header
    hdr_end = ppm.index(b"\n", hdr_end) + 1
W0, H0 = map(int, ppm.split(b"\n")[1].split())
pix = ppm[hdr_end:]
w, h = 96, 64
rows = [pix[(y * W0) * 3:(y * W0 + w) * 3] for y in range(h)]


def png(w, h, rows, ihdr_w=None, ihdr_h=None):
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
    raw = b"".join(b"\0" + r for r in rows)
    return (b"\x89PNG\r\n\x1a\n" +
            chunk(b"IHDR", struct.pack(">IIBBBBB", ihdr_w or w, ihdr_h or h, 8, 2, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def tiff(w, h, rows, dim=None, rows_per_strip=8):
    """Baseline uncompressed RGB TIFF, little-endian, one strip per 8 rows."""
    data = b"".join(rows)
    nstrips = (h + rows_per_strip - 1) // rows_per_strip
    strip_bytes = [min(rows_per_strip, h - i * rows_per_strip) * w * 3 for i in range(nstrips)]
    dw, dh = dim or (w, h)
    ntags = 11
    ifd_off = 8
    after = ifd_off + 2 + ntags * 12 + 4
    bps_off = after
    offs_off = bps_off + 6
    cnts_off = offs_off + 4 * nstrips
    data_off = cnts_off + 4 * nstrips
    offsets = [data_off + sum(strip_bytes[:i]) for i in range(nstrips)]

    def tag(t, typ, n, v):
        return struct.pack("<HHII", t, typ, n, v)
    tags = [tag(256, 4, 1, dw), tag(257, 4, 1, dh), tag(258, 3, 3, bps_off), tag(259, 3, 1, 1),
            tag(262, 3, 1, 2), tag(273, 4, nstrips, offs_off), tag(277, 3, 1, 3),
            tag(278, 4, 1, rows_per_strip), tag(279, 4, nstrips, cnts_off),
            tag(284, 3, 1, 1), tag(339, 3, 1, 1)]
    out = b"II*\0" + struct.pack("<I", ifd_off) + struct.pack("<H", ntags) + b"".join(tags)
    out += struct.pack("<I", 0) + struct.pack("<3H", 8, 8, 8)
    out += b"".join(struct.pack("<I", x) for x in offsets)
    out += b"".join(struct.pack("<I", x) for x in strip_bytes)
    return out + data


png_seed = png(w, h, rows)
# the correspondences scaled to the small images, for fit --texture cases
with open(os.path.join(SEEDS, "corr.json")) as f:
    c0 = json.load(f)
c0 = c0["correspondences"] if isinstance(c0, dict) else c0
with open(os.path.join(OUT, "corr_small.json"), "w") as f:
    json.dump([dict(p, x=p["x"] * w / W0, y=p["y"] * h / H0) for p in c0], f)
tif_seed = tiff(w, h, rows)
ppm_seed = b"P6\n%d %d\n255\n" % (w, h) + b"".join(rows)
put("seed.png", png_seed, "info", "0", "seed: PNG")
put("seed.tif", tif_seed, "info", "0", "seed: TIFF")
put("seed.ppm", ppm_seed, "info", "0", "seed: PPM")
put("seed_fit.png", png_seed, "fit-texture", "0", "seed: a PNG photo fitted by its corners")
put("png_trunc.png", png_seed[:len(png_seed) // 2], "fit-texture", "3", "PNG cut to half")
put("png_flip.png", flips(png_seed, 5, 40), "info", "0|3", "5 bit flips")
put("png_bomb.png", png(w, h, rows, 30000, 30000), "fit-texture", "3",
    "30000x30000 declared (decompression bomb)")
put("png_magic.png", b"\x89PNX" + png_seed[4:], "info", "3", "wrong magic")
put("png_zero.png", b"", "info", "3", "zero-size file")
put("tif_half.tif", tif_seed[:len(tif_seed) // 2], "fit-texture", "3", "TIFF cut to half")
put("tif_half_info.tif", tif_seed[:len(tif_seed) // 2], "info", "3", "TIFF cut to half")
put("tif_huge.tif", tiff(w, h, rows, dim=(60000, 60000)), "info", "3",
    "60000x60000 declared")
put("tif_flip.tif", flips(tif_seed, 3, 0), "info", "0|3", "3 bit flips")
put("tif_zero.tif", b"", "info", "3", "zero-size file")
put("ppm_half.ppm", ppm_seed[:len(ppm_seed) // 2], "fit-texture", "3", "PPM cut to half")
put("ppm_huge.ppm", b"P6\n30000 30000\n255\n" + b"".join(rows), "info", "3",
    "30000x30000 declared")
put("ppm_maxval.ppm", b"P6\n%d %d\n0\n" % (w, h) + b"".join(rows), "info", "3", "maxval 0")
put("ppm_is_text.ppm", b"this is not an image\n", "info", "3", "text named .ppm")

# ---- scan metadata ---------------------------------------------------------------------
with open(os.path.join(SEEDS, "scan.json")) as f:
    meta_txt = f.read()
meta = json.loads(meta_txt)


def meta_with(**kw):
    m = dict(meta)
    m.update(kw)
    return json.dumps(m, allow_nan=True)


put("meta_trunc.json", meta_txt[:len(meta_txt) // 2], "fit-meta", "3", "scan metadata cut")
put("meta_nan.json", meta_with(deg_per_column=float("nan")), "fit-meta", "3",
    "deg_per_column NaN")
put("meta_inf.json", meta_with(mm_per_row=float("inf")), "info", "3", "mm_per_row Infinity")
put("meta_type.json", meta_with(columns="1024"), "info", "3", "columns as a string")
put("meta_huge.json", meta_with(columns=4 * 10**9, columns_per_rev=4 * 10**9), "fit-meta", "3",
    "4e9 columns")
put("meta_neg.json", meta_with(rows=-240), "info", "3", "negative rows")
put("meta_deep.json", '{"deg_per_column": %s}' % nest(100000), "info", "3",
    "100000-deep nesting")
put("meta_zero.json", b"", "fit-meta", "3", "zero-size file")

# ---- correspondences -------------------------------------------------------------------
with open(os.path.join(SEEDS, "corr.json")) as f:
    corr = json.load(f)
cl = corr["correspondences"] if isinstance(corr, dict) else corr
ctext = json.dumps(corr)
put("corr_seed.json", ctext, "fit-corr", "0", "seed: correspondences")
put("corr_trunc.json", ctext[:len(ctext) // 2], "fit-corr", "3", "cut to half")
put("corr_nan.json", json.dumps([dict(cl[0], x=float("nan"))] + cl[1:]), "fit-corr", "3",
    "x NaN")
put("corr_vertex_oob.json",
    json.dumps([{"vertex": 99999999, "x": 1, "y": 2}] + cl[1:]), "fit-corr", "3",
    "a vertex past the model")
put("corr_landmark_oob.json", json.dumps([{"landmark": 68, "x": 1, "y": 2}] + cl[1:]),
    "fit-corr", "3", "landmark 68 of 0..67")
put("corr_type.json", json.dumps([{"vertex": "one", "x": 1, "y": 2}] + cl[1:]), "fit-corr",
    "3", "a vertex id as a string")
put("corr_deep.json", nest(100000), "fit-corr", "3", "100000-deep nesting")
put("corr_huge.json", json.dumps([cl[0]] * 100000), "fit-corr", "3", "100000 entries")
put("corr_zero.json", b"", "fit-corr", "3", "zero-size file")

# ---- annotations beside the seed OBJ (vertex ids of the 200-triangle cut) --------------
annot = {"unit_mm": 10, "curves": {"mouth_lower": [1, 2, 3]}, "regions": {"lips": [4, 5]}}
atext = json.dumps(annot)
put("annot_seed.json", atext, "fit-annot", "0", "seed: annotations")
put("annot_trunc.json", atext[:len(atext) // 2], "fit-annot", "3", "cut to half")
put("annot_oob.json", json.dumps(dict(annot, curves={"mouth_lower": [1, 2, 10**6]})),
    "fit-annot", "3", "a vertex past the mesh")
put("annot_type.json", json.dumps(dict(annot, unit_mm="ten")), "fit-annot", "3",
    "unit_mm as a string")
put("annot_nan.json", json.dumps(dict(annot, unit_mm=float("nan"))), "fit-annot", "3",
    "unit_mm NaN")
put("annot_deep.json", '{"curves": %s}' % nest(100000), "fit-annot", "3", "deep nesting")

# ---- sessions (render / export) --------------------------------------------------------
with open(os.path.join(SEEDS, "s.session.json")) as f:
    stext = f.read()
sess = json.loads(stext)


def sess_with(fn):
    s = json.loads(stext)
    fn(s)
    return json.dumps(s, allow_nan=True)


put("sess_seed.session.json", stext, "export", "0", "seed: a fitted session")
put("sess_trunc.session.json", stext[:len(stext) // 2], "export", "3", "session cut to half")
put("sess_trunc_small.session.json", stext[:300], "render", "3", "session cut after 300 bytes")
put("sess_nan.session.json",
    sess_with(lambda s: s["result"]["pos"].__setitem__(4, float("nan"))), "export", "3",
    "a NaN position in the result")
put("sess_count.session.json", sess_with(lambda s: s["result"].update(nverts=10**12)), "export",
    "3", "result nverts 1e12")
put("sess_type.session.json", sess_with(lambda s: s.update(version="1")), "render", "3",
    "version as a string")
put("sess_tparam.session.json",
    sess_with(lambda s: s["state"].update(templates=[{"curve": "mouth_lower", "name": "w_rel",
                                                      "value": float("inf")}])), "export", "3",
    "a template parameter of Infinity")
put("sess_deep.session.json", '{"format": "scanfit-session", "state": %s}' % nest(100000),
    "render", "3", "100000-deep nesting")
put("sess_model.session.json",
    sess_with(lambda s: (s.update(model=os.path.abspath(os.path.join(OUT, "ply_face255.ply"))),
                         s.pop("result", None))), "export", "3",
    "a session whose model is a crashing PLY", "ply_face255.ply")
put("sess_texture.session.json",
    sess_with(lambda s: s.update(texture=os.path.abspath(os.path.join(OUT, "tif_half.tif")),
                                 meta="")),
    "render", "3", "a session whose texture is a half TIFF", "tif_half.tif")
put("sess_zero.session.json", b"", "export", "3", "zero-size file")

# templates: scanfit reads them only as built-in data; their hostile values reach it as
# --param and as a session's state.templates (sess_tparam above); the template file
# parser itself is fuzzed (tests/fuzz/fuzz_template.c).

with open(os.path.join(OUT, "manifest.tsv"), "w") as f:
    for c in cases:
        f.write("\t".join(c) + "\n")
print(f"make-hostile.py: {len(cases)} files in {OUT}")
