"""PPO with hire's intrinsic rewards, CleanRL style (one file, top to bottom).

hire's native MiniGrid (`hire.make_vec`) and any hire reward spec (`hire.IntrinsicReward`)
inside a plain PyTorch PPO loop. The defaults mirror `hire run`'s MiniGrid preset: the MiniGrid
encoder, a two-head critic (extrinsic and intrinsic values), the intrinsic reward divided by a
running std of its discounted return and weighted by beta = 0.25, a non-episodic intrinsic GAE,
and `2 A_ext + 1 A_int` as the policy's advantage.

    python examples/python/ppo_hire.py --env MiniGrid-DoorKey-8x8-v0 --spec N --total-steps 1000000

The env's reward is weighed x10 (`--ext-scale`, as the preset's `ext_scale`). `--mixing paper
--ext-scale 1` gives the paper's eq. (2) instead: `r = E + beta * f(I)` before GAE, one value
head, episodic returns, advantages normalised per minibatch as CleanRL.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import random
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn as nn
import torch.optim as optim
from torch.distributions.categorical import Categorical

import hire


@dataclass
class Args:
    env: str = "MiniGrid-DoorKey-8x8-v0"
    """the MiniGrid id (any of `hire.env_ids()`)"""
    spec: str = "N"
    """hire reward spec: `N` (NGU), `R` (RE3), `C(N,R,I)`, ...; `none` for extrinsic-only PPO"""
    total_steps: int = 1_000_000
    """environment steps in total"""
    seed: int = 0
    """seed of the envs, the reward modules, torch and numpy"""
    num_envs: int = 16
    """parallel envs"""
    num_steps: int = 128
    """rollout length per env"""
    mixing: str = "two-head"
    """`two-head` (hire's default) or `paper` (eq. 2: r = E + beta * f(I), one value head)"""
    lr: float = 2.5e-4
    """Adam learning rate (annealed linearly to 0)"""
    anneal_lr: bool = True
    gamma: float = 0.99
    gae_lambda: float = 0.95
    num_minibatches: int = 8
    """minibatches per epoch (16 x 128 -> 256 rows each, hire's preset keeps 8)"""
    update_epochs: int = 4
    clip_coef: float = 0.1
    """policy ratio clip, and the extrinsic value head's clip range"""
    clip_vloss: bool = True
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    adam_eps: float = 1e-5
    beta: float = 0.25
    """intrinsic weight at update 0 (beta_u = beta * (1 - kappa) ** u)"""
    kappa: float = 0.0
    gamma_int: float = 0.99
    """discount of the intrinsic stream (two-head)"""
    c_ext: float = 2.0
    c_int: float = 1.0
    ext_scale: float = 10.0
    """multiplier of the env's reward before GAE (hire's MiniGrid preset: 10; logged returns stay
    the env's own). The advantage is not normalised with two heads, so this sets what the entropy
    bonus weighs against a learnt path (hire's docs/study-log.md §21)"""
    norm_adv_bonus: bool = False
    """two-head: also normalise `c_ext A_ext + c_int A_int` per minibatch (hire: off, see below)"""
    warmup_steps: int = 0
    """random-action steps per env fed to the reward's obs normalisers (0 = 20 * num_steps)"""
    log_every: int = 20
    """print a line every this many updates"""
    out: str = "/tmp/ppo_hire/metrics.jsonl"
    """JSONL of per-update metrics (step, return, success, ...)"""


def parse_args() -> Args:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for f in dataclasses.fields(Args):
        flag = "--" + f.name.replace("_", "-")
        if f.type in ("bool", bool):
            p.add_argument(flag, type=lambda s: s.lower() in ("1", "true", "yes"), default=f.default, metavar="BOOL")
        else:
            typ = {"int": int, "float": float, "str": str}[f.type if isinstance(f.type, str) else f.type.__name__]
            p.add_argument(flag, type=(lambda s: int(float(s.replace("_", "")))) if typ is int else typ, default=f.default)
    args = Args(**vars(p.parse_args()))
    if args.mixing not in ("two-head", "paper"):
        p.error(f"--mixing: expected two-head or paper, got {args.mixing!r}")
    return args


def layer_init(layer: nn.Module, std: float = np.sqrt(2), bias_const: float = 0.0) -> nn.Module:
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


class Agent(nn.Module):
    """hire's MiniGrid encoder (conv 2x2 16/32/64, Linear 512), an actor and 1 or 2 critic heads."""

    def __init__(self, obs_shape: tuple[int, int, int], n_actions: int, heads: int) -> None:
        super().__init__()
        h, w, c = obs_shape
        self.network = nn.Sequential(
            layer_init(nn.Conv2d(c, 16, 2)),
            nn.ReLU(),
            layer_init(nn.Conv2d(16, 32, 2)),
            nn.ReLU(),
            layer_init(nn.Conv2d(32, 64, 2)),
            nn.ReLU(),
            nn.Flatten(),
            layer_init(nn.Linear(64 * (h - 3) * (w - 3), 512)),
            nn.ReLU(),
        )
        self.actor = layer_init(nn.Linear(512, n_actions), std=0.01)
        self.critics = nn.ModuleList([layer_init(nn.Linear(512, 1), std=1.0) for _ in range(heads)])

    def hidden(self, x: torch.Tensor) -> torch.Tensor:
        # uint8 (B, H, W, C) MiniGrid symbols -> float / 10, channels first
        return self.network(x.permute(0, 3, 1, 2).float() / 10.0)

    def get_value(self, x: torch.Tensor) -> torch.Tensor:
        h = self.hidden(x)
        return torch.cat([c(h) for c in self.critics], dim=1)  # (B, heads)

    def get_action_and_value(self, x: torch.Tensor, action: torch.Tensor | None = None):
        h = self.hidden(x)
        probs = Categorical(logits=self.actor(h))
        if action is None:
            action = probs.sample()
        value = torch.cat([c(h) for c in self.critics], dim=1)
        return action, probs.log_prob(action), probs.entropy(), value


class ReturnStd:
    """RND's intrinsic scale: running std of the per-env discounted intrinsic return (not reset
    at episode ends), Chan-merged population moments, starting from count 1e-4, mean 0, var 1."""

    def __init__(self, num_envs: int, gamma: float) -> None:
        self.gamma, self.ret = gamma, np.zeros(num_envs)
        self.mean, self.var, self.count = 0.0, 1.0, 1e-4

    def scale(self, r: np.ndarray) -> tuple[np.ndarray, float]:
        seen = np.empty(r.shape, dtype=np.float64)
        for t in range(r.shape[0]):
            self.ret = self.gamma * self.ret + r[t]
            seen[t] = self.ret
        b_mean, b_var, b_count = seen.mean(), seen.var(), seen.size
        delta, tot = b_mean - self.mean, self.count + b_count
        m2 = self.var * self.count + b_var * b_count + delta**2 * self.count * b_count / tot
        self.mean, self.var, self.count = self.mean + delta * b_count / tot, m2 / tot, tot
        std = float(np.sqrt(self.var))
        return (r / std).astype(np.float32), std


def gae(rewards, values, next_values, terminal, cut, gamma, lam):
    """GAE over (T, N): `next_values[t]` is V(s_{t+1}) (V(final obs) where truncated),
    `terminal` drops the bootstrap, `cut` stops the trace (any episode end)."""
    T = rewards.shape[0]
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(rewards[0])
    for t in reversed(range(T)):
        delta = rewards[t] + gamma * next_values[t] * (1.0 - terminal[t]) - values[t]
        last = delta + gamma * lam * (1.0 - cut[t]) * last
        adv[t] = last
    return adv, adv + values


if __name__ == "__main__":
    args = parse_args()
    torch.set_num_threads(1)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = True
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    batch_size = args.num_envs * args.num_steps
    minibatch_size = batch_size // args.num_minibatches
    num_iterations = args.total_steps // batch_size
    two_head = args.mixing == "two-head"
    heads = 2 if two_head else 1

    # ---- env setup: SAME_STEP, so `infos["final_obs"]` is the true last obs of an ended episode
    envs = hire.make_vec(args.env, num_envs=args.num_envs, seed=args.seed, autoreset_mode="SameStep")
    obs_shape = envs.single_observation_space.shape
    n_actions = int(envs.single_action_space.n)
    use_irs = args.spec.lower() not in ("none", "extrinsic", "e0")
    irs = hire.IntrinsicReward(args.spec, envs, seed=args.seed, num_steps=args.num_steps) if use_irs else None
    if irs is not None and irs.wants_warmup:
        # Random-action observations for the obs normalisers, as `hire run` (not counted as steps).
        warm = args.warmup_steps or 20 * args.num_steps
        wrng = np.random.default_rng(args.seed ^ 0x9E3779B9)
        envs.reset(seed=args.seed + 1_000_003)
        chunk = np.zeros((args.num_steps, args.num_envs) + obs_shape, dtype=np.uint8)
        filled = 0
        for _ in range(warm):
            o, *_ = envs.step(wrng.integers(0, n_actions, args.num_envs))
            chunk[filled] = o
            filled += 1
            if filled == args.num_steps:
                irs.warmup(chunk)
                filled = 0
        if filled:
            irs.warmup(chunk[:filled])

    agent = Agent(obs_shape, n_actions, heads)
    optimizer = optim.Adam(agent.parameters(), lr=args.lr, eps=args.adam_eps)

    # ---- rollout storage
    T, N = args.num_steps, args.num_envs
    obs = torch.zeros((T, N) + obs_shape, dtype=torch.uint8)
    next_obs_true = np.zeros((T, N) + obs_shape, dtype=np.uint8)  # for the reward modules
    actions = torch.zeros((T, N), dtype=torch.long)
    logprobs = torch.zeros((T, N))
    rewards = torch.zeros((T, N))
    terms = torch.zeros((T, N))
    truncs = torch.zeros((T, N))
    values = torch.zeros((T, N, heads))

    # ---- start the game
    global_step, start_time = 0, time.time()
    next_obs_np, _ = envs.reset(seed=args.seed)
    next_obs = torch.from_numpy(next_obs_np)
    ep_ret, ep_len = np.zeros(N), np.zeros(N, dtype=np.int64)
    recent_ret, recent_succ = deque(maxlen=100), deque(maxlen=100)
    episodes = 0
    ret_std = ReturnStd(N, args.gamma_int)
    out_file = open(args.out, "w")
    print(f"PPO x hire | env {args.env} | spec {args.spec if use_irs else 'none'} | mixing {args.mixing} | "
          f"{N} envs x {T} steps, minibatch {minibatch_size}, {num_iterations} updates")

    for iteration in range(1, num_iterations + 1):
        if args.anneal_lr:
            optimizer.param_groups[0]["lr"] = (1.0 - (iteration - 1.0) / num_iterations) * args.lr
        beta = args.beta * (1.0 - args.kappa) ** (iteration - 1)
        trunc_rows, trunc_obs = [], []  # (t, i) and true final obs of truncated steps

        for step in range(T):
            global_step += N
            obs[step] = next_obs
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(next_obs)
            values[step] = value
            actions[step] = action
            logprobs[step] = logprob

            next_obs_np, rew, term, trunc, infos = envs.step(action.numpy())
            next_obs_true[step] = next_obs_np
            if "_final_obs" in infos:
                for i in np.flatnonzero(infos["_final_obs"]):
                    next_obs_true[step, i] = infos["final_obs"][i]
                    if trunc[i] and not term[i]:
                        trunc_rows.append((step, i))
                        trunc_obs.append(infos["final_obs"][i])
            rewards[step] = torch.from_numpy(rew.astype(np.float32))
            terms[step] = torch.from_numpy(term.astype(np.float32))
            truncs[step] = torch.from_numpy(trunc.astype(np.float32))
            next_obs = torch.from_numpy(next_obs_np)

            ep_ret += rew
            ep_len += 1
            for i in np.flatnonzero(term | trunc):
                recent_ret.append(ep_ret[i])
                recent_succ.append(float(ep_ret[i] > 0))
                episodes += 1
                ep_ret[i], ep_len[i] = 0.0, 0

        # ---- intrinsic reward of the rollout (hire scores, fuses and trains its modules)
        if irs is not None:
            r_int_raw = irs.compute(
                dict(observations=obs.numpy(), actions=actions.numpy(), rewards=rewards.numpy(),
                     terminateds=terms.numpy().astype(bool), truncateds=truncs.numpy().astype(bool),
                     next_observations=next_obs_true),
                sync=True,
            )
        else:
            r_int_raw = np.zeros((T, N), dtype=np.float32)
        if two_head:
            r_int, int_std = ret_std.scale(r_int_raw)  # f(I) / std(discounted intrinsic return)
        else:
            r_int, int_std = r_int_raw, 1.0

        # ---- GAE per value head
        with torch.no_grad():
            last_value = agent.get_value(next_obs)  # (N, heads)
            final_values = torch.zeros((T, N, heads))  # V(true final obs) of truncated steps
            if trunc_rows:
                v = agent.get_value(torch.from_numpy(np.stack(trunc_obs)))
                for j, (t, i) in enumerate(trunc_rows):
                    final_values[t, i] = v[j]
        nextv = torch.cat([values[1:], last_value[None]], dim=0)  # V of the next row's obs
        ended = torch.maximum(terms, truncs)
        # extrinsic (or the paper's mixed) stream: episodic, truncation bootstraps from V(final obs)
        ext_rew = args.ext_scale * rewards
        if not two_head:
            ext_rew = ext_rew + beta * torch.from_numpy(r_int)
        nv_ext = torch.where(truncs.bool() & ~terms.bool(), final_values[..., 0], nextv[..., 0])
        adv_ext, ret_ext = gae(ext_rew, values[..., 0], nv_ext, terms, ended, args.gamma, args.gae_lambda)
        if two_head:
            # intrinsic stream: non-episodic, runs on into the next episode (no terminal, no cut)
            zero = torch.zeros_like(terms)
            adv_int, ret_int = gae(beta * torch.from_numpy(r_int), values[..., 1], nextv[..., 1], zero, zero,
                                   args.gamma_int, args.gae_lambda)
            advantages = args.c_ext * adv_ext + args.c_int * adv_int
            returns = torch.stack([ret_ext, ret_int], dim=-1)
        else:
            advantages, returns = adv_ext, ret_ext[..., None]
        # CleanRL normalises per minibatch; hire does not when the bonus has its own head
        # (`norm_adv_bonus = false`): while A_ext ~ 0 it would blow the bonus's noise up to unit
        # scale whatever beta is (docs/study-log.md, section 2).
        norm_adv = (not two_head) or (not use_irs) or args.norm_adv_bonus

        # ---- flatten the batch
        b_obs = obs.reshape((-1,) + obs_shape)
        b_logprobs = logprobs.reshape(-1)
        b_actions = actions.reshape(-1)
        b_advantages = advantages.reshape(-1)
        b_returns = returns.reshape(-1, heads)
        b_values = values.reshape(-1, heads)

        # ---- optimise the policy and value network
        b_inds = np.arange(batch_size)
        clipfracs, stats = [], []
        for epoch in range(args.update_epochs):
            np.random.shuffle(b_inds)
            for start in range(0, batch_size, minibatch_size):
                mb_inds = b_inds[start:start + minibatch_size]
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(b_obs[mb_inds], b_actions[mb_inds])
                logratio = newlogprob - b_logprobs[mb_inds]
                ratio = logratio.exp()
                with torch.no_grad():
                    approx_kl = ((ratio - 1) - logratio).mean()
                    clipfracs += [((ratio - 1.0).abs() > args.clip_coef).float().mean().item()]

                mb_adv = b_advantages[mb_inds]
                if norm_adv:
                    mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)

                # policy loss
                pg_loss1 = -mb_adv * ratio
                pg_loss2 = -mb_adv * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)
                pg_loss = torch.max(pg_loss1, pg_loss2).mean()

                # value loss: the extrinsic head clipped, the intrinsic head not (CleanRL's RND PPO)
                v_unclipped = (newvalue - b_returns[mb_inds]) ** 2
                if args.clip_vloss:
                    v_clip = b_values[mb_inds, :1] + torch.clamp(
                        newvalue[:, :1] - b_values[mb_inds, :1], -args.clip_coef, args.clip_coef)
                    v_ext = torch.max(v_unclipped[:, :1], (v_clip - b_returns[mb_inds, :1]) ** 2)
                    v_per = torch.cat([v_ext, v_unclipped[:, 1:]], dim=1)
                else:
                    v_per = v_unclipped
                v_loss = 0.5 * v_per.mean(0).sum()

                entropy_loss = entropy.mean()
                loss = pg_loss - args.ent_coef * entropy_loss + v_loss * args.vf_coef

                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()
                stats.append((pg_loss.item(), v_loss.item(), entropy_loss.item(), approx_kl.item()))

        # ---- logging
        pg, vl, ent, kl = np.mean(stats, axis=0)
        sps = int(global_step / (time.time() - start_time))
        ret_mean = float(np.mean(recent_ret)) if recent_ret else 0.0
        succ = float(np.mean(recent_succ)) if recent_succ else 0.0
        rec = dict(step=global_step, update=iteration, return_mean=round(ret_mean, 4), success_rate=round(succ, 4),
                   episodes=episodes, r_int_mean=float(r_int_raw.mean()), r_int_scaled_mean=float(r_int.mean()),
                   int_std=int_std, beta=beta, entropy=float(ent), approx_kl=float(kl), policy_loss=float(pg),
                   value_loss=float(vl), clipfrac=float(np.mean(clipfracs)),
                   lr=optimizer.param_groups[0]["lr"], sps=sps)
        if irs is not None:
            rec["components"] = {k: float(np.mean(v)) for k, v in irs.components.items()}
        out_file.write(json.dumps(rec) + "\n")
        out_file.flush()
        if iteration % args.log_every == 0 or iteration == 1 or iteration == num_iterations:
            print(f"step {global_step:>8} | SPS {sps:>4} | return {ret_mean:.3f} | success {succ:.2f} "
                  f"({episodes} eps) | r_int {r_int_raw.mean():.4f} | entropy {ent:.3f} | kl {kl:.5f}", flush=True)

    out_file.close()
    envs.close()
