#!/usr/bin/env python3
"""Ranking rules for physics-checked labels (issue 15): which order of an object's planner grasps
puts one that holds first. Reads a `data grasps --sim` folder (one `<id>.json` per object; every
grasp has `epsilon`, `lift`, `robust` and `sim_success`, the share of its seven trials that
lifted) and prints, per rule, the mean share of the top-ranked grasp over the objects with a
grasp and the share of objects whose top grasp lifted in all seven trials.

    python3 tools/sim/label_ablation.py LABELS_DIR

The share is the label itself, so the rules that use it pick the best labelled grasp by
construction; the question for them is what breaks ties and how much the analytic part adds.
"""
import json
import os
import sys

FACTOR = 0.3  # the planner's devaluation of a grasp that fails the +-2 cm check


def grasps_of(path):
    with open(path) as f:
        g = json.load(f)["grasps"]
    out = []
    for r in g:
        lift = r.get("lift")
        if lift is None or r.get("sim_success") is None:
            continue
        factor = 1.0 if r.get("robust") else FACTOR
        out.append({"eps": r["epsilon"], "lift": lift, "factor": factor, "share": r["sim_success"]})
    return out


RULES = {
    "epsilon (analytic only)": lambda g: (g["eps"],),
    "lift x factor (analytic only; the planner's order)": lambda g: (g["lift"] * g["factor"],),
    "epsilon x share (until session 14)": lambda g: (g["eps"] * g["share"],),
    "lift x factor x share (session 14)": lambda g: (g["lift"] * g["factor"] * g["share"],),
    "share, then lift x factor": lambda g: (g["share"], g["lift"] * g["factor"]),
    "share, then epsilon": lambda g: (g["share"], g["eps"]),
}


def main():
    d = sys.argv[1]
    objects = []
    for name in sorted(os.listdir(d)):
        if name.endswith(".json") and name != "manifest.json":
            g = grasps_of(os.path.join(d, name))
            if g:
                objects.append(g)
    n = len(objects)
    total = sum(len(g) for g in objects)
    print(f"{n} objects with grasps, {total} grasps; mean share {sum(x['share'] for g in objects for x in g) / max(total, 1):.3f}")
    print("| rule | mean share of the top grasp | objects whose top grasp lifts in 7 of 7 | top grasp lifts at least once |")
    print("|---|---|---|---|")
    for name, key in RULES.items():
        tops = [max(g, key=key) for g in objects]
        mean = sum(t["share"] for t in tops) / max(n, 1)
        full = sum(t["share"] >= 1.0 - 1e-9 for t in tops) / max(n, 1)
        once = sum(t["share"] > 0 for t in tops) / max(n, 1)
        print(f"| {name} | {mean:.3f} | {100 * full:.1f} % | {100 * once:.1f} % |")


if __name__ == "__main__":
    main()
