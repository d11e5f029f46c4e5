#!/usr/bin/env python3
"""Issue 26, item 5's cross-check: a TD3 written independently of garla's (PyTorch, CleanRL's
td3_continuous_action.py update and initialisation) trained on the transitions of a garla
run's replay buffer, its critics then set beside garla's on the same states.

    garla critic-audit --run RUN --export-pool 200000 [--offline-updates N] --out DIR
    python3 torch_crosscheck.py DIR RUN/config.toml [--updates N] [--seed S] [--threads T]

With --offline-updates, garla's own TD3 is also trained offline on the same pool (from the
run's seed) and its critics on the same states are reported beside the PyTorch ones
("garla_offline"): the same regime for both implementations.

`DIR/pool.f32` holds transitions sampled as garla's learner samples them (HER relabelling
included): the PyTorch TD3 draws its batches uniformly from that pool, as many updates as the
run made (`DIR/audit.json`), with the run's [learner.td3] settings. Unlike the run it trains
offline, on the final buffer's data from the first update on. `DIR/eval.f32` holds every
transition of the run's newest stored episodes with the return it earned and garla's
critics. Prints one JSON object: for each TD3, the share of those states valued below 0, the
mean min(Q1, Q2) of successful episodes' transitions by steps to the end beside the returns,
and the twin critics' gap in the TD target on pool batches.
"""
import argparse
import json
import tomllib
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F


class QNetwork(nn.Module):
    def __init__(self, obs_dim, action_dim, hidden):
        super().__init__()
        self.fc1 = nn.Linear(obs_dim + action_dim, hidden[0])
        self.fc2 = nn.Linear(hidden[0], hidden[1])
        self.fc3 = nn.Linear(hidden[1], 1)

    def forward(self, x, a):
        x = torch.cat([x, a], 1)
        return self.fc3(F.relu(self.fc2(F.relu(self.fc1(x)))))


class Actor(nn.Module):
    def __init__(self, obs_dim, action_dim, hidden):
        super().__init__()
        self.fc1 = nn.Linear(obs_dim, hidden[0])
        self.fc2 = nn.Linear(hidden[0], hidden[1])
        self.fc_mu = nn.Linear(hidden[1], action_dim)

    def forward(self, x):
        return torch.tanh(self.fc_mu(F.relu(self.fc2(F.relu(self.fc1(x))))))


BUCKETS = [(1, 1), (2, 5), (6, 20), (21, 10_000)]


