#!/usr/bin/env python3
# texmap_scipy.py - the reference computation for bench_texmap: cylindrical
# projection in numpy, scipy.spatial.Delaunay over the feature projections,
# find_simplex for every vertex, barycentric weights; timed; writes the
# per-vertex pixels beside the input and prints one JSON line.
# usage: texmap_scipy.py DATA [RUNS]; times are the best of RUNS (default 7)
# runs, wall (perf_counter) and CPU (process_time), as the C side.
import json
import sys
import time

try:
    import numpy as np
    from scipy.spatial import Delaunay
except ImportError as e:
    sys.exit("texmap_scipy.py: %s (run with Debian's /usr/bin/python3; "
             "apt-get install python3-scipy)" % e)


def main():
    path = sys.argv[1]
    raw = open(path, "rb").read()
    nv, nf = np.frombuffer(raw, dtype=np.uint32, count=2)
    off = 8
    prm = np.frombuffer(raw, dtype=np.float64, count=10, offset=off)
    off += 80
    pos = np.frombuffer(raw, dtype=np.float32, count=3 * nv, offset=off).reshape(nv, 3)
    off += 12 * nv
    fv = np.frombuffer(raw, dtype=np.uint32, count=nf, offset=off)
    off += 4 * nf
    ftex = np.frombuffer(raw, dtype=np.float64, count=2 * nf, offset=off).reshape(nf, 2)
    xc, dpc, row0, mmpr, h0, hs, unit, ax, az, width = prm
    runs = []
    cpu = []
    nruns = int(sys.argv[2]) if len(sys.argv) > 2 else 7
    for _ in range(nruns):
        t0 = time.perf_counter()
        c0 = time.process_time()
        p = pos.astype(np.float64)
        ang = np.degrees(np.arctan2(p[:, 0] - ax, p[:, 2] - az))
        proj = np.empty((nv, 2))
        proj[:, 0] = xc + ang / dpc
        proj[:, 1] = (row0 - (h0 + hs * p[:, 1] * unit)) / mmpr
        fp = proj[fv]
        # texture x unwrapped next to the projection, as the C code does
        tex = ftex.copy()
        tex[:, 0] = tex[:, 0] + width * np.round((fp[:, 0] - tex[:, 0]) / width)
        tri = Delaunay(fp)
        s = tri.find_simplex(proj)
        inside = s >= 0
        T = tri.transform[s[inside]]
        b = np.einsum("ijk,ik->ij", T[:, :2, :], proj[inside] - T[:, 2, :])
        bary = np.c_[b, 1 - b.sum(axis=1)]
        corners = tri.simplices[s[inside]]
        out = proj.copy()
        out[inside, 0] = np.einsum("ij,ij->i", bary, tex[corners, 0])
        out[inside, 1] = np.einsum("ij,ij->i", bary, tex[corners, 1])
        out[fv] = tex
        runs.append((time.perf_counter() - t0) * 1000.0)
        cpu.append((time.process_time() - c0) * 1000.0)
    out.astype(np.float64).tofile(path + ".out")
    np.asarray(inside, dtype=np.uint8).tofile(path + ".inside")
    # the feature triangle scipy put each vertex in (-1: outside), so that
    # the C side can tell a cocircular tie from a real disagreement
    simp = np.full((nv, 3), -1, dtype=np.int32)
    simp[inside] = tri.simplices[s[inside]]
    simp.tofile(path + ".simplex")
    print(json.dumps({"scipy_ms": min(runs),
                      "scipy_cpu_ms": min(cpu),
                      "scipy_median_ms": sorted(runs)[len(runs) // 2],
                      "inside": int(inside.sum()), "vertices": int(nv)}))


if __name__ == "__main__":
    main()
