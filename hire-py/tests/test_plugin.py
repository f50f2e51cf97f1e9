"""A third-party reward in hire's wheel: examples/hire-count-py links the `count` reward of
examples/hire-count into the `hire` package (README, "From Python"). Runs when that wheel is
the installed `hire`; CI installs it last and sets HIRE_EXPECT_PLUGIN=1."""

from __future__ import annotations

import os

import numpy as np
import pytest

import hire

if "count" not in hire.rewards():
    if os.environ.get("HIRE_EXPECT_PLUGIN"):
        pytest.fail("HIRE_EXPECT_PLUGIN is set but the installed hire has no `count` reward")
    pytest.skip("the installed hire is the plain wheel (build examples/hire-count-py)", allow_module_level=True)


def test_plugin_reward_is_registered_next_to_hire_s_own() -> None:
    names = hire.rewards()
    assert {"count", "ngu", "re3", "icm", "e3b"} <= set(names)
    assert "count" in hire.default_config("count") or hire.default_config("count")


def test_plugin_reward_computes_and_fuses() -> None:
    envs = hire.make_vec("MiniGrid-Empty-5x5-v0", 2, autoreset_mode="SameStep")
    obs, _ = envs.reset(seed=0)
    irs = hire.IntrinsicReward("S(count, re3)", envs, config={"re3.latent": 16})
    assert irs.names == ["count", "re3"]
    T = 8
    s = {k: [] for k in ("observations", "actions", "rewards", "terminateds", "truncateds", "next_observations")}
    for t in range(T):
        a = np.array([2, 1])
        nxt, r, te, tr, info = envs.step(a)
        real = nxt.copy()
        for i in np.flatnonzero(info.get("_final_obs", np.zeros(2, bool))):
            real[i] = info["final_obs"][i]
        for k, v in zip(s, (obs, a, r, te, tr, real)):
            s[k].append(v)
        obs = nxt
    r = irs.compute({k: np.stack(v) for k, v in s.items()})
    parts = irs.components
    np.testing.assert_allclose(r, parts["count"] + parts["re3"], rtol=1e-6)
    assert np.all(np.isfinite(parts["count"])) and parts["count"].std() > 0
