"""PyTorch reference for `garla bench learner`: one full TD3 update (CleanRL's
td3_continuous_action.py update, twin critics, policy delay 2) at the door's sizes,
timed on the CPU.

    python learner/bench/td3_torch.py --batch 256 --seconds 10 --threads 2 [--ensemble]

Prints one JSON line with `updates_per_s`, like `garla bench learner --json`.
"""

import argparse
import json
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


class QNetwork(nn.Module):
    def __init__(self, obs_dim, action_dim, hidden=256):
        super().__init__()
        self.fc1 = nn.Linear(obs_dim + action_dim, hidden)
        self.fc2 = nn.Linear(hidden, hidden)
        self.fc3 = nn.Linear(hidden, 1)

    def forward(self, x, a):
        x = torch.cat([x, a], 1)
        x = F.relu(self.fc1(x))
        x = F.relu(self.fc2(x))
        return self.fc3(x)


class EnsembleQ(nn.Module):
    """Both critics as one module with stacked weights (batched matmul), like garla's."""

    def __init__(self, obs_dim, action_dim, hidden=256, members=2):
        super().__init__()
        def p(*shape, fan_in):
            b = 1.0 / fan_in**0.5
            return nn.Parameter(torch.empty(*shape).uniform_(-b, b))
        i = obs_dim + action_dim
        self.w1, self.b1 = p(members, i, hidden, fan_in=i), p(members, 1, hidden, fan_in=i)
        self.w2, self.b2 = p(members, hidden, hidden, fan_in=hidden), p(members, 1, hidden, fan_in=hidden)
        self.w3, self.b3 = p(members, hidden, 1, fan_in=hidden), p(members, 1, 1, fan_in=hidden)

    def forward(self, x, a):
        x = torch.cat([x, a], 1).unsqueeze(0).expand(self.w1.shape[0], -1, -1)
        x = F.relu(torch.baddbmm(self.b1, x, self.w1))
        x = F.relu(torch.baddbmm(self.b2, x, self.w2))
        return torch.baddbmm(self.b3, x, self.w3)  # [2, B, 1]


class Actor(nn.Module):
    def __init__(self, obs_dim, action_dim, hidden=256):
        super().__init__()
        self.fc1 = nn.Linear(obs_dim, hidden)
        self.fc2 = nn.Linear(hidden, hidden)
        self.fc_mu = nn.Linear(hidden, action_dim)

    def forward(self, x):
        x = F.relu(self.fc1(x))
        x = F.relu(self.fc2(x))
        return torch.tanh(self.fc_mu(x))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--obs-dim", type=int, default=36)
    ap.add_argument("--action-dim", type=int, default=6)
    ap.add_argument("--ensemble", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    od, ad, b = args.obs_dim, args.action_dim, args.batch
    gamma, tau, policy_noise, noise_clip, policy_delay, lr = 0.99, 0.005, 0.2, 0.5, 2, 3e-5

    actor, actor_target = Actor(od, ad), Actor(od, ad)
    actor_target.load_state_dict(actor.state_dict())
    if args.ensemble:
        qf, qf_target = EnsembleQ(od, ad), EnsembleQ(od, ad)
        qf_target.load_state_dict(qf.state_dict())
        q_params = list(qf.parameters())
    else:
        qf1, qf2, qf1_target, qf2_target = (QNetwork(od, ad) for _ in range(4))
        qf1_target.load_state_dict(qf1.state_dict())
        qf2_target.load_state_dict(qf2.state_dict())
        q_params = list(qf1.parameters()) + list(qf2.parameters())
    q_optimizer = torch.optim.Adam(q_params, lr=lr)
    actor_optimizer = torch.optim.Adam(actor.parameters(), lr=lr)

    batches = [
        dict(
            obs=torch.rand(b, od) * 2 - 1,
            next_obs=torch.rand(b, od) * 2 - 1,
            actions=torch.rand(b, ad) * 2 - 1,
            rewards=(torch.rand(b) > 0.9).float(),
            dones=(torch.rand(b) > 0.9).float(),
        )
        for _ in range(8)
    ]

    def update(step, data):
        with torch.no_grad():
            clipped_noise = (torch.randn_like(data["actions"]) * policy_noise).clamp(-noise_clip, noise_clip)
            next_state_actions = (actor_target(data["next_obs"]) + clipped_noise).clamp(-1, 1)
            if args.ensemble:
                min_qf_next_target = qf_target(data["next_obs"], next_state_actions).min(0).values
            else:
                qf1_next_target = qf1_target(data["next_obs"], next_state_actions)
                qf2_next_target = qf2_target(data["next_obs"], next_state_actions)
                min_qf_next_target = torch.min(qf1_next_target, qf2_next_target)
            next_q_value = data["rewards"] + (1 - data["dones"]) * gamma * min_qf_next_target.view(-1)
        if args.ensemble:
            q = qf(data["obs"], data["actions"]).squeeze(-1)
            qf_loss = ((q - next_q_value.unsqueeze(0)) ** 2).mean() * 2
        else:
            qf1_a_values = qf1(data["obs"], data["actions"]).view(-1)
            qf2_a_values = qf2(data["obs"], data["actions"]).view(-1)
            qf_loss = F.mse_loss(qf1_a_values, next_q_value) + F.mse_loss(qf2_a_values, next_q_value)
        q_optimizer.zero_grad()
        qf_loss.backward()
        q_optimizer.step()
        if step % policy_delay == 0:
            if args.ensemble:
                actor_loss = -qf(data["obs"], actor(data["obs"]))[0].mean()
            else:
                actor_loss = -qf1(data["obs"], actor(data["obs"])).mean()
            actor_optimizer.zero_grad()
            actor_loss.backward()
            actor_optimizer.step()
            with torch.no_grad():
                pairs = [(actor, actor_target)]
                pairs += [(qf, qf_target)] if args.ensemble else [(qf1, qf1_target), (qf2, qf2_target)]
                for net, target in pairs:
                    for param, target_param in zip(net.parameters(), target.parameters()):
                        target_param.data.copy_(tau * param.data + (1 - tau) * target_param.data)

    for i in range(4):
        update(i + 1, batches[i % 8])
    start, n = time.perf_counter(), 0
    while time.perf_counter() - start < args.seconds or n % 2 == 1:
        n += 1
        update(n, batches[n % 8])
    elapsed = time.perf_counter() - start
    print(json.dumps(dict(updates_per_s=n / elapsed, updates=n, seconds=elapsed, obs_dim=od,
                          action_dim=ad, batch=b, backend=f"pytorch {torch.__version__}",
                          threads=args.threads, ensemble=args.ensemble)))


if __name__ == "__main__":
    main()
