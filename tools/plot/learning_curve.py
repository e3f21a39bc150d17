#!/usr/bin/env python3
"""Learning curve of the completion model: validation IoU (and loss) against optimisation steps.

Each run is given as LABEL=METRICS[@START]: METRICS is a run's `metrics.jsonl` (written by
`shapegrasp train completion`, one line per epoch), START the step at which the run's initial
weights were taken (0 for a run from scratch; for a finetuning run, the step of the weights it
continued), so that a model's whole lineage lies on one step axis. Steps per epoch come from
the `train.json` beside the metrics (`steps_per_epoch`).

Each run validates on its own dataset's validation views, so a jump between runs is a change
of validation set as much as of the model: the plot marks where each run starts.

    python3 -m venv /tmp/plot && /tmp/plot/bin/pip install matplotlib
    /tmp/plot/bin/python tools/plot/learning_curve.py --out docs/images/completion-learning-curve.png \
        "session 2-3=runs/completion-cpu/metrics.jsonl@0" ...
"""

import argparse
import json
import sys
from pathlib import Path


def read_run(spec):
    """(label, start step, steps per epoch, epoch records) of one LABEL=METRICS[@START]."""
    if "=" not in spec:
        sys.exit(f"{spec}: expected LABEL=METRICS[@START]")
    label, rest = spec.split("=", 1)
    path, _, start = rest.partition("@")
    path = Path(path)
    try:
        start = int(start) if start else 0
    except ValueError:
        sys.exit(f"{spec}: START must be a whole number of steps")
    train = path.parent / "train.json"
    try:
        steps = json.loads(train.read_text()).get("steps_per_epoch")
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"{train}: {e}")
    if not steps:
        sys.exit(f"{train}: no steps_per_epoch (a run of full passes: give the steps another way)")
    records = []
    try:
        lines = path.read_text().splitlines()
    except OSError as e:
        sys.exit(f"{path}: {e}")
    for k, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            r = json.loads(line)
            records.append((int(r["epoch"]), float(r["val_iou"]), float(r["val_loss"])))
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
            sys.exit(f"{path}:{k}: not an epoch record ({e})")
    if not records:
        sys.exit(f"{path}: no epochs")
    return label, start, steps, records


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="LABEL=METRICS[@START] per run, in lineage order")
    ap.add_argument("--out", required=True, help="PNG to write")
    ap.add_argument("--title", default="Completion model (cpu configuration): validation during training")
    args = ap.parse_args()
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        sys.exit("needs matplotlib: python3 -m venv /tmp/plot && /tmp/plot/bin/pip install matplotlib")

    runs = [read_run(s) for s in args.runs]
    fig, (ax_iou, ax_loss) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for label, start, steps, records in runs:
        x = [start + e * steps for e, _, _ in records]
        ax_iou.plot(x, [100 * i for _, i, _ in records], marker="o", ms=3, label=label)
        ax_loss.plot(x, [l for _, _, l in records], marker="o", ms=3, label=label)
        for ax in (ax_iou, ax_loss):
            ax.axvline(start, color="grey", lw=0.5, ls=":")
    ax_iou.set_ylabel("val IoU % (2,048 queries per view)")
    ax_loss.set_ylabel("val loss (BCE + commitment)")
    ax_loss.set_xlabel("optimisation steps (batch 8) along the shipped model's lineage")
    ax_iou.legend(fontsize=8, loc="lower right")
    ax_iou.set_title(args.title, fontsize=10)
    for ax in (ax_iou, ax_loss):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(args.out)
    tmp = out.with_name(out.name + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(out)  # never a half-written PNG
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
