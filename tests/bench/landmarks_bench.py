#!/usr/bin/python3
"""landmarks_bench.py - `make bench-landmarks`: automatic landmarks against known truth.

Subjects come from the fit's truth harness (build/tests/fit_truth): headgen
heads and ICT-FaceKit identity mixes, each seated at a yaw in [-15, 15] deg,
wearing one of two public-domain face photos (grace_hopper.jpg from
python-matplotlib-data; astronaut.png from Debian's python3-skimage .deb,
fetched with `apt-get download` into the bench's cache when not installed)
warped so that the photo's 68 points fall on the mesh's 68 landmark
vertices. The truth is the mesh's landmarks through the station's optics
(truth.json), never a detector. The photo's 68 points are each detector's own
reading of the flat photo (`scanfit landmarks --no-meta --detector D`), so a
subject is made once per detector: the figures say how well each detector
finds on the 360-degree scan what it finds on the photo.

Errors: texture pixels, and mm on the surface (column offset x the
landmark's radius, row offset x mm per row x (R - r) / R); visible landmarks
only. Time: wall and CPU per scan in one warm process (bench_landmarks), the
model's load apart. Writes $BUILDDIR/bench/landmarks.json; exit 0 when every
MediaPipe goal is met, 3 when one is missed (listed), 1 on failure.

ICT-FaceKit subjects (seeds 1-4 by default) need the ICT data in
$SHARED_DIR; without it they are listed as skipped. (Their texture used to
come out smeared, the face painted over the neck as well: ICT-FaceKit's
material tiles overlap in u mod 1; fit_truth now packs them apart.)

usage: landmarks_bench.py [--headgen-seeds 1,...,8] [--ict-seeds 1,2,3,4]
"""
import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys

B = os.environ.get("BUILDDIR", "build")
SHARED = os.environ.get("SHARED_DIR", "../shared")
SCANFIT = os.path.join(B, "scanfit")
TRUTH = os.path.join(B, "tests", "fit_truth")
RUNNER = os.path.join(B, "bench", "bench_landmarks")
OUT = os.path.join(B, "bench", "landmarks")
GRACE = "/usr/share/matplotlib/mpl-data/sample_data/grace_hopper.jpg"
ASTRONAUT = "/usr/lib/python3/dist-packages/skimage/data/astronaut.png"

# issue 10's figures
GOAL_MEDIAN_MM = 1.5
GOAL_P95_MM = 4.0
GOAL_MAX_MM = 8.0
GOAL_MS = 300.0

ORGANS = {"jaw": range(0, 17), "brows": range(17, 27), "nose": range(27, 36),
          "eyes": range(36, 48), "mouth": range(48, 68)}


def run(cmd):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        raise RuntimeError("%s exited %d: %s" % (" ".join(cmd), p.returncode, p.stderr.strip()))
    return p.stdout


def astronaut():
    """astronaut.png: installed, or cut out of the python3-skimage .deb."""
    if os.path.exists(ASTRONAUT):
        return ASTRONAUT
    cache = os.path.join(B, "bench", "cache")
    got = os.path.join(cache, "astronaut.png")
    if os.path.exists(got):
        return got
    os.makedirs(cache, exist_ok=True)
    try:
        run(["sh", "-c", "cd '%s' && apt-get download python3-skimage" % cache])
        deb = [f for f in os.listdir(cache) if f.startswith("python3-skimage_")][0]
        data = run(["sh", "-c", "dpkg-deb --fsys-tarfile '%s/%s' | tar -xO .%s > '%s.tmp'"
                    % (cache, deb, ASTRONAUT, got)])
        os.rename(got + ".tmp", got)
        os.unlink(os.path.join(cache, deb))
        return got
    except (RuntimeError, IndexError, OSError) as e:
        print("bench-landmarks: astronaut.png unavailable (%s): one portrait only" % e)
        return None


