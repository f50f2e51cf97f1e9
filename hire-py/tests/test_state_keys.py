"""MiniGridVectorEnv.state_keys(): one key per full state, as `hire run` gives ICM's gate and NovelD."""

from __future__ import annotations

import numpy as np

import hire

LEFT, RIGHT, FORWARD = 0, 1, 2


def test_state_keys_follow_the_full_state() -> None:
    envs = hire.make_vec("MiniGrid-Empty-8x8-v0", 2)
    envs.reset(seed=0)
    k0 = envs.state_keys()
    assert k0.dtype == np.uint64 and k0.shape == (2,)
    # Empty rooms start alike: equal states, equal keys.
    assert k0[0] == k0[1]
    envs.step(np.array([LEFT, FORWARD]))
    k1 = envs.state_keys()
    assert k1[0] != k0[0] and k1[1] != k0[1] and k1[0] != k1[1]
    # Turning back restores env 0's state, and its key (the step count is not part of it).
    envs.step(np.array([RIGHT, LEFT]))
    assert envs.state_keys()[0] == k0[0]


def test_final_state_keys_are_the_ended_episodes_last_states() -> None:
    """SAME_STEP resets in the ending step; its final_state_keys are the keys NEXT_STEP still
    shows after that step (the same seeds and actions)."""
    nxt = hire.make_vec("MiniGrid-Empty-5x5-v0", 3, autoreset_mode="NextStep")
    same = hire.make_vec("MiniGrid-Empty-5x5-v0", 3, autoreset_mode="SameStep")
    nxt.reset(seed=4)
    same.reset(seed=4)
    rng = np.random.default_rng(4)
    for _ in range(200):
        a = rng.integers(0, 3, 3)
        _, _, te, tr, _ = nxt.step(a)
        same.step(a)
        ended = te | tr
        if ended.any():
            break
        assert np.array_equal(nxt.state_keys(), same.state_keys())
        assert not same.final_state_keys().any()
    assert ended.any()
    fin = same.final_state_keys()
    assert np.array_equal(fin[ended], nxt.state_keys()[ended])
    assert not fin[~ended].any()
