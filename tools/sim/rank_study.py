#!/usr/bin/env python3
"""Which analytic measure ranks planner grasps by what holds in physics.

Reads the output of `examples/sim_diagnose` (one line per executed grasp: posture, epsilon,
robust quality, lift capacity, contact sharpness, outcome) and prints, per file, the share of
grasps that lift in bins of lift capacity and of sharpness, and the top-1 / top-10 success
when the grasps of each object are re-ordered by each candidate measure.

    NUM_GRASPS=20 RANK=epsilon POOL=1 cargo run --release -p shapegrasp --example sim_diagnose \
        -- out/tune2/objects 130 0 > tune20.txt
    python3 tools/sim/rank_study.py tune20.txt

Tune on procedural objects only (docs/RESULTS.md, session 13), never on the YCB test meshes.
"""
import re
import sys

LINE = re.compile(
    r"^\s+#(\d+) (\S+)\s+eps (\S+) q (\S+) lift_q (\S+) sharp (\S+) fingers (\d+) (\S+) lift"
)


def load(path):
    objects, current = [], None
    for line in open(path):
        m = re.match(r"^(\S+): .* grasps$", line)
        if m:
            current = []
            objects.append((m.group(1), current))
            continue
        m = LINE.match(line)
        if m:
            eps, q = float(m[3]), float(m[4])
            current.append(dict(rank=int(m[1]), eps=eps, q=q, factor=q / eps if eps > 0 else 0.0,
                                lift=float(m[5]), sharp=float(m[6]), ok=m[8] == "Success"))
    return [(n, g) for n, g in objects if g]


def ranked(objects, key):
    top1 = top10 = 0.0
    for _, grasps in objects:
        order = sorted(grasps, key=key, reverse=True)
        top1 += order[0]["ok"]
        top10 += sum(g["ok"] for g in order[:10]) / len(order[:10])
    return top1, top10 / len(objects)


def bins(objects, field, width, last):
    out = {}
    for _, grasps in objects:
        for g in grasps:
            b = min(int(g[field] / width), last)
            s, n = out.get(b, (0, 0))
            out[b] = (s + g["ok"], n + 1)
    return "  ".join(f">={b * width:.1f}: {s}/{n} ({100 * s / n:.0f} %)" for b, (s, n) in sorted(out.items()))


MEASURES = {
    "file order (the planner's)": lambda g: -g["rank"],
    "epsilon x factor (paper)": lambda g: g["q"],
    "epsilon": lambda g: g["eps"],
    "lift capacity": lambda g: g["lift"],
    "lift capacity x factor": lambda g: g["lift"] * g["factor"],
    "epsilon x lift capacity": lambda g: g["eps"] * g["lift"],
    "epsilon x factor x lift": lambda g: g["q"] * g["lift"],
}

for path in sys.argv[1:]:
    objects = load(path)
    grasps = [g for _, gs in objects for g in gs]
    print(f"{path}: {len(objects)} objects with grasps, {len(grasps)} grasps, "
          f"{100 * sum(g['ok'] for g in grasps) / len(grasps):.1f} % lift")
    print("  by lift capacity:", bins(objects, "lift", 0.1, 8))
    print("  by sharpness (rad):", bins(objects, "sharp", 0.2, 8))
    for name, key in MEASURES.items():
        t1, t10 = ranked(objects, key)
        print(f"  {name:28} top-1 {int(t1)}/{len(objects)} ({100 * t1 / len(objects):.1f} %)  top-10 {100 * t10:.1f} %")
