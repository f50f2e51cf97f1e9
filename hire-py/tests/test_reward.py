"""hire.IntrinsicReward's life cycle: compute / update, fusion over global steps, save / load."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hire

T, N = 16, 4
OBS = gym.spaces.Box(0, 255, (7, 7, 3), np.uint8)
ACT = gym.spaces.Discrete(7)
SMALL = {"re3.latent": 32, "ngu.latent": 32, "icm.latent": 32, "e3b.latent": 32}


def rollouts(k: int, seed: int = 0):
    """`k` rollouts from the native env under random actions (SAME_STEP: true next observations)."""
    envs = hire.make_vec("MiniGrid-DoorKey-5x5-v0", N, autoreset_mode="SameStep")
    obs, _ = envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(k):
        s = {key: [] for key in ("observations", "actions", "rewards", "terminateds", "truncateds", "next_observations")}
        for _ in range(T):
            a = rng.integers(0, 7, N)
            nxt, r, te, tr, info = envs.step(a)
            real_next = nxt.copy()
            for i in np.flatnonzero(info.get("_final_obs", np.zeros(N, bool))):
                real_next[i] = info["final_obs"][i]
            for key, v in zip(s, (obs, a, r, te, tr, real_next)):
                s[key].append(v)
            obs = nxt
        out.append({key: np.stack(v) for key, v in s.items()})
    return out


def test_single_reward_is_its_own_component() -> None:
    irs = hire.IntrinsicReward("re3", OBS, ACT, N, config=SMALL)
    (s,) = rollouts(1)
    r = irs.compute(s)
    assert r.shape == (T, N) and r.dtype == np.float32 and np.all(np.isfinite(r))
    assert list(irs.components) == ["re3"] == irs.names
    np.testing.assert_array_equal(irs.components["re3"], r)


def test_cycle_follows_global_steps_across_calls() -> None:
    irs = hire.IntrinsicReward("C(N,R)", OBS, ACT, N, config=SMALL)
    for u, s in enumerate(rollouts(3)):
        r = irs.compute(s)
        parts = irs.components
        for t in range(T):
            member = ("ngu", "re3")[(u * T + t) % 2]
            np.testing.assert_array_equal(r[t], parts[member][t])


def test_summation_and_maximum_of_the_components() -> None:
    for spec, f in [("S(0.7*N, 0.3*R)", lambda p: 0.7 * p["ngu"] + 0.3 * p["re3"]),
                    ("M(N,R)", lambda p: np.maximum(p["ngu"], p["re3"]))]:
        irs = hire.IntrinsicReward(spec, OBS, ACT, N, config=SMALL)
        r = irs.compute(rollouts(1)[0])
        np.testing.assert_allclose(r, f(irs.components), rtol=1e-6, atol=1e-7)


def test_sync_false_then_update_equals_sync_true() -> None:
    a = hire.IntrinsicReward("S(N,R,I,E)", OBS, ACT, N, config=SMALL, seed=5)
    b = hire.IntrinsicReward("S(N,R,I,E)", OBS, ACT, N, config=SMALL, seed=5)
    for s in rollouts(3, seed=1):
        ra = a.compute(s, sync=True)
        rb = b.compute(s, sync=False)
        b.update(s)
        np.testing.assert_array_equal(ra, rb)


def test_training_changes_later_rewards() -> None:
    """Without update the networks stay as built; with it ICM's forward model learns."""
    trained = hire.IntrinsicReward("icm", OBS, ACT, N, config=SMALL, seed=2)
    frozen = hire.IntrinsicReward("icm", OBS, ACT, N, config=SMALL, seed=2)
    rs = rollouts(4, seed=2)
    for s in rs[:3]:
        trained.compute(s, sync=True)
        frozen.compute(s, sync=False)
    assert not np.array_equal(trained.compute(rs[3]), frozen.compute(rs[3]))


