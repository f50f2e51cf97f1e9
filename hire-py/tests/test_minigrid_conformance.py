"""hire.make_vec against Farama MiniGrid 3.2 through Gymnasium's vector API, step for step.

Both sides are reset with the same seed and stepped with the same random actions; every
observation, reward, termination and truncation must be equal (NEXT_STEP auto-reset on both,
so the unseeded resets after ended episodes must agree too).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hire

minigrid = pytest.importorskip("minigrid")
from minigrid.wrappers import FullyObsWrapper, ImgObsWrapper  # noqa: E402

gym.register_envs(minigrid)

# Five families (and more) whose episodes end often enough within 500 steps to exercise resets.
FAMILIES = [
    "MiniGrid-DoorKey-5x5-v0",
    "MiniGrid-KeyCorridorS3R1-v0",
    "MiniGrid-MultiRoom-N2-S4-v0",
    "MiniGrid-LockedRoom-v0",
    "MiniGrid-Dynamic-Obstacles-6x6-v0",
    "MiniGrid-FourRooms-v0",
    "MiniGrid-Empty-Random-6x6-v0",
]
SEEDS = [0, 1, 7]
STEPS = 500
NUM_ENVS = 4


def farama(env_id: str, n: int, mode=gym.vector.AutoresetMode.NEXT_STEP, full: bool = False):
    def make():
        env = gym.make(env_id)
        return ImgObsWrapper(FullyObsWrapper(env) if full else env)

    return gym.vector.SyncVectorEnv([make for _ in range(n)], autoreset_mode=mode)


def assert_same(a, b, what: str, step: int) -> None:
    assert a.dtype == b.dtype, f"{what} dtype at step {step}: {a.dtype} vs {b.dtype}"
    assert np.array_equal(a, b), f"{what} differ at step {step}"


@pytest.mark.parametrize("env_id", FAMILIES)
@pytest.mark.parametrize("seed", SEEDS)
def test_next_step_matches_farama(env_id: str, seed: int) -> None:
    ref = farama(env_id, NUM_ENVS)
    ours = hire.make_vec(env_id, num_envs=NUM_ENVS)
    assert ours.single_observation_space == ref.single_observation_space
    assert ours.single_action_space == ref.single_action_space
    assert ours.metadata["autoreset_mode"] == ref.metadata["autoreset_mode"]
    o_ref, _ = ref.reset(seed=seed)
    o, _ = ours.reset(seed=seed)
    assert_same(o, o_ref, "reset observations", 0)
    rng = np.random.default_rng(seed)
    ends = 0
    for step in range(1, STEPS + 1):
        a = rng.integers(0, ref.single_action_space.n, NUM_ENVS)
        o_ref, r_ref, te_ref, tr_ref, _ = ref.step(a)
        o, r, te, tr, info = ours.step(a)
        assert info == {}
        assert_same(o, o_ref, "observations", step)
        assert_same(r, r_ref, "rewards", step)
        assert_same(te, te_ref, "terminations", step)
        assert_same(tr, tr_ref, "truncations", step)
        ends += int(te.sum() + tr.sum())
    ref.close()
    assert ends > 0, "no episode ended: the test would not check auto-resets"


@pytest.mark.parametrize("env_id", ["MiniGrid-DoorKey-5x5-v0", "MiniGrid-Dynamic-Obstacles-6x6-v0"])
def test_same_step_matches_farama(env_id: str) -> None:
    mode = gym.vector.AutoresetMode.SAME_STEP
    ref = farama(env_id, NUM_ENVS, mode)
    ours = hire.make_vec(env_id, num_envs=NUM_ENVS, autoreset_mode=mode)
    assert ours.metadata["autoreset_mode"] == mode
    assert_same(ours.reset(seed=3)[0], ref.reset(seed=3)[0], "reset observations", 0)
    rng = np.random.default_rng(3)
    finals = 0
    for step in range(1, STEPS + 1):
        a = rng.integers(0, ref.single_action_space.n, NUM_ENVS)
        o_ref, r_ref, te_ref, tr_ref, i_ref = ref.step(a)
        o, r, te, tr, info = ours.step(a)
        assert_same(o, o_ref, "observations", step)
        assert_same(r, r_ref, "rewards", step)
        assert_same(te | tr, te_ref | tr_ref, "episode ends", step)
        assert ("final_obs" in info) == ("final_obs" in i_ref)
        if "final_obs" in info:
            assert_same(info["_final_obs"], i_ref["_final_obs"], "final_obs mask", step)
            for i in np.flatnonzero(i_ref["_final_obs"]):
                assert_same(info["final_obs"][i], i_ref["final_obs"][i], "final_obs", step)
                finals += 1
    assert finals > 0


def test_full_observations_match_fully_obs_wrapper() -> None:
    env_id = "MiniGrid-DoorKey-6x6-v0"
    ref = farama(env_id, 2, full=True)
    ours = hire.make_vec(env_id, num_envs=2, obs_mode="full")
    assert ours.single_observation_space == ref.single_observation_space
    assert_same(ours.reset(seed=5)[0], ref.reset(seed=5)[0], "reset observations", 0)
    rng = np.random.default_rng(5)
    for step in range(1, 200):
        a = rng.integers(0, 7, 2)
        assert_same(ours.step(a)[0], ref.step(a)[0], "observations", step)


def test_dict_observations_match_minigrid() -> None:
    env_id = "MiniGrid-KeyCorridorS3R2-v0"
    ref = gym.vector.SyncVectorEnv([lambda: gym.make(env_id) for _ in range(2)])
    ours = hire.make_vec(env_id, num_envs=2, obs_mode="dict")
    o, _ = ours.reset(seed=11)
    o_ref, _ = ref.reset(seed=11)
    rng = np.random.default_rng(11)
    for step in range(100):
        assert_same(o["image"], o_ref["image"], "image", step)
        assert_same(o["direction"], o_ref["direction"], "direction", step)
        assert tuple(o["mission"]) == tuple(o_ref["mission"])
        a = rng.integers(0, 7, 2)
        o, *_ = ours.step(a)
        o_ref, *_ = ref.step(a)


def test_gymnasium_make_vec_builds_the_native_env() -> None:
    envs = gym.make_vec("hire/MiniGrid-DoorKey-8x8-v0", num_envs=3)
    assert isinstance(envs.unwrapped, hire.MiniGridVectorEnv)
    assert envs.num_envs == 3
    obs, _ = envs.reset(seed=0)
    ref = farama("MiniGrid-DoorKey-8x8-v0", 3)
    assert_same(obs, ref.reset(seed=0)[0], "reset observations", 0)
    # Every native id is registered, hire's larger ones included.
    assert "hire/MiniGrid-MultiRoom-N12-S10-v0" in gym.registry


def test_render_returns_rgb_frames() -> None:
    envs = hire.make_vec("MiniGrid-DoorKey-5x5-v0", num_envs=2, render_mode="rgb_array")
    envs.reset(seed=0)
    frames = envs.render()
    assert len(frames) == 2
    ref = gym.make("MiniGrid-DoorKey-5x5-v0", render_mode="rgb_array")
    ref.reset(seed=0)
    want = ref.render()
    assert frames[0].dtype == np.uint8 and frames[0].shape == want.shape
    # hire's renderer draws MiniGrid's pixels (hire-envs' render tests pin it); allow the odd
    # anti-aliasing difference at shape edges.
    assert np.mean(frames[0] != want) < 0.02
