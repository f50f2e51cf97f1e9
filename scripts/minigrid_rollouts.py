"""Uniform-random (or scripted) rollouts of a `hire.make_vec` MiniGrid env in the sample layout
`hire.IntrinsicReward.compute` takes; shared by the reward diagnostics in this directory."""

import numpy as np


def rollout(envs, obs, actions):
    """Steps `envs` through `actions` (T x N) from `obs`: the samples and the last observation."""
    steps, n = actions.shape
    o = np.empty((steps, n, *obs.shape[1:]), obs.dtype)
    no = np.empty_like(o)
    te = np.zeros((steps, n), bool)
    tr = np.zeros((steps, n), bool)
    for t in range(steps):
        o[t] = obs
        obs, _, te[t], tr[t], _ = envs.step(actions[t])
        no[t] = obs
    s = dict(observations=o, actions=actions, rewards=np.zeros((steps, n), np.float32), terminateds=te,
             truncateds=tr, next_observations=no)
    return s, obs
