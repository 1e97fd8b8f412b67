"""A CleanRL-style single-file TD3 (after CleanRL's td3_continuous_action.py) whose only
crest-rl-specific line is the env id: `crest_rl/MetaDrive-Tut-Hard-v0`.

    python examples/python/cleanrl_td3.py --total-timesteps 100000 --seed 0
"""

import argparse
import random
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

import crest_rl  # noqa: F401 (registers the crest_rl/ ids)


def parse_args():
    p = argparse.ArgumentParser()
    p.add_argument("--env-id", default="crest_rl/MetaDrive-Tut-Hard-v0")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--total-timesteps", type=int, default=100_000)
    p.add_argument("--learning-rate", type=float, default=3e-4)
    p.add_argument("--buffer-size", type=int, default=1_000_000)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--tau", type=float, default=0.005)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--policy-noise", type=float, default=0.2)
    p.add_argument("--exploration-noise", type=float, default=0.1)
    p.add_argument("--learning-starts", type=int, default=25_000)
    p.add_argument("--policy-frequency", type=int, default=2)
    p.add_argument("--noise-clip", type=float, default=0.5)
    return p.parse_args()


class QNetwork(nn.Module):
    def __init__(self, env):
        super().__init__()
        d = env.observation_space.shape[0] + env.action_space.shape[0]
        self.fc1, self.fc2, self.fc3 = nn.Linear(d, 256), nn.Linear(256, 256), nn.Linear(256, 1)

    def forward(self, x, a):
        x = F.relu(self.fc1(torch.cat([x, a], 1)))
        return self.fc3(F.relu(self.fc2(x)))


class Actor(nn.Module):
    def __init__(self, env):
        super().__init__()
        self.fc1 = nn.Linear(env.observation_space.shape[0], 256)
        self.fc2 = nn.Linear(256, 256)
        self.fc_mu = nn.Linear(256, env.action_space.shape[0])
        high, low = env.action_space.high, env.action_space.low
        self.register_buffer("action_scale", torch.tensor((high - low) / 2.0, dtype=torch.float32))
        self.register_buffer("action_bias", torch.tensor((high + low) / 2.0, dtype=torch.float32))

    def forward(self, x):
        x = F.relu(self.fc2(F.relu(self.fc1(x))))
        return torch.tanh(self.fc_mu(x)) * self.action_scale + self.action_bias


def main():
    args = parse_args()
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = True
    env = gym.wrappers.RecordEpisodeStatistics(gym.make(args.env_id))
    env.action_space.seed(args.seed)
    # One env stepped by hand (Gymnasium 1.0's vector envs autoreset on the next step).

    actor, qf1, qf2 = Actor(env), QNetwork(env), QNetwork(env)
    qf1_target, qf2_target, target_actor = QNetwork(env), QNetwork(env), Actor(env)
    target_actor.load_state_dict(actor.state_dict())
    qf1_target.load_state_dict(qf1.state_dict())
    qf2_target.load_state_dict(qf2.state_dict())
    q_optimizer = torch.optim.Adam(list(qf1.parameters()) + list(qf2.parameters()), lr=args.learning_rate)
    actor_optimizer = torch.optim.Adam(list(actor.parameters()), lr=args.learning_rate)

    d, k = env.observation_space.shape[0], env.action_space.shape[0]
    n = min(args.buffer_size, args.total_timesteps)
    rb_obs, rb_next = np.zeros((n, d), np.float32), np.zeros((n, d), np.float32)
    rb_act, rb_rew, rb_done = np.zeros((n, k), np.float32), np.zeros(n, np.float32), np.zeros(n, np.float32)
    start, successes = time.time(), []
    # A driving env's seed names a scenario (MetaDrive's rule): count from its first one.
    obs, _ = env.reset(seed=(env.unwrapped.scenario_range or (0, 0))[0] + args.seed)
    for step in range(args.total_timesteps):
        if step < args.learning_starts:
            action = env.action_space.sample()
        else:
            with torch.no_grad():
                action = actor(torch.Tensor(obs[None]))[0]
                action += torch.normal(0, actor.action_scale * args.exploration_noise)
                action = action.numpy().clip(env.action_space.low, env.action_space.high)
        next_obs, reward, terminated, truncated, info = env.step(action)
        i = step % n
        # The next observation of a finished episode is its last one: stored before the reset.
        rb_obs[i], rb_next[i], rb_act[i], rb_rew[i], rb_done[i] = obs, next_obs, action, reward, terminated
        obs = next_obs
        if terminated or truncated:
            successes.append(float(info.get("arrive_dest", False)))
            print(f"global_step={step}, episodic_return={float(info['episode']['r']):.1f}, success(100)={np.mean(successes[-100:]):.2f}")
            obs, _ = env.reset()

        if step > args.learning_starts:
            b = np.random.randint(0, min(step + 1, n), args.batch_size)
            o, a, r = torch.tensor(rb_obs[b]), torch.tensor(rb_act[b]), torch.tensor(rb_rew[b])
            o2, dn = torch.tensor(rb_next[b]), torch.tensor(rb_done[b])
            with torch.no_grad():
                clipped_noise = (torch.randn_like(a) * args.policy_noise).clamp(-args.noise_clip, args.noise_clip) * target_actor.action_scale
                next_a = (target_actor(o2) + clipped_noise).clamp(env.action_space.low[0], env.action_space.high[0])
                min_q = torch.min(qf1_target(o2, next_a), qf2_target(o2, next_a))
                next_q = r + (1 - dn) * args.gamma * min_q.view(-1)
            qf_loss = F.mse_loss(qf1(o, a).view(-1), next_q) + F.mse_loss(qf2(o, a).view(-1), next_q)
            q_optimizer.zero_grad()
            qf_loss.backward()
            q_optimizer.step()
            if step % args.policy_frequency == 0:
                actor_loss = -qf1(o, actor(o)).mean()
                actor_optimizer.zero_grad()
                actor_loss.backward()
                actor_optimizer.step()
                for net, target in ((actor, target_actor), (qf1, qf1_target), (qf2, qf2_target)):
                    for p, tp in zip(net.parameters(), target.parameters()):
                        tp.data.copy_(args.tau * p.data + (1 - args.tau) * tp.data)
    print(f"done: {args.total_timesteps} steps in {time.time() - start:.0f} s, final success(100) {np.mean(successes[-100:]) if successes else float('nan'):.2f}")
    env.close()


if __name__ == "__main__":
    main()
