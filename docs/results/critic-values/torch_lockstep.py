#!/usr/bin/env python3
"""Issue 26, item 5 (and issue 30, item 3): garla's TD3 update against PyTorch's, replayed in
lockstep from the same weights on the same batches with the same smoothing noise.

    garla critic-audit --run RUN --export-pool 200000 --offline-updates N --lockstep --out DIR
    python3 torch_lockstep.py DIR [--threads T] [--updates N]

`DIR/lockstep/` (written by garla) holds garla's initial weights, every update's batch (rows
of `DIR/pool.f32`) and noise, its losses and parameter snapshots. This script loads the
initial weights into CleanRL's TD3 (td3_continuous_action.py: two QNetworks, an Actor, Adam,
the clipped double-Q target, the delayed actor and Polyak updates) and replays the same
updates twice: in float32, as garla computes, and in float64, as a reference whose only
difference from float32 is rounding. It prints one JSON object:

- for each snapshot, the largest difference of any parameter between garla and PyTorch
  float32, and between PyTorch float32 and float64 (rounding alone); with --permute-rows
  also a third replay, float32 with every batch's rows in another order (the same sums,
  added in another order: how far rounding order alone takes one PyTorch from another);
- the losses' largest relative difference over windows of updates;
- the three trainings' critics on the eval states (`DIR/eval.f32`): the share of min(Q1, Q2)
  below 0 and the largest difference.

If garla's update is PyTorch's, garla − PyTorch32 is of the size of PyTorch32 − PyTorch64.
"""
import argparse
import json
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F


# CleanRL's networks, as the cross-check trains them.
from torch_crosscheck import Actor, QNetwork  # noqa: E402


def load(path, dtype="<f4"):
    return np.fromfile(path, dtype=dtype)


class Trace:
    """What garla wrote into DIR and DIR/lockstep/: the pool, every update's rows and noise,
    the losses and the parameter snapshots."""

    def __init__(self, export):
        self.export = Path(export)
        self.lock = self.export / "lockstep"
        self.info = json.loads((self.export / "export.json").read_text())
        self.meta = json.loads((self.lock / "params.json").read_text())
        self.od, self.ad = self.info["obs_width"], self.info["action_width"]
        self.b = self.meta["td3"]["batch_size"]
        od, ad, b = self.od, self.ad, self.b
        self.pool = torch.from_numpy(load(self.export / "pool.f32").reshape(self.info["pool_rows"], 2 * od + ad + 2))
        self.indices = torch.from_numpy(load(self.lock / "indices.u32", "<u4").astype(np.int64).reshape(-1, b))
        self.noise = torch.from_numpy(load(self.lock / "noise.f32").reshape(-1, b, ad))

    def params(self, update):
        """garla's parameters after `update` updates (0: the initialisation)."""
        return load(self.lock / f"params-{update}.f32")

    def batch(self, step):
        """Update `step`'s (obs, action, reward, next obs, terminated, smoothing noise)."""
        od, ad = self.od, self.ad
        rows = self.pool[self.indices[step - 1]]
        return (rows[:, :od], rows[:, od:od + ad], rows[:, od + ad], rows[:, od + ad + 1:2 * od + ad + 1],
                rows[:, -1], self.noise[step - 1])


