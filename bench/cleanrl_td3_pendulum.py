#!/usr/bin/env python3
"""Compact re-creation of CleanRL's td3_continuous_action.py on Pendulum-v1.

This is the PyTorch/CleanRL throughput reference for crest-rl's TD3 loop. It is
not part of the test suite.

It follows CleanRL's cleanrl/td3_continuous_action.py (vwxyzjn/cleanrl) training
loop step for step, with the same hyperparameters:
  single env, actor and two critics 256-256 (ReLU), batch 256, Adam lr 3e-4
  (one optimizer for qf1+qf2, one for the actor), gamma 0.99, tau 0.005,
  policy_noise 0.2, noise_clip 0.5, exploration_noise 0.1, policy_frequency 2,
  actor with registered action_scale / action_bias buffers, uniform random
  actions (action_space.sample()) before learning_starts, training on every
  step with global_step > learning_starts, target updates done the CleanRL way
  (param.data.copy_(tau*p + (1-tau)*tp)) on every delayed actor update.

Differences from CleanRL (for a pure throughput comparison):
  * No tensorboard / wandb / tyro / SB3 dependency; no logging.
  * CleanRL's SB3 ReplayBuffer is replaced by preallocated numpy arrays
    (obs, next_obs, actions, rewards, dones as float32), sampled with
    np.random.randint(0, size, batch) and converted with torch.as_tensor,
    which is what SB3's ReplayBuffer does (minus its per-env index).
  * CleanRL wraps the env in a 1-env SyncVectorEnv and relies on gymnasium
    0.29's `final_observation` info. Here one `gym.make` env (with
    RecordEpisodeStatistics) is stepped directly and reset by hand when an
    episode ends, storing the true final next_obs and done = terminated (as
    CleanRL does with handle_timeout_termination=False). For one env this is
    equivalent, and works with gymnasium 1.x.
  * Buffer capacity is min(--buffer-size (1e6, CleanRL's default), total
    timesteps), so no memory is allocated that is never used.
  * Runs on CPU with torch.set_num_threads(--threads).

Output: one JSON line
  {"steps_per_s": total_timesteps / total wall time,
   "train_steps_per_s": steps after learning_starts / wall time of that part, ...}

Usage:
  python bench/cleanrl_td3_pendulum.py --total-timesteps 6000 --learning-starts 1000 --threads 1 --seed 1
"""

import argparse
import json
import random
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import torch.optim as optim


class QNetwork(nn.Module):
    def __init__(self, obs_dim, act_dim):
        super().__init__()
        self.fc1 = nn.Linear(obs_dim + act_dim, 256)
        self.fc2 = nn.Linear(256, 256)
        self.fc3 = nn.Linear(256, 1)

    def forward(self, x, a):
        x = torch.cat([x, a], 1)
        x = F.relu(self.fc1(x))
        x = F.relu(self.fc2(x))
        return self.fc3(x)


class Actor(nn.Module):
    def __init__(self, obs_dim, act_dim, low, high):
        super().__init__()
        self.fc1 = nn.Linear(obs_dim, 256)
        self.fc2 = nn.Linear(256, 256)
        self.fc_mu = nn.Linear(256, act_dim)
        self.register_buffer("action_scale", torch.tensor((high - low) / 2.0, dtype=torch.float32))
        self.register_buffer("action_bias", torch.tensor((high + low) / 2.0, dtype=torch.float32))

    def forward(self, x):
        x = F.relu(self.fc1(x))
        x = F.relu(self.fc2(x))
        x = torch.tanh(self.fc_mu(x))
        return x * self.action_scale + self.action_bias


