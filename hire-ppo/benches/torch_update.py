#!/usr/bin/env python3
"""The PyTorch side of `scripts/bench-vs-torch.sh`: one PPO minibatch update of the same agent
that `cargo run --release -p hire-ppo --example profile_update` times, on one thread.

Agent: MiniGrid encoder (conv 2x2 16, 32, 64 with ReLU, flatten 1024, Linear 512, ReLU) or the
'espeholt' encoder (4 x [conv 3x3 s2 p1, 32, ELU], Linear 512, ReLU), policy head 7, value head 1.
Update: forward, clipped surrogate + clipped value loss + entropy, backward, global-norm clip
0.5, Adam (eps 1e-5). Input values i % 11 as in the Rust example.

Prints one JSON line: {"network", "minibatch", "mean_ms", "best_ms", "reps"}.
"""
import argparse
import json
import time

import torch
import torch.nn as nn


def encoder(name):
    if name == "minigrid":
        return nn.Sequential(
            nn.Conv2d(3, 16, 2), nn.ReLU(), nn.Conv2d(16, 32, 2), nn.ReLU(), nn.Conv2d(32, 64, 2), nn.ReLU(),
            nn.Flatten(), nn.Linear(1024, 512), nn.ReLU())
    layers, c = [], 3
    for _ in range(4):
        layers += [nn.Conv2d(c, 32, 3, stride=2, padding=1), nn.ELU()]
        c = 32
    return nn.Sequential(*layers, nn.Flatten(), nn.Linear(32, 512), nn.ReLU())


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--network", default="minigrid", choices=["minigrid", "espeholt"])
    p.add_argument("--minibatch", type=int, default=1024)
    p.add_argument("--reps", type=int, default=20)
    a = p.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    m = a.minibatch
    enc, pi, v = encoder(a.network), nn.Linear(512, 7), nn.Linear(512, 1)
    params = list(enc.parameters()) + list(pi.parameters()) + list(v.parameters())
    opt = torch.optim.Adam(params, lr=2.5e-4, eps=1e-5)
    x = (torch.arange(m * 147) % 11).float().reshape(m, 7, 7, 3).permute(0, 3, 1, 2).contiguous()
    actions = torch.arange(m) % 7
    old_logp = torch.full((m,), -1.9)
    adv = (torch.arange(m) % 5).float() - 2.0
    ret, old_v = torch.full((m,), 0.5), torch.full((m,), 0.4)
    times = []
    for i in range(a.reps + 1):
        t0 = time.perf_counter()
        h = enc(x)
        logits, value = pi(h), v(h).squeeze(1)
        dist = torch.distributions.Categorical(logits=logits)
        ratio = (dist.log_prob(actions) - old_logp).exp()
        pg = torch.max(-adv * ratio, -adv * ratio.clamp(0.9, 1.1)).mean()
        v_clip = old_v + (value - old_v).clamp(-0.1, 0.1)
        vl = 0.5 * torch.max((value - ret) ** 2, (v_clip - ret) ** 2).mean()
        loss = pg - 0.01 * dist.entropy().mean() + 0.5 * vl
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(params, 0.5)
        opt.step()
        if i > 0:
            times.append(time.perf_counter() - t0)
    print(json.dumps({
        "network": a.network, "minibatch": m, "reps": a.reps, "torch": torch.__version__,
        "mean_ms": 1e3 * sum(times) / len(times), "best_ms": 1e3 * min(times),
    }))


if __name__ == "__main__":
    main()
