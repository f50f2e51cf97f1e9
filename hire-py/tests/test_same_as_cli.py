"""Same seeds, same numbers: IntrinsicReward on the rollouts of a `hire run` gives the rewards
that the run computed for them (`hire run --record-rollouts`)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hire

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).resolve().parents[2]


def hire_binary() -> Path:
    """The CLI built from this checkout (`cargo build -p hire-cli`); HIRE_BIN overrides it."""
    path = Path(os.environ.get("HIRE_BIN", ROOT / "target" / "debug" / "hire"))
    if not path.exists():
        if os.environ.get("CI"):
            pytest.fail(f"{path} is missing: CI must build hire-cli before the Python tests")
        pytest.skip(f"{path} is missing: build it with `cargo build -p hire-cli`")
    return path


def record(tmp: Path, spec: str, env: str, extra: list[str]) -> Path:
    args = [str(hire_binary()), "run", spec, "--env", env, "--seed", "3", "--threads", "1",
            "--num-envs", "4", "--set", "num_steps=32", "--steps", str(3 * 4 * 32),
            "--record-rollouts", "3", "--out", str(tmp), "--quiet", *extra]
    subprocess.run(args, check=True, capture_output=True, env={**os.environ, "RAYON_NUM_THREADS": "1"})
    (run_dir,) = [p for p in tmp.rglob("seed3")]
    return run_dir


@pytest.mark.parametrize(
    ("spec", "env", "extra"),
    [
        # Three modules, Cycle over global steps, ICM's observation warm-up.
        ("C(N,R,I)", "MiniGrid-DoorKey-5x5-v0", []),
        # Summation of all four with E3B's per-episode ellipse, on a family whose episodes end.
        ("S(N,R,I,E)", "MiniGrid-Empty-5x5-v0", ["--set", "re3.latent=64"]),
        ("rnd", "MiniGrid-DoorKey-5x5-v0", []),
    ],
)
def test_intrinsic_reward_matches_hire_run(tmp_path: Path, spec: str, env: str, extra: list[str]) -> None:
    run = record(tmp_path, spec, env, extra)
    cfg = tomllib.loads((run / "config.toml").read_text())
    envs = hire.make_vec(env, num_envs=4)
    irs = hire.IntrinsicReward(spec, envs, config=cfg.get("rewards", {}), seed=3, num_steps=32)
    rec = run / "rollouts"
    warm = sorted(rec.glob("warmup_*.npy"))
    assert bool(warm) == irs.wants_warmup
    for w in warm:
        irs.warmup(np.load(w))
    rollouts = sorted(rec.glob("u*"))
    assert len(rollouts) == 3
    ended = 0
    for u, d in enumerate(rollouts):
        assert json.loads((d / "meta.json").read_text()) == {"update": u, "t0": u * 32}
        samples = {k: np.load(d / f"{k}.npy") for k in
                   ("observations", "actions", "rewards", "terminateds", "truncateds", "next_observations")}
        # ICM's first-visit gate counts the env's full states in the run: give the same keys.
        assert (d / "state_keys.npy").exists() == ("I" in spec)
        for k in ("state_keys", "next_state_keys"):
            if (d / f"{k}.npy").exists():
                samples[k] = np.load(d / f"{k}.npy")
        ended += int(samples["terminateds"].sum() + samples["truncateds"].sum())
        got = irs.compute(samples, sync=True)
        want = np.load(d / "intrinsic.npy")
        np.testing.assert_array_equal(got, want, err_msg=f"fused reward of rollout {u}")
        for name, part in irs.components.items():
            np.testing.assert_array_equal(part, np.load(d / f"intrinsic_{name}.npy"), err_msg=f"{name}, rollout {u}")
    if env == "MiniGrid-Empty-5x5-v0":
        # Episodes ended inside these rollouts, so the episode-start bookkeeping was checked.
        assert ended > 0
