#!/usr/bin/env python3
"""Per garla-stability run of the experiment folder given: how well the stability prior its
classifier read ranks the grasps whose latest outcome succeeded (ROC AUC over the grasps in
the classifier's final dataset), with the dataset's size and positive fraction. Reads the
JSON header of each run's checkpoint/classifier.ckpt (magic, u64 length, JSON)."""
import json, pathlib, struct, sys

def auc(scores, labels):
    pos = [s for s, l in zip(scores, labels) if l]
    neg = [s for s, l in zip(scores, labels) if not l]
    if not pos or not neg:
        return float("nan")
    wins = sum((p > n) + 0.5 * (p == n) for p in pos for n in neg)
    return wins / (len(pos) * len(neg))

root = pathlib.Path(sys.argv[1])
print("run,grasps,positive_fraction,prior_mean,prior_auc")
for run in sorted((root / "runs").glob("garla-stability-seed*")):
    data = (run / "checkpoint" / "classifier.ckpt").read_bytes()
    (length,) = struct.unpack_from("<Q", data, 8)
    meta = json.loads(data[16:16 + length])
    examples = [e for _, e in meta["dataset"]]
    scores = [e["stability"] for e in examples]
    labels = [e["label"] for e in examples]
    print(f"{run.name},{len(examples)},{sum(labels) / len(labels):.3f},"
          f"{sum(scores) / len(scores):.3f},{auc(scores, labels):.3f}")