class Replay:
    """CleanRL's TD3 started from garla's weights, in one float type."""

    def __init__(self, tensors, flat, od, ad, td3, dtype):
        self.dtype = dtype
        hidden = td3["hidden"]
        self.actor, self.actor_target = Actor(od, ad, hidden), Actor(od, ad, hidden)
        self.qf1, self.qf2 = QNetwork(od, ad, hidden), QNetwork(od, ad, hidden)
        self.qf1_target, self.qf2_target = QNetwork(od, ad, hidden), QNetwork(od, ad, hidden)
        for net in self.nets():
            net.to(dtype)
        self.set_from(tensors, flat)
        self.q_optimizer = torch.optim.Adam(
            list(self.qf1.parameters()) + list(self.qf2.parameters()), lr=td3["critic_lr"], eps=1e-8)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=td3["actor_lr"], eps=1e-8)
        self.td3 = td3

    def nets(self):
        return [self.actor, self.actor_target, self.qf1, self.qf2, self.qf1_target, self.qf2_target]

    def layers(self):
        """garla's tensor name → (PyTorch parameter, member or None, weight or bias)."""
        out = {}
        for prefix, actor, pair in (("actor", self.actor, None), ("actor_target", self.actor_target, None),
                                    ("qf", None, (self.qf1, self.qf2)),
                                    ("qf_target", None, (self.qf1_target, self.qf2_target))):
            for k, name in enumerate(("1", "2", "3")):
                if actor is not None:
                    layer = [actor.fc1, actor.fc2, actor.fc_mu][k]
                    out[f"{prefix}.w{name}"] = [(layer.weight, None)]
                    out[f"{prefix}.b{name}"] = [(layer.bias, None)]
                else:
                    for m, q in enumerate(pair):
                        layer = [q.fc1, q.fc2, q.fc3][k]
                        out.setdefault(f"{prefix}.w{name}", []).append((layer.weight, m))
                        out.setdefault(f"{prefix}.b{name}", []).append((layer.bias, m))
        return out

    def garla_layout(self, tensors):
        """This replay's parameters in garla's file layout, as float64."""
        layers = self.layers()
        parts = []
        for t in tensors:
            values = np.zeros(t["shape"], dtype=np.float64)
            for param, member in layers[t["name"]]:
                p = param.detach().double().numpy()
                # garla: x · w + b, w is [in, out], b is [1, out]; PyTorch: x · Wᵀ + b.
                p = p.T if p.ndim == 2 else p.reshape(1, -1)
                if member is None:
                    values[...] = p
                else:
                    values[member] = p
            parts.append(values.ravel())
        return np.concatenate(parts)

    def set_from(self, tensors, flat):
        layers = self.layers()
        with torch.no_grad():
            for t in tensors:
                n = int(np.prod(t["shape"]))
                values = flat[t["offset"]:t["offset"] + n].reshape(t["shape"])
                for param, member in layers[t["name"]]:
                    v = values if member is None else values[member]
                    v = v.T if param.ndim == 2 else v.reshape(-1)
                    param.copy_(torch.from_numpy(np.ascontiguousarray(v)).to(self.dtype))

    def update(self, step, obs, act, rew, nxt, term, noise):
        td3 = self.td3
        with torch.no_grad():
            next_state_actions = (self.actor_target(nxt) + noise).clamp(-1, 1)
            qf1_next_target = self.qf1_target(nxt, next_state_actions).view(-1)
            qf2_next_target = self.qf2_target(nxt, next_state_actions).view(-1)
            # CRUCIAL: clipped double Q, and no bootstrap past a terminal transition.
            min_qf_next_target = torch.min(qf1_next_target, qf2_next_target)
            next_q_value = rew + (1 - term) * td3["gamma"] * min_qf_next_target
        qf1_loss = F.mse_loss(self.qf1(obs, act).view(-1), next_q_value)
        qf2_loss = F.mse_loss(self.qf2(obs, act).view(-1), next_q_value)
        qf_loss = qf1_loss + qf2_loss
        self.q_optimizer.zero_grad()
        qf_loss.backward()
        self.q_optimizer.step()
        actor_loss = float("nan")
        if step % td3["policy_delay"] == 0:
            loss = -self.qf1(obs, self.actor(obs)).mean()
            self.actor_optimizer.zero_grad()
            loss.backward()
            self.actor_optimizer.step()
            actor_loss = float(loss.detach())
            tau = td3["tau"]
            with torch.no_grad():
                for net, target in ((self.actor, self.actor_target), (self.qf1, self.qf1_target),
                                    (self.qf2, self.qf2_target)):
                    for p, tp in zip(net.parameters(), target.parameters()):
                        tp.copy_(tau * p + (1 - tau) * tp)
        return float(qf_loss.detach()), actor_loss

    def q_min(self, states, actions):
        with torch.no_grad():
            s, a = states.to(self.dtype), actions.to(self.dtype)
            return torch.min(self.qf1(s, a), self.qf2(s, a)).view(-1).double().numpy()


