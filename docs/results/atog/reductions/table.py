#!/usr/bin/env python3
"""The table of docs/results/atog/README.md's "What the reductions cost": per variant the
held-out scores after each of the 2 epochs, the training seconds per epoch, the whole
command's wall time and peak resident memory (from the .time files of /usr/bin/time -v)
and the checkpoint's size, from the files run.sh wrote here."""
import csv, os, pathlib, re

here = pathlib.Path(__file__).parent
VARIANTS = [
    ("p256-l3", "256", "3 (128, 32, all)", "0"),
    ("p256-l3-s1", "256", "3 (128, 32, all)", "1"),
    ("p256-l4", "256", "4 (128, 32, 8, all)", "0"),
    ("p1024-l3", "1,024", "3 (512, 32, all)", "0"),
    ("p1024-l4", "1,024", "4 (512, 128, 32, all)", "0"),
]

def timing(name):
    text = (here / f"{name}.time").read_text()
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", text).group(1)
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", text).group(1))
    return wall, rss / 1e6

print("| crop points | layers (centroids) | seed | held-out acc. e1 / e2 | AUC e1 / e2 "
      "| precision e2 | training s per epoch | wall | peak RSS | checkpoint |")
print("|---|---|---|---|---|---|---|---|---|---|")
for name, points, layers, seed in VARIANTS:
    if not (here / f"{name}.csv").exists():
        print(f"| {points} | {layers} | {seed} | not run | | | | | | |")
        continue
    rows = list(csv.DictReader(open(here / f"{name}.csv")))
    acc = " / ".join(f"{float(r['held_out_accuracy']):.3f}" for r in rows)
    auc = " / ".join(f"{float(r['held_out_auc']):.3f}" for r in rows)
    prec = f"{float(rows[-1]['held_out_precision']):.3f}"
    secs = " / ".join(f"{float(r['seconds']):.0f}" for r in rows)
    wall, rss = timing(name)
    ckpt = here.parent.parent.parent.parent / "runs/atog/reductions" / f"{name}.bin"
    size = f"{os.path.getsize(ckpt) / 1e6:.2f} MB" if ckpt.exists() else "?"
    print(f"| {points} | {layers} | {seed} | {acc} | {auc} | {prec} | {secs} | {wall} "
          f"| {rss:.1f} GB | {size} |")
