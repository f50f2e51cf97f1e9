"""hire: hybrid intrinsic rewards for reinforcement learning, from Python.

Two doors into hire's Rust core, for any PyTorch (or NumPy) RL loop:

* :func:`make_vec` / ``gymnasium.make_vec("hire/<id>", num_envs=...)``: hire's native,
  seed-exact MiniGrid (Farama MiniGrid 3.2) as a Gymnasium vector env;
* :class:`IntrinsicReward`: any spec string (``"re3"``, ``"C(N,R,I)"``, ``"HIRE-S2"``) over
  NumPy rollouts, in the shape of RLeXplore's ``compute(samples, sync=True)``.

Example::

    import hire
    envs = hire.make_vec("MiniGrid-DoorKey-8x8-v0", num_envs=16, seed=0)
    irs = hire.IntrinsicReward("C(N,R,I)", envs)
    obs, _ = envs.reset()

Errors in arguments raise ``TypeError`` / ``ValueError`` / ``KeyError`` naming the argument;
failures inside hire raise :class:`HireError`.
"""

from __future__ import annotations

import gymnasium as _gym

from . import _hire
from ._hire import HireError
from .reward import IntrinsicReward
from .vector import MiniGridVectorEnv, make_vec

__version__: str = _hire.__version__

__all__ = [
    "HireError",
    "IntrinsicReward",
    "MiniGridVectorEnv",
    "default_config",
    "env_ids",
    "fusions",
    "make_vec",
    "parse_spec",
    "rewards",
]


def rewards() -> dict[str, str]:
    """The intrinsic rewards linked into this build: name -> one-line summary."""
    return {name: summary for kind, name, _code, summary in _hire.registry_listing() if kind == "reward"}


def fusions() -> dict[str, str]:
    """The fusion strategies linked into this build: one-letter code -> summary."""
    return {code: summary for kind, _name, code, summary in _hire.registry_listing() if kind == "fusion"}


def env_ids() -> list[str]:
    """Every native MiniGrid id (each also registered with Gymnasium as ``hire/<id>``)."""
    return list(_hire.minigrid_ids())


def parse_spec(spec: str) -> tuple[str, list[str]]:
    """A spec's canonical form and its rewards: ``parse_spec("c(n, r)") == ("C(N,R)", ["ngu", "re3"])``."""
    return _hire.parse_spec(spec)


def default_config(reward: str) -> dict:
    """The default settings of ``reward`` (the keys ``IntrinsicReward(config=...)`` accepts)."""
    import json

    return json.loads(_hire.default_config(reward))


def _register() -> None:
    for env_id in _hire.minigrid_ids():
        name = f"hire/{env_id}"
        if name not in _gym.registry:
            _gym.register(id=name, vector_entry_point="hire.vector:make_vec", kwargs={"env_id": env_id})


_register()
