#!/usr/bin/python3
"""fit_bench.py - `make bench-fit`: scanfit's fit against the truth harness.

For each subject (headgen seeds and ICT identity mixes made by fit_truth),
fits the default built-in head (and the ICT generic head on the ICT subjects)
with the 68 exact landmarks, with the 34 even ones, and with none (the
unfitted baseline), judges every fit with fit_eval, and writes every figure
to $BUILDDIR/bench/fit.json with each figure against issue 8's goal.
Exit status: 0 all goals met, 3 some goal missed (listed), 1 failure.

usage: fit_bench.py [--headgen-seeds 1,2,3] [--ict-seeds 1,2,3] [--no-ict-model] [--worst N]

--worst N prints, per fit with the 68 exact landmarks, its N worst landmarks
(3D error after the similarity, mm); fit.json has every landmark's error.
"""
import argparse
import json
import re
import os
import resource
import statistics
import subprocess
import sys
import time

B = os.environ.get("BUILDDIR", "build")
SHARED = os.environ.get("SHARED_DIR", "../shared")
ICT = os.path.join(SHARED, "data", "ict-facekit")
SCANFIT = os.path.join(B, "scanfit")
TRUTH = os.path.join(B, "tests", "fit_truth")
EVAL = os.path.join(B, "tests", "fit_eval")
OUT = os.path.join(B, "bench", "fit")

# issue 8's figures
GOAL_68_MEDIAN_MM = 2.0
GOAL_68_MAX_MM = 5.0
GOAL_IMPROVEMENT = 4.0
GOAL_HELD_PX = 2.0
GOAL_HELD_MM = 3.0
GOAL_RMS_RATIO = 0.5
GOAL_CPU_S = {"builtin": 1.0, "ict": 2.0}


