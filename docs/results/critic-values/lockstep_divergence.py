#!/usr/bin/env python3
"""Where garla's TD3 and PyTorch's part, when they are replayed in lockstep
(torch_lockstep.py) from the same weights on the same batches and noise.

    garla critic-audit --run RUN --export-pool 200000 --offline-updates 100 --lockstep \
        --lockstep-dense 100 --out DIR
    python3 lockstep_divergence.py DIR [--threshold 1e-6]

Replays the updates in PyTorch float64 (the reference with the least rounding) and, after
every update garla wrote parameters for, prints per network (actor, qf1, qf2) the largest
difference of garla's float32 parameters from it. Where consecutive updates were written
(`--lockstep-dense`), it also compares the two implementations' steps of that update, and at
the first updates where a network's step differs by more than the threshold (up to five per
network) it names the element, its gradient in float64 and the smallest |pre-activation| of
its hidden unit over the update's batch. Either is a rounding event, not a different update:
a gradient near Adam's ε (1e-8) makes the step m / (√v + ε) sensitive to the gradient's last
bits, and a pre-activation at float32's rounding scale sends one row down the other branch of
a ReLU.
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).parent))
import torch_lockstep as L  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("export")
    ap.add_argument("--threshold", type=float, default=1e-7)
    args = ap.parse_args()
    trace = L.Trace(args.export)
    meta = trace.meta
    td3, tensors = meta["td3"], meta["tensors"]
    od, ad = trace.od, trace.ad
    r64 = L.Replay(tensors, trace.params(0), od, ad, td3, torch.float64)
    # garla's layout: (tensor, member) per network; the critics' tensors hold both members.
    nets = {"actor": [(t, None) for t in tensors if t["name"].startswith("actor.")],
            "qf1": [(t, 0) for t in tensors if t["name"].startswith("qf.")],
            "qf2": [(t, 1) for t in tensors if t["name"].startswith("qf.")]}
    first = {}
    rows_out = []
    previous = (0, trace.params(0).astype(np.float64), r64.garla_layout(tensors))
    for step in range(1, max(meta["snapshots"]) + 1):
        parts = [p.double() for p in trace.batch(step)]
        x = torch.cat([parts[0], parts[1]], 1)
        with torch.no_grad():
            pre = {}
            for name, q in (("qf1", r64.qf1), ("qf2", r64.qf2)):
                h1 = q.fc1(x)
                pre[name] = {"w1": h1, "w2": q.fc2(F.relu(h1))}
            a1 = r64.actor.fc1(parts[0])
            pre["actor"] = {"w1": a1, "w2": r64.actor.fc2(F.relu(a1))}
        r64.update(step, *parts)
        if step not in meta["snapshots"]:
            continue
        garla = trace.params(step).astype(np.float64)
        ours = r64.garla_layout(tensors)
        consecutive = previous[0] == step - 1
        row = {"update": step}
        for name, entries in nets.items():
            worst_step = (0.0, None, None)
            row[name] = 0.0
            for t, member in entries:
                sl = slice(t["offset"], t["offset"] + int(np.prod(t["shape"])))
                pick = (lambda a: a) if member is None else (lambda a: a[member])
                d = pick(np.abs(garla[sl] - ours[sl]).reshape(t["shape"]))
                row[name] = max(row[name], float(d.max()))
                if consecutive:
                    step_d = pick(np.abs((garla[sl] - previous[1][sl]) - (ours[sl] - previous[2][sl]))
                                  .reshape(t["shape"]))
                    if step_d.max() > worst_step[0]:
                        worst_step = (float(step_d.max()), t["name"],
                                      np.unravel_index(int(step_d.argmax()), step_d.shape))
            if worst_step[0] > args.threshold and len(first.setdefault(name, [])) < 5:
                tensor, (r, c) = worst_step[1], worst_step[2]
                field = tensor.split(".")[1]
                report = {"update": step, "tensor": tensor, "row": int(r), "column": int(c),
                          "step_difference": worst_step[0]}
                member = {"qf1": 0, "qf2": 1}.get(name)
                param = next(p for p, m in r64.layers()[tensor] if m == member)
                grad = param.grad[c, r] if param.ndim == 2 else param.grad[c]
                report["grad_float64"] = float(grad)
                if field in ("w1", "w2"):
                    z = pre[name][field][:, c]
                    report |= {"hidden_layer": int(field[1]), "unit": int(c),
                               "min_abs_preactivation": float(z.abs().min()),
                               "rows_active": int((z > 0).sum())}
                first[name].append(report)
        previous = (step, garla, ours)
        rows_out.append(row)
    print(json.dumps({"threshold": args.threshold, "per_update": rows_out, "step_differences": first}, indent=1))


if __name__ == "__main__":
    main()