def surface_errors(truth, meta, pts):
    W, R = meta["columns"], meta["camera"]["radius_mm"]
    out = []
    for l, p in zip(truth["landmarks"], pts):
        if not l["visible"]:
            out.append(None)
            continue
        dx = (p[0] - l["x"] + W / 2) % W - W / 2
        dy = p[1] - l["y"]
        r = math.hypot(l["world_mm"][0], l["world_mm"][1])
        mx = math.radians(dx * meta["deg_per_column"]) * r
        my = dy * meta["mm_per_row"] * (R - r) / R
        out.append({"px": math.hypot(dx, dy), "mm": math.hypot(mx, my)})
    return out


def pct(v, q):
    v = sorted(v)
    if not v:
        return None
    k = (len(v) - 1) * q
    f = math.floor(k)
    return v[f] + (v[min(f + 1, len(v) - 1)] - v[f]) * (k - f)


def summary(errs):
    mm = [e["mm"] for e in errs if e]
    px = [e["px"] for e in errs if e]
    if not mm:
        return None
    return {"n": len(mm), "median_mm": pct(mm, 0.5), "p95_mm": pct(mm, 0.95), "max_mm": max(mm),
            "median_px": pct(px, 0.5), "p95_px": pct(px, 0.95), "max_px": max(px)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--headgen-seeds", default="1,2,3,4,5,6,7,8")
    ap.add_argument("--ict-seeds", default="1,2,3,4")
    ap.add_argument("--detectors", default="mediapipe,dlib")
    a = ap.parse_args()
    os.makedirs(OUT, exist_ok=True)
    portraits = [("grace_hopper", GRACE)]
    ast = astronaut()
    if ast:
        portraits.append(("astronaut", ast))
    have_ict = os.path.exists(os.path.join(SHARED, "data", "ict-facekit", "generic_neutral_mesh.obj"))
    subjects = [("headgen", int(s)) for s in a.headgen_seeds.split(",") if s]
    skipped = []
    if not a.ict_seeds:
        pass
    elif have_ict:
        subjects += [("ict", int(s)) for s in a.ict_seeds.split(",") if s]
    else:
        skipped.append("ICT subjects: %s/data/ict-facekit not found" % SHARED)
    yaws = [-15, -8, 0, 8, 15, -12, 5, 12, -4, 10]

    report = {"goals": {"median_mm": GOAL_MEDIAN_MM, "p95_mm": GOAL_P95_MM, "max_mm": GOAL_MAX_MM,
                        "ms_per_scan": GOAL_MS},
              "truth": "subject mesh landmarks through the station optics (fit_truth); the "
                       "photo's points are each detector's own reading of the flat photo",
              "skipped": skipped, "detectors": {}}
    for det in a.detectors.split(","):
        dirs, rows = [], []
        for k, (kind, seed) in enumerate(subjects):
            pname, photo = portraits[k % len(portraits)]
            yaw = yaws[k % len(yaws)]
            d = os.path.join(OUT, "%s-%s-%d" % (det, kind, seed))
            pts = os.path.join(OUT, "%s-%s.points.json" % (det, pname))
            if not os.path.exists(pts):
                run([SCANFIT, "landmarks", "--no-meta", "--detector", det, photo, "--out", pts])
            run([TRUTH, "--kind", kind, "--seed", str(seed), "--out", d, "--shared", SHARED,
                 "--portrait", photo, "--portrait-points", pts, "--yaw", str(yaw)])
            dirs.append(d)
            rows.append({"subject": "%s-%d" % (kind, seed), "portrait": pname, "yaw_deg": yaw})
        res = json.loads(run([RUNNER, det] + dirs))
        all_errs, organ_errs, times, cpu, first = [], {o: [] for o in ORGANS}, [], [], []
        for row, d, r in zip(rows, dirs, res["scans"]):
            row["rc"] = r["rc"]
            if r["rc"] != 0:
                row["error"] = r["error"]
                print("bench-landmarks: %-9s %-10s %-13s yaw %+3d: FAILED: %s" % (
                    det, row["subject"], row["portrait"], row["yaw_deg"], r["error"]))
                continue
            truth = json.load(open(os.path.join(d, "truth.json")))
            meta = json.load(open(os.path.join(d, "scan.json")))
            errs = surface_errors(truth, meta, r["points"])
            row.update(summary(errs))
            row["ms"], row["cpu_ms"], row["confidence"] = r["ms"], r["cpu_ms"], r["confidence"]
            all_errs += errs
            for o, ids in ORGANS.items():
                organ_errs[o] += [errs[i] for i in ids]
            times.append(r["ms"])
            cpu.append(r["cpu_ms"])
            first.append(r["first_ms"])
            print("bench-landmarks: %-9s %-10s %-13s yaw %+3d: median %.2f mm, p95 %.2f, max "
                  "%.2f mm (%.1f / %.1f / %.1f px), %.0f ms" % (
                      det, row["subject"], row["portrait"], row["yaw_deg"], row["median_mm"],
                      row["p95_mm"], row["max_mm"], row["median_px"], row["p95_px"],
                      row["max_px"], r["ms"]), flush=True)
        overall = summary(all_errs) or {k: float("nan") for k in (
            "n", "median_mm", "p95_mm", "max_mm", "median_px", "p95_px", "max_px")}
        report["detectors"][det] = {
            "overall": overall,
            "organs": {o: summary(e) for o, e in organ_errs.items()},
            "ms_per_scan_median": statistics.median(times) if times else None,
            "ms_note": "wall clock on a shared 2-core machine (load average ~5 during "
                       "the run): cpu_ms is the process CPU time",
            "cpu_ms_per_scan_median": statistics.median(cpu) if cpu else None,
            "first_call_ms_median": statistics.median(first) if first else None,
            "failed_scans": sum(1 for r in rows if r["rc"] != 0),
            "scans": rows}
        print("bench-landmarks: %s: %d of %d scans without points" % (
            det, report["detectors"][det]["failed_scans"], len(rows)))
        print("bench-landmarks: %s overall: median %.2f mm, p95 %.2f mm, max %.2f mm; "
              "%.1f / %.1f / %.1f px; %s ms per scan (median, warm; CPU %s ms)" % (
                  det, overall["median_mm"], overall["p95_mm"], overall["max_mm"],
                  overall["median_px"], overall["p95_px"], overall["max_px"],
                  report["detectors"][det]["ms_per_scan_median"],
                  report["detectors"][det]["cpu_ms_per_scan_median"]), flush=True)
        for o, s in report["detectors"][det]["organs"].items():
            if s:
                print("bench-landmarks: %s   %-5s median %.2f mm, p95 %.2f mm, max %.2f mm"
                      % (det, o, s["median_mm"], s["p95_mm"], s["max_mm"]))
    checks = []
    mp = report["detectors"].get("mediapipe")
    if mp:
        o = mp["overall"]
        for what, v, goal in (("median_mm", o["median_mm"], GOAL_MEDIAN_MM),
                              ("p95_mm", o["p95_mm"], GOAL_P95_MM),
                              ("max_mm", o["max_mm"], GOAL_MAX_MM),
                              ("ms_per_scan", mp["ms_per_scan_median"], GOAL_MS),
                              ("failed_scans", mp["failed_scans"], 0)):
            checks.append({"what": "mediapipe " + what, "value": v, "goal": "<= %g" % goal,
                           "met": v is not None and v <= goal})
    report["checks"] = checks
    with open(os.path.join(B, "bench", "landmarks.json"), "w") as f:
        json.dump(report, f, indent=1)
    for s in skipped:
        print("bench-landmarks: skipped: " + s)
    missed = [c for c in checks if not c["met"]]
    for c in checks:
        print("bench-landmarks: %-24s %8.2f  goal %s  %s" % (
            c["what"], c["value"] if c["value"] is not None else float("nan"), c["goal"],
            "met" if c["met"] else "MISSED"))
    print("bench-landmarks: wrote %s" % os.path.join(B, "bench", "landmarks.json"))
    return 3 if missed else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except RuntimeError as e:
        print("bench-landmarks: %s" % e, file=sys.stderr)
        sys.exit(1)