def run(cmd, timed=False):
    """Runs cmd; returns (stdout, CPU seconds of the child: user + sys)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise RuntimeError("%s exited %d: %s" % (" ".join(cmd), p.returncode, p.stderr.strip()))
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return p.stdout, cpu


def fit(d, name, model_args, corr):
    session = os.path.join(d, name + ".session.json")
    obj = os.path.join(d, name + ".obj")
    cmd = [SCANFIT, "fit", *model_args, "--texture", os.path.join(d, "texture.png"),
           "--meta", os.path.join(d, "scan.json"), "--out", session, "--json"]
    if corr:
        cmd += ["--correspondences", os.path.join(d, corr)]
    out, cpu = run(cmd)
    report = json.loads(out)
    run([SCANFIT, "export", session, "--obj", obj])
    return obj, report, cpu


def evaluate(d, obj, base_obj, corr, ids):
    cmd = [EVAL, "--truth", d, "--fitted", obj, "--baseline", base_obj]
    if corr:
        cmd += ["--given", os.path.join(d, corr)]
    if ids:
        cmd += ["--model-landmarks", ids]
    out, _ = run(cmd)
    return json.loads(out)


def check(checks, label, value, goal, op):
    ok = value is not None and (value <= goal if op == "<=" else value >= goal)
    checks.append({"what": label, "value": value, "goal": "%s %g" % (op, goal), "met": ok})


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--headgen-seeds", default="1,2,3")
    ap.add_argument("--ict-seeds", default="1,2,3")
    ap.add_argument("--no-ict-model", action="store_true")
    ap.add_argument("--worst", type=int, default=0, metavar="N")
    a = ap.parse_args()
    os.makedirs(OUT, exist_ok=True)
    have_ict = os.path.exists(os.path.join(ICT, "generic_neutral_mesh.obj"))
    subjects = [("headgen", int(s)) for s in a.headgen_seeds.split(",") if s]
    skipped = []
    if have_ict:
        subjects += [("ict", int(s)) for s in a.ict_seeds.split(",") if s]
    else:
        skipped.append("ICT subjects and model: %s not found" % ICT)

    models = [("builtin", [], None)]
    if have_ict and not a.no_ict_model:
        annot = os.path.join(OUT, "ict_generic.annot.json")
        run([SCANFIT, "annotate", os.path.join(ICT, "generic_neutral_mesh.obj"), "--landmarks",
             os.path.join(ICT, "landmarks68.json"), "--out", annot])
        models.append(("ict", ["--model", os.path.join(ICT, "generic_neutral_mesh.obj"),
                               "--annotations", annot], os.path.join(ICT, "landmarks68.json")))

    results, checks = [], []
    for kind, seed in subjects:
        d = os.path.join(OUT, "%s-%d" % (kind, seed))
        t0 = time.time()
        out, gen_cpu = run([TRUTH, "--kind", kind, "--seed", str(seed), "--out", d,
                            "--shared", SHARED])
        truth = json.load(open(os.path.join(d, "truth.json")))
        nvis = sum(1 for l in truth["landmarks"] if l["visible"])
        # the truth against its own rendered scan (the harness's confidence)
        p = subprocess.run([TRUTH, "--check", d, "--tolerance", "99"], stdout=subprocess.PIPE,
                           text=True)
        mt = re.search(r"(\d+) isolated dots, offset from the truth ([\d.]+) px median, "
                       r"([\d.]+) px max", p.stdout)
        dots = ({"checked": int(mt.group(1)), "median_px": float(mt.group(2)),
                 "max_px": float(mt.group(3))} if mt else None)
        print("bench-fit: %s seed %d: %d of 68 landmarks visible, dots at the truth %s "
              "(made in %.1f s)" % (kind, seed, nvis, p.stdout.strip().split(": ", 2)[-1],
                                    time.time() - t0), flush=True)
        for mname, margs, ids in models:
            if mname == "ict" and kind != "ict":
                continue
            base_obj, base_rep, base_cpu = fit(d, mname + "-none", margs, None)
            entry = {"subject": "%s-%d" % (kind, seed), "kind": kind, "seed": seed,
                     "model": mname, "visible_landmarks": nvis, "truth_dot_check": dots,
                     "unfitted": {"process_cpu_s": base_cpu}, "fits": {}}
            for corr, tag in (("corr68.json", "exact68"), ("corr34.json", "exact34")):
                obj, rep, cpu = fit(d, "%s-%s" % (mname, tag), margs, corr)
                ev = evaluate(d, obj, base_obj, corr, ids)
                f = {
                    "correspondences": rep.get("correspondences"),
                    "cpu_s": rep["fit_cpu_s"]["all_threads"],
                    "main_thread_cpu_s": rep["fit_cpu_s"]["main_thread"],
                    "process_cpu_s": cpu,
                    "rms_px_before": rep.get("rms_px_before"),
                    "rms_px_after": rep.get("rms_px_after"),
                    "landmarks_3d": ev["landmarks_3d"],
                    "per_landmark": ev.get("per_landmark"),
                    "held_out": ev["held_out"],
                    "baseline_landmarks_3d": ev["baseline"]["landmarks_3d"],
                    "baseline_held_out": ev["baseline"]["held_out"],
                    "improvement_3d": ev.get("improvement_3d"),
                    "method": rep.get("method"),
                }
                entry["fits"][tag] = f
                who = "%s-%d %s model, %s" % (kind, seed, mname, tag)
                if a.worst and tag == "exact68":
                    pl = sorted((p for p in ev.get("per_landmark", []) if p.get("mm") is not None),
                                key=lambda p: -p["mm"])[:a.worst]
                    print("bench-fit: %s: median %.2f mm; worst landmarks (mm): %s"
                          % (who, f["landmarks_3d"]["median_mm"],
                             " ".join("%d:%.1f" % (p["landmark"], p["mm"]) for p in pl)), flush=True)
                if tag == "exact68":
                    check(checks, who + ": 3D median mm", f["landmarks_3d"]["median_mm"],
                          GOAL_68_MEDIAN_MM, "<=")
                    check(checks, who + ": 3D max mm", f["landmarks_3d"]["max_mm"],
                          GOAL_68_MAX_MM, "<=")
                    check(checks, who + ": 3D improvement over unfitted (x)",
                          f["improvement_3d"], GOAL_IMPROVEMENT, ">=")
                else:
                    check(checks, who + ": held-out median px", f["held_out"]["median_px"],
                          GOAL_HELD_PX, "<=")
                    check(checks, who + ": held-out median mm", f["held_out"]["median_mm"],
                          GOAL_HELD_MM, "<=")
                rb, ra = f["rms_px_before"], f["rms_px_after"]
                check(checks, who + ": rms_px_after / rms_px_before",
                      ra / rb if rb else None, GOAL_RMS_RATIO, "<=")
                check(checks, who + ": fit CPU s (session_fit, all threads)", f["cpu_s"],
                      GOAL_CPU_S[mname], "<=")
            results.append(entry)

    missed = [c for c in checks if not c["met"]]
    doc = {
        "bench": "fit",
        "what": "scanfit fit against fit_truth subjects (tests/bench/fit_bench.py)",
        "goals": {"exact68_median_mm": GOAL_68_MEDIAN_MM, "exact68_max_mm": GOAL_68_MAX_MM,
                  "improvement_3d": GOAL_IMPROVEMENT, "held_out_median_px": GOAL_HELD_PX,
                  "held_out_median_mm": GOAL_HELD_MM, "rms_ratio": GOAL_RMS_RATIO,
                  "cpu_s": GOAL_CPU_S},
        "notes": ["cpu_s: CPU seconds of the fit itself (scanfit fit --json fit_cpu_s: "
                  "session_fit, all threads of the process, a first fit that builds the "
                  "shape modes and the factorisation); main_thread_cpu_s: the fitting "
                  "thread alone; process_cpu_s: the whole scanfit fit process (load, fit, "
                  "save), for information",
                  "3D errors: the 68 model landmark vertices against the subject's after the "
                  "best similarity (fit_eval); held_out: the visible landmarks not given"],
        "skipped": skipped,
        "subjects": results,
        "checks": checks,
        "goals_missed": len(missed),
        "goals_checked": len(checks),
    }
    with open(os.path.join(B, "bench", "fit.json"), "w") as fp:
        json.dump(doc, fp, indent=1)

    print("\nbench-fit: figure against goal (issue 8)")
    for c in checks:
        v = c["value"]
        print("  %-4s %-80s %9s  goal %s" % ("ok" if c["met"] else "MISS", c["what"],
                                           "%.3f" % v if v is not None else "n/a", c["goal"]))
    for s in skipped:
        print("bench-fit: skipped: " + s)
    print("bench-fit: wrote %s; %d of %d goals missed"
          % (os.path.join(B, "bench", "fit.json"), len(missed), len(checks)))
    return 3 if missed else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (RuntimeError, OSError, ValueError) as e:
        print("bench-fit: " + str(e), file=sys.stderr)
        sys.exit(1)