def initialisation(tensors, initial, od, ad, td3):
    """Per online tensor: the largest |value| and the standard deviation of garla's initial
    weights and of a PyTorch default initialisation (torch.manual_seed(0)) of the same nets."""
    torch.manual_seed(0)
    fresh = Replay(tensors, initial, od, ad, td3, torch.float32)
    hidden = td3["hidden"]
    actor, q1, q2 = Actor(od, ad, hidden), QNetwork(od, ad, hidden), QNetwork(od, ad, hidden)
    for net, source in ((fresh.actor, actor), (fresh.actor_target, actor), (fresh.qf1, q1),
                        (fresh.qf2, q2), (fresh.qf1_target, q1), (fresh.qf2_target, q2)):
        net.load_state_dict(source.state_dict())
    theirs = fresh.garla_layout(tensors)
    out = {}
    for t in tensors:
        if "target" in t["name"]:
            continue
        sl = slice(t["offset"], t["offset"] + int(np.prod(t["shape"])))
        out[t["name"]] = {"garla_max_abs": float(np.abs(initial[sl]).max()), "garla_std": float(initial[sl].std()),
                          "pytorch_max_abs": float(np.abs(theirs[sl]).max()), "pytorch_std": float(theirs[sl].std())}
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("export")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--updates", type=int, help="replay only the first N updates")
    ap.add_argument("--init-only", action="store_true",
                    help="only compare garla's initial weights with a PyTorch default initialisation")
    ap.add_argument("--permute-rows", action="store_true",
                    help="also replay in float32 with each batch's rows permuted")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    trace = Trace(args.export)
    export, lock, info, meta = trace.export, trace.lock, trace.info, trace.meta
    td3, tensors = meta["td3"], meta["tensors"]
    od, ad, b = trace.od, trace.ad, trace.b
    losses = load(lock / "losses.f32").reshape(-1, 2)
    updates = min(args.updates or meta["updates"], meta["updates"])
    initial = trace.params(0)
    replays = {"float32": Replay(tensors, initial, od, ad, td3, torch.float32),
               "float64": Replay(tensors, initial, od, ad, td3, torch.float64)}
    if args.permute_rows:
        replays["float32_permuted"] = Replay(tensors, initial, od, ad, td3, torch.float32)
        permutation = torch.from_numpy(np.random.default_rng(0).permutation(b))
    start = replays["float32"].garla_layout(tensors)
    assert np.array_equal(start.astype(np.float32), initial), "garla's weights did not load"
    if args.init_only:
        print(json.dumps(initialisation(tensors, initial, od, ad, td3), indent=1))
        return

    snapshots, loss_windows, torch_losses = [], [], {k: [] for k in replays}
    for step in range(1, updates + 1):
        parts = trace.batch(step)
        for name, replay in replays.items():
            mine = [p[permutation] for p in parts] if name == "float32_permuted" else parts
            torch_losses[name].append(replay.update(step, *(p.to(replay.dtype) for p in mine)))
        if step in meta["snapshots"]:
            garla = trace.params(step).astype(np.float64)
            p32 = replays["float32"].garla_layout(tensors)
            p64 = replays["float64"].garla_layout(tensors)
            snapshots.append({
                "update": step,
                "max_abs_garla_vs_torch32": float(np.abs(garla - p32).max()),
                "max_abs_torch32_vs_torch64": float(np.abs(p32 - p64).max()),
                "max_abs_garla_vs_torch64": float(np.abs(garla - p64).max()),
                "max_abs_moved_from_start": float(np.abs(p64 - start).max()),
            } | ({"max_abs_torch32_permuted_vs_torch64":
                  float(np.abs(replays["float32_permuted"].garla_layout(tensors) - p64).max())}
                 if args.permute_rows else {}))
    ours = losses[:updates]
    t32, t64 = np.array(torch_losses["float32"]), np.array(torch_losses["float64"])
    edges = [0, 1, 10, 100, 1000] + list(range(2000, updates + 1000, 1000))
    for lo, hi in zip(edges, edges[1:]):
        hi = min(hi, updates)
        if lo >= hi:
            continue
        window = slice(lo, hi)
        rel = lambda x, y: float(np.nanmax(np.abs(x[window] - y[window]) / np.maximum(np.abs(y[window]), 1e-12)))
        loss_windows.append({"updates": f"{lo + 1}-{hi}",
                             "critic_garla_vs_torch32": rel(ours[:, 0], t32[:, 0]),
                             "critic_torch32_vs_torch64": rel(t32[:, 0], t64[:, 0])})
    report = {"updates": updates, "snapshots": snapshots, "loss_relative_difference": loss_windows}
    if updates == meta["updates"]:
        evals = np.fromfile(export / "eval.f32", dtype="<f4").reshape(info["eval_rows"], od + ad + 4)
        states = torch.from_numpy(evals[:, :od].copy())
        actions = torch.from_numpy(evals[:, od:od + ad].copy())
        garla_q = np.fromfile(export / "eval-offline.f32", dtype="<f4").reshape(-1, 2).min(axis=1)
        q = {"garla": garla_q.astype(np.float64)} | {f"torch_{k}": r.q_min(states, actions) for k, r in replays.items()}
        report["eval"] = {
            "share_below_zero": {k: float((v < 0).mean()) for k, v in q.items()},
            "mean_q_min": {k: float(v.mean()) for k, v in q.items()},
            "max_abs_garla_vs_torch_float32": float(np.abs(q["garla"] - q["torch_float32"]).max()),
            "max_abs_torch_float32_vs_float64": float(np.abs(q["torch_float32"] - q["torch_float64"]).max()),
        }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