class ReplayBuffer:
    """Preallocated numpy replay buffer (shape (capacity, dim), float32)."""

    def __init__(self, capacity, obs_dim, act_dim):
        self.capacity = capacity
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.actions = np.zeros((capacity, act_dim), dtype=np.float32)
        self.rewards = np.zeros((capacity, 1), dtype=np.float32)
        self.dones = np.zeros((capacity, 1), dtype=np.float32)
        self.pos = 0
        self.full = False

    def add(self, obs, next_obs, action, reward, done):
        self.obs[self.pos] = obs
        self.next_obs[self.pos] = next_obs
        self.actions[self.pos] = action
        self.rewards[self.pos] = reward
        self.dones[self.pos] = done
        self.pos += 1
        if self.pos == self.capacity:
            self.full, self.pos = True, 0

    def sample(self, batch_size):
        upper = self.capacity if self.full else self.pos
        idx = np.random.randint(0, upper, size=batch_size)
        t = torch.as_tensor
        return (t(self.obs[idx]), t(self.actions[idx]), t(self.next_obs[idx]),
                t(self.dones[idx]), t(self.rewards[idx]))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--total-timesteps", type=int, default=6000)
    p.add_argument("--learning-starts", type=int, default=1000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--env-id", default="Pendulum-v1")
    p.add_argument("--buffer-size", type=int, default=int(1e6))
    args = p.parse_args()

    learning_rate, gamma, tau, batch_size = 3e-4, 0.99, 0.005, 256
    policy_noise, exploration_noise, noise_clip, policy_frequency = 0.2, 0.1, 0.5, 2

    torch.set_num_threads(args.threads)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    device = torch.device("cpu")

    env = gym.wrappers.RecordEpisodeStatistics(gym.make(args.env_id))
    env.action_space.seed(args.seed)
    assert isinstance(env.action_space, gym.spaces.Box)
    obs_dim = int(np.prod(env.observation_space.shape))
    act_dim = int(np.prod(env.action_space.shape))
    low, high = env.action_space.low, env.action_space.high

    actor = Actor(obs_dim, act_dim, low, high).to(device)
    qf1 = QNetwork(obs_dim, act_dim).to(device)
    qf2 = QNetwork(obs_dim, act_dim).to(device)
    qf1_target = QNetwork(obs_dim, act_dim).to(device)
    qf2_target = QNetwork(obs_dim, act_dim).to(device)
    target_actor = Actor(obs_dim, act_dim, low, high).to(device)
    target_actor.load_state_dict(actor.state_dict())
    qf1_target.load_state_dict(qf1.state_dict())
    qf2_target.load_state_dict(qf2.state_dict())
    q_optimizer = optim.Adam(list(qf1.parameters()) + list(qf2.parameters()), lr=learning_rate)
    actor_optimizer = optim.Adam(list(actor.parameters()), lr=learning_rate)

    rb = ReplayBuffer(min(args.buffer_size, args.total_timesteps), obs_dim, act_dim)
    episodes, returns = 0, []

    start_time = time.perf_counter()
    train_start = None
    obs, _ = env.reset(seed=args.seed)
    for global_step in range(args.total_timesteps):
        if global_step == args.learning_starts:
            train_start = time.perf_counter()
        if global_step < args.learning_starts:
            actions = env.action_space.sample()
        else:
            with torch.no_grad():
                actions = actor(torch.Tensor(obs).unsqueeze(0))
                actions += torch.normal(0, actor.action_scale * exploration_noise)
                actions = actions.cpu().numpy()[0].clip(low, high)

        next_obs, reward, terminated, truncated, info = env.step(actions)
        rb.add(obs, next_obs, actions, reward, float(terminated))
        if terminated or truncated:
            episodes += 1
            returns.append(float(info["episode"]["r"]))
            obs, _ = env.reset()
        else:
            obs = next_obs

        if global_step > args.learning_starts:
            b_obs, b_actions, b_next_obs, b_dones, b_rewards = rb.sample(batch_size)
            with torch.no_grad():
                clipped_noise = (torch.randn_like(b_actions) * policy_noise).clamp(
                    -noise_clip, noise_clip) * target_actor.action_scale
                next_state_actions = (target_actor(b_next_obs) + clipped_noise).clamp(
                    float(low[0]), float(high[0]))
                qf1_next_target = qf1_target(b_next_obs, next_state_actions)
                qf2_next_target = qf2_target(b_next_obs, next_state_actions)
                min_qf_next_target = torch.min(qf1_next_target, qf2_next_target)
                next_q_value = b_rewards.flatten() + (1 - b_dones.flatten()) * gamma * min_qf_next_target.view(-1)

            qf1_a_values = qf1(b_obs, b_actions).view(-1)
            qf2_a_values = qf2(b_obs, b_actions).view(-1)
            qf1_loss = F.mse_loss(qf1_a_values, next_q_value)
            qf2_loss = F.mse_loss(qf2_a_values, next_q_value)
            qf_loss = qf1_loss + qf2_loss
            q_optimizer.zero_grad()
            qf_loss.backward()
            q_optimizer.step()

            if global_step % policy_frequency == 0:
                actor_loss = -qf1(b_obs, actor(b_obs)).mean()
                actor_optimizer.zero_grad()
                actor_loss.backward()
                actor_optimizer.step()
                for param, target_param in zip(actor.parameters(), target_actor.parameters()):
                    target_param.data.copy_(tau * param.data + (1 - tau) * target_param.data)
                for param, target_param in zip(qf1.parameters(), qf1_target.parameters()):
                    target_param.data.copy_(tau * param.data + (1 - tau) * target_param.data)
                for param, target_param in zip(qf2.parameters(), qf2_target.parameters()):
                    target_param.data.copy_(tau * param.data + (1 - tau) * target_param.data)

    end = time.perf_counter()
    total = end - start_time
    out = {
        "steps_per_s": round(args.total_timesteps / total, 2),
        "train_steps_per_s": (round((args.total_timesteps - args.learning_starts) / (end - train_start), 2)
                              if train_start is not None else None),
        "total_timesteps": args.total_timesteps,
        "learning_starts": args.learning_starts,
        "threads": args.threads,
        "seed": args.seed,
        "wall_s": round(total, 3),
        "episodes": episodes,
        "last_episode_return": returns[-1] if returns else None,
        "torch": torch.__version__,
        "gymnasium": gym.__version__,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
