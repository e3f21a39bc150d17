#!/usr/bin/env python3
"""Per-category table of `shapegrasp eval completion --out` reports: mean IoU and Chamfer-L1 x10
of the model and of the hull baseline per category, one column group per report.

    tools/eval/completion_categories.py REPORT.json [REPORT2.json ...] [--names a,b]

Objects of a dataset are grouped by the category prefix of their id (`mug_000004` -> mug); YCB
objects by the groups below (by what they look like to a hand and a depth camera).
"""
import json
import re
import sys
from collections import OrderedDict

YCB_GROUPS = OrderedDict(
    [
        ("cans and jars", ["002_", "005_", "007_", "010_"]),
        ("boxes and blocks", ["003_", "004_", "008_", "009_", "026_", "036_", "061_", "062_", "070-", "071_", "077_"]),
        ("fruit and balls", ["011_", "012_", "013_", "014_", "015_", "016_", "017_", "018_", "053_", "054_", "055_", "056_", "057_", "058_", "063-"]),
        ("bottles", ["006_", "019_", "021_", "022_"]),
        ("bowls, mugs, cups, pitchers", ["019_pitcher", "024_", "025_", "065-"]),
        ("plates and lids", ["028_", "029_"]),
        ("cutlery and tools", ["030_", "031_", "032_", "033_", "035_", "037_", "040_", "042_", "043_", "044_", "048_", "050_", "051_", "052_"]),
        ("other (chain, padlock, toys)", ["038_", "059_", "072-", "073-"]),
    ]
)


def category(name):
    m = re.match(r"^([a-z_]+?)_\d+$", name)
    if m:
        return m.group(1)
    best = None
    for group, prefixes in YCB_GROUPS.items():
        for p in prefixes:
            if name.startswith(p) and (best is None or len(p) > best[1]):
                best = (group, len(p))
    return best[0] if best else "other"


def table(reports, names):
    cats = OrderedDict()
    per = []
    for rep in reports:
        rows = {}
        for r in rep["rows"]:
            rows.setdefault(category(r["object"]), []).append(r)
        per.append(rows)
        for c in sorted(rows, key=lambda c: list(YCB_GROUPS).index(c) if c in YCB_GROUPS else 99):
            cats.setdefault(c, None)
    mean = lambda xs: sum(xs) / len(xs) if xs else float("nan")
    head = "| category | views |"
    sep = "|---|---|"
    for n in names:
        head += f" {n} IoU % | {n} Chamfer x10 |"
        sep += "---|---|"
    head += " hull IoU % |"
    sep += "---|"
    print(head)
    print(sep)
    for c in list(cats) + ["all"]:
        line = None
        for rows in per:
            rs = [r for rr in rows.values() for r in rr] if c == "all" else rows.get(c, [])
            if line is None:
                line = f"| {c} | {len(rs)} |"
                hull = mean([r["baseline"]["iou"] for r in rs if r.get("baseline")])
            line += f" {100 * mean([r['metrics']['iou'] for r in rs]):.1f} | {10 * mean([r['metrics']['chamfer_l1'] for r in rs]):.3f} |"
        line += f" {100 * hull:.1f} |"
        print(line)


def main():
    args = sys.argv[1:]
    names = None
    if "--names" in args:
        i = args.index("--names")
        names = args[i + 1].split(",")
        del args[i : i + 2]
    if not args:
        print(__doc__)
        sys.exit(2)
    reports = [json.load(open(a)) for a in args]
    names = names or [f"report {i + 1}" for i in range(len(reports))]
    if len(names) != len(reports):
        sys.exit(f"error: {len(names)} names for {len(reports)} reports")
    table(reports, names)


if __name__ == "__main__":
    main()
