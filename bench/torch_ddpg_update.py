#!/usr/bin/env python3
"""Time one DDPG update step in PyTorch (CPU, float32).

This is the PyTorch reference for crest-rl's DDPG update benchmark. It is not
part of the test suite.

Networks:
  actor  : obs(259) -> H -> H -> act(2), ReLU hidden layers, tanh output
  critic : obs+act(261) -> H -> H -> 1, ReLU hidden layers
  actor_t / critic_t : copy.deepcopy of the above
  Adam, lr 1e-4, for both actor and critic.

One update (this is what is timed):
  with no_grad: next_a = actor_t(next_obs)
                y = r + 0.99 * (1 - d) * critic_t(next_obs, next_a)
  critic_loss = MSE(critic(obs, a), y); zero_grad / backward / step
  actor_loss  = -critic(obs, actor(obs)).mean(); zero_grad / backward / step
  Polyak averaging, tau = 0.005, on both targets (torch._foreach_mul_/_add_)

A single random batch is made once before timing (obs/next_obs ~ N(0,1),
actions ~ U[-1,1], rewards ~ N(0,1), done flags ~ Bernoulli(0.05)), so the
time covers only the update, not data generation. 20 warm-up updates, then
300 timed updates; prints the median microseconds per update.

Usage:
  python bench/torch_ddpg_update.py --hidden 256 --batch 256 --threads 1 [--json]
"""

import argparse
import copy
import json
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


class Actor(nn.Module):
    def __init__(self, obs, act, hidden):
        super().__init__()
        self.fc1 = nn.Linear(obs, hidden)
        self.fc2 = nn.Linear(hidden, hidden)
        self.fc3 = nn.Linear(hidden, act)

    def forward(self, x):
        x = F.relu(self.fc1(x))
        x = F.relu(self.fc2(x))
        return torch.tanh(self.fc3(x))


class Critic(nn.Module):
    def __init__(self, obs, act, hidden):
        super().__init__()
        self.fc1 = nn.Linear(obs + act, hidden)
        self.fc2 = nn.Linear(hidden, hidden)
        self.fc3 = nn.Linear(hidden, 1)

    def forward(self, x, a):
        x = torch.cat([x, a], 1)
        x = F.relu(self.fc1(x))
        x = F.relu(self.fc2(x))
        return self.fc3(x)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    p.add_argument("--obs", type=int, default=259)
    p.add_argument("--act", type=int, default=2)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--iters", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON line")
    args = p.parse_args()

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    torch.set_default_dtype(torch.float32)

    gamma, tau, lr = 0.99, 0.005, 1e-4
    actor = Actor(args.obs, args.act, args.hidden)
    critic = Critic(args.obs, args.act, args.hidden)
    actor_t = copy.deepcopy(actor)
    critic_t = copy.deepcopy(critic)
    for m in (actor_t, critic_t):
        for q in m.parameters():
            q.requires_grad_(False)
    actor_opt = torch.optim.Adam(actor.parameters(), lr=lr)
    critic_opt = torch.optim.Adam(critic.parameters(), lr=lr)

    B = args.batch
    obs = torch.randn(B, args.obs)
    next_obs = torch.randn(B, args.obs)
    a = torch.rand(B, args.act) * 2.0 - 1.0
    r = torch.randn(B, 1)
    d = (torch.rand(B, 1) < 0.05).float()

    online = list(actor.parameters()) + list(critic.parameters())
    target = list(actor_t.parameters()) + list(critic_t.parameters())

    def update():
        with torch.no_grad():
            next_a = actor_t(next_obs)
            y = r + gamma * (1.0 - d) * critic_t(next_obs, next_a)
        critic_loss = F.mse_loss(critic(obs, a), y)
        critic_opt.zero_grad()
        critic_loss.backward()
        critic_opt.step()

        actor_loss = -critic(obs, actor(obs)).mean()
        actor_opt.zero_grad()
        actor_loss.backward()
        actor_opt.step()

        with torch.no_grad():
            torch._foreach_mul_(target, 1.0 - tau)
            torch._foreach_add_(target, online, alpha=tau)

    for _ in range(args.warmup):
        update()
    times = []
    for _ in range(args.iters):
        t0 = time.perf_counter_ns()
        update()
        times.append((time.perf_counter_ns() - t0) / 1e3)
    med = statistics.median(times)

    if args.json:
        print(json.dumps({"median_us": round(med, 2), "hidden": args.hidden,
                          "batch": B, "threads": args.threads}))
    else:
        print(f"DDPG update obs={args.obs} act={args.act} hidden={args.hidden} "
              f"batch={B} threads={args.threads}: median {med:.1f} us "
              f"(min {min(times):.1f}, max {max(times):.1f}) over {args.iters} updates "
              f"[torch {torch.__version__}]")


if __name__ == "__main__":
    main()