def test_save_and_load_continue_the_same_numbers(tmp_path) -> None:
    rs = rollouts(3, seed=4)
    a = hire.IntrinsicReward("C(N,R,I)", OBS, ACT, N, config=SMALL, seed=9)
    a.compute(rs[0])
    a.save(tmp_path / "irs")
    want = [a.compute(s) for s in rs[1:]]
    # Built as `hire run --resume` rebuilds its modules: same spec, spaces and seed.
    b = hire.IntrinsicReward("C(N,R,I)", OBS, ACT, N, config=SMALL, seed=9)
    b.load(tmp_path / "irs")
    got = [b.compute(s) for s in rs[1:]]
    for w, g in zip(want, got):
        np.testing.assert_array_equal(w, g)
    other = hire.IntrinsicReward("C(N,R)", OBS, ACT, N, config=SMALL)
    with pytest.raises(ValueError, match="spec"):
        other.load(tmp_path / "irs")


def test_reads_spaces_from_the_env_and_accepts_torch_tensors() -> None:
    envs = hire.make_vec("MiniGrid-DoorKey-5x5-v0", N)
    irs = hire.IntrinsicReward("ngu", envs, config=SMALL)
    assert irs.num_envs == N and irs.spec == "N"
    s = rollouts(1)[0]
    ref = hire.IntrinsicReward("ngu", envs, config=SMALL).compute(s)
    torch = pytest.importorskip("torch")
    ts = {k: torch.as_tensor(v) for k, v in s.items()}
    ts["observations"] = ts["observations"].float()  # floats of whole numbers are accepted
    np.testing.assert_array_equal(irs.compute(ts), ref)


def test_listing_and_spec_helpers() -> None:
    assert {"ngu", "re3", "icm", "e3b", "rnd", "noveld"} <= set(hire.rewards())
    assert set(hire.fusions()) == {"S", "P", "C", "M"}
    assert hire.parse_spec("c(ngu, re3)") == ("C(N,R)", ["ngu", "re3"])
    assert "latent" in hire.default_config("re3")
    assert "MiniGrid-MultiRoom-N12-S10-v0" in hire.env_ids()
    assert hire.IntrinsicReward("HIRE-S2", OBS, ACT, N, config=SMALL).names == ["ngu", "re3"]


def test_worker_threads_do_not_change_the_numbers() -> None:
    rs = rollouts(2, seed=6)
    out = []
    for threads in (1, 2):
        irs = hire.IntrinsicReward("S(N,R,I,E)", OBS, ACT, N, config=SMALL, seed=1, threads=threads)
        out.append([irs.compute(s) for s in rs])
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="threads"):
        hire.IntrinsicReward("re3", OBS, ACT, N, threads=0)


def test_icms_gate_counts_the_given_state_keys() -> None:
    """ICM pays a state's first visit in its episode only (hire's default gate): given one key for
    every next state, each env's episode pays its first step and nothing after; given distinct
    keys, every step pays."""
    (s,) = rollouts(1, seed=5)
    assert not (s["terminateds"] | s["truncateds"]).any()
    same = dict(s, state_keys=np.zeros((T, N), np.uint64), next_state_keys=np.ones((T, N), np.uint64))
    keys = np.arange(T * N, dtype=np.uint64).reshape(T, N)
    distinct = dict(s, state_keys=keys, next_state_keys=keys + T * N)
    # Raw forward errors: the reward RMS would scale the two rollouts differently.
    cfg = {**SMALL, "icm.rwd_norm": "none"}
    r_same = hire.IntrinsicReward("icm", OBS, ACT, N, config=cfg, seed=1).compute(same, sync=False)
    r_distinct = hire.IntrinsicReward("icm", OBS, ACT, N, config=cfg, seed=1).compute(distinct, sync=False)
    assert np.all(r_same[0] == r_distinct[0]) and np.all(r_distinct[0] != 0)
    assert np.all(r_same[1:] == 0)
    assert np.all(r_distinct != 0)