def summary(q1, q2, steps, returns):
    q = np.minimum(q1, q2)
    success = returns > 0
    out = {"share_below_zero": float((q < 0).mean()), "by_steps_to_end": []}
    for lo, hi in BUCKETS:
        m = success & (steps >= lo) & (steps <= hi)
        if m.any():
            out["by_steps_to_end"].append({
                "steps": f"{lo}-{hi}" if hi < 10_000 else f"{lo}+",
                "transitions": int(m.sum()),
                "q_min": float(q[m].mean()),
                "return": float(returns[m].mean()),
            })
    failure = ~success
    out["failures_q_min"] = float(q[failure].mean()) if failure.any() else None
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("export")
    ap.add_argument("config")
    ap.add_argument("--updates", type=int)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    export = Path(args.export)
    info = json.loads((export / "export.json").read_text())
    audit = json.loads((export / "audit.json").read_text())
    td3 = tomllib.loads(Path(args.config).read_text())["learner"]["td3"]
    od, ad = info["obs_width"], info["action_width"]
    pool = np.fromfile(export / "pool.f32", dtype="<f4").reshape(info["pool_rows"], 2 * od + ad + 2)
    evals = np.fromfile(export / "eval.f32", dtype="<f4").reshape(info["eval_rows"], od + ad + 4)
    pool = torch.from_numpy(pool)
    obs, act = pool[:, :od], pool[:, od:od + ad]
    rew, nxt, term = pool[:, od + ad], pool[:, od + ad + 1:2 * od + ad + 1], pool[:, -1]

    hidden = td3["hidden"]
    gamma, tau, b = td3["gamma"], td3["tau"], td3["batch_size"]
    policy_noise, noise_clip, delay = td3["policy_noise"], td3["noise_clip"], td3["policy_delay"]
    actor, actor_target = Actor(od, ad, hidden), Actor(od, ad, hidden)
    qf1, qf2 = QNetwork(od, ad, hidden), QNetwork(od, ad, hidden)
    qf1_target, qf2_target = QNetwork(od, ad, hidden), QNetwork(od, ad, hidden)
    actor_target.load_state_dict(actor.state_dict())
    qf1_target.load_state_dict(qf1.state_dict())
    qf2_target.load_state_dict(qf2.state_dict())
    q_optimizer = torch.optim.Adam(list(qf1.parameters()) + list(qf2.parameters()), lr=td3["critic_lr"])
    actor_optimizer = torch.optim.Adam(actor.parameters(), lr=td3["actor_lr"])

    def target_parts(i):
        with torch.no_grad():
            noise = (torch.randn(len(i), ad) * policy_noise).clamp(-noise_clip, noise_clip)
            a2 = (actor_target(nxt[i]) + noise).clamp(-1, 1)
            t1, t2 = qf1_target(nxt[i], a2).view(-1), qf2_target(nxt[i], a2).view(-1)
        return t1, t2

    updates = args.updates or audit["updates"]
    for step in range(1, updates + 1):
        i = torch.from_numpy(rng.integers(0, len(pool), size=b))
        t1, t2 = target_parts(i)
        # CRUCIAL: clipped double Q, and no bootstrap past a terminal transition.
        y = rew[i] + (1 - term[i]) * gamma * torch.min(t1, t2)
        qf_loss = F.mse_loss(qf1(obs[i], act[i]).view(-1), y) + F.mse_loss(qf2(obs[i], act[i]).view(-1), y)
        q_optimizer.zero_grad()
        qf_loss.backward()
        q_optimizer.step()
        if step % delay == 0:
            actor_loss = -qf1(obs[i], actor(obs[i])).mean()
            actor_optimizer.zero_grad()
            actor_loss.backward()
            actor_optimizer.step()
            with torch.no_grad():
                for net, target in ((actor, actor_target), (qf1, qf1_target), (qf2, qf2_target)):
                    for p, tp in zip(net.parameters(), target.parameters()):
                        tp.mul_(1 - tau).add_(tau * p)

    gaps = []
    for _ in range(40):
        i = torch.from_numpy(rng.integers(0, len(pool), size=b))
        t1, t2 = target_parts(i)
        live = term[i] < 0.5
        gaps.append(float((gamma * ((t1 + t2) / 2 - torch.min(t1, t2)))[live].mean()))
    states = torch.from_numpy(evals[:, :od].copy())
    actions = torch.from_numpy(evals[:, od:od + ad].copy())
    steps, returns = evals[:, od + ad], evals[:, od + ad + 1]
    with torch.no_grad():
        p1, p2 = qf1(states, actions).view(-1).numpy(), qf2(states, actions).view(-1).numpy()
    report = {
        "updates": updates,
        "pool_rows": info["pool_rows"],
        "eval_rows": info["eval_rows"],
        "garla": summary(evals[:, -2], evals[:, -1], steps, returns)
        | {"twin_gap_in_target": audit["targets"]["clipped_double_q_gap"]},
        "pytorch": summary(p1, p2, steps, returns) | {"twin_gap_in_target": float(np.mean(gaps))},
    }
    offline = export / "eval-offline.f32"
    if offline.exists():
        # garla's TD3 trained the same way (`garla critic-audit --offline-updates N`).
        q = np.fromfile(offline, dtype="<f4").reshape(info["eval_rows"], 2)
        report["garla_offline"] = summary(q[:, 0], q[:, 1], steps, returns)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
