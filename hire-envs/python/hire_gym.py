"""Thin Python side of hire's env bridge (hire-envs/src/gym): env creation and reset only.

The Rust side embeds this file (include_str!), builds one of the backends below and then steps the
package's own vector env (``backend.env``) directly: ``act`` + ``observe`` (gym3 / Procgen) or
``step`` (ale-py, Gymnasium), reading the returned arrays through zero-copy numpy borrows. Every
backend has:

* ``env``: the package's vector env (replaced by ``reset`` for Procgen);
* ``num_envs``, ``n_actions``, ``obs_shape`` (one env's observation as the package returns it),
  ``obs_dtype`` ("uint8" or "float32"), ``layout`` ("hwc", "chw" or "vec");
* ``training``: ALE only, episodic life and reward clipping (both applied in Rust);
* ``actions``: a preallocated int32 array of shape (num_envs,) that Rust fills before each step;
* ``reset(seed) -> obs`` (env i seeded with seed + i where the package allows it); ALE also
  leaves ``lives``.

Preprocessing lives where the packages put it: ALE's frame skip, max-pooling, grey 84x84 resize,
frame stacking, no-op starts, fire reset and sticky actions run in ale-py's C++
``AtariVectorEnv``; the life-loss signal, reward clipping and episode statistics are in Rust.
"""

import numpy as np

# Procgen's level set as in RLeXplore / rllte's Procgen setup used by the paper: "easy" levels,
# 200 training levels from 0 (Procgen's own defaults would be "hard" and unlimited levels).
PROCGEN_DEFAULTS = {"distribution_mode": "easy", "num_levels": 200, "start_level": 0}


def _camel_to_snake(name):
    out = []
    for i, ch in enumerate(name):
        if ch.isupper() and i > 0 and not name[i - 1].isupper():
            out.append("_")
        out.append(ch.lower())
    return "".join(out)


class Procgen:
    """Procgen through procgen-mirror's natively batched gym3 ``ProcgenGym3Env`` (64x64x3 RGB)."""

    layout = "hwc"
    obs_dtype = "uint8"
    training = False

    def __init__(self, game, num_envs, **options):
        self.game = game
        self.num_envs = num_envs
        self.options = {**PROCGEN_DEFAULTS, **options}
        self.actions = np.zeros(num_envs, dtype=np.int32)
        self._no = np.zeros(num_envs, dtype=bool)
        self.env = self._new(0)
        self._unstepped_seed = 0
        self.n_actions = int(self.env.ac_space.eltype.n)
        self.obs_shape = tuple(self.env.ob_space["rgb"].shape)

    def _new(self, seed):
        import contextlib
        import io

        # procgen imports the legacy gym, whose import prints a deprecation notice to stderr.
        with contextlib.redirect_stderr(io.StringIO()):
            from procgen import ProcgenGym3Env

        env = ProcgenGym3Env(num=self.num_envs, env_name=self.game, rand_seed=seed, **self.options)
        # gym3 copies every observation unless told to reuse its arrays (ProcgenGym3Env does not
        # pass the flag on); Rust copies each batch out at once, so reuse is safe and saves a copy.
        if hasattr(env, "_reuse_arrays"):
            env._reuse_arrays = True
        return env

    def reset(self, seed):
        # gym3 envs have no reset: a fresh env is the only seeded reset (Procgen seeds the whole
        # batch from one int32 rand_seed). The env built by the constructor is reused once.
        seed = int(seed) % 2**31
        if seed != self._unstepped_seed:
            self.env = self._new(seed)
        self._unstepped_seed = None
        _, ob, _ = self.env.observe()
        return ob["rgb"]


class Atari:
    """ALE through ale-py's C++ ``AtariVectorEnv`` with the standard preprocessing."""

    layout = "chw"
    obs_dtype = "uint8"

    def __init__(
        self,
        game,
        num_envs,
        training=True,
        repeat_action_probability=0.25,
        noop_max=30,
        frameskip=4,
        stack_num=4,
        num_threads=0,
        **options,
    ):
        from ale_py.vector_env import AtariVectorEnv

        rom = _camel_to_snake(game)
        self.env = AtariVectorEnv(
            rom,
            num_envs,
            autoreset_mode="SameStep",
            repeat_action_probability=repeat_action_probability,
            noop_max=noop_max,
            frameskip=frameskip,
            stack_num=stack_num,
            img_height=84,
            img_width=84,
            grayscale=True,
            # Raw rewards and real game-over resets from C++: clipping and life loss are derived
            # in Rust so episode scores stay the true game scores.
            reward_clipping=False,
            episodic_life=False,
            life_loss_info=False,
            num_threads=num_threads,
            **options,
        )
        self.num_envs = num_envs
        self.training = bool(training)
        self.n_actions = int(self.env.single_action_space.n)
        self.obs_shape = tuple(self.env.single_observation_space.shape)
        self.actions = np.zeros(num_envs, dtype=np.int32)
        self.lives = np.zeros(num_envs, dtype=np.int32)

    def reset(self, seed):
        obs, info = self.env.reset(seed=int(seed) % 2**31)
        self.lives = info["lives"]
        return obs


class Gymnasium:
    """Any Gymnasium id with a Box observation and a Discrete action space, sync vectorised."""

    training = False

    def __init__(self, env_id, num_envs, **options):
        import gymnasium as gym
        from gymnasium.vector import AutoresetMode

        self.env = gym.make_vec(
            env_id,
            num_envs,
            vectorization_mode="sync",
            # SAME_STEP: the reset happens in the ending step, the final obs comes in the info.
            vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP, "copy": False},
            **options,
        )
        obs_space = self.env.single_observation_space
        act_space = self.env.single_action_space
        if not isinstance(obs_space, gym.spaces.Box):
            raise TypeError(f"observation space {obs_space} is not a Box")
        if not isinstance(act_space, gym.spaces.Discrete):
            raise TypeError(f"action space {act_space} is not Discrete")
        self.num_envs = num_envs
        self.n_actions = int(act_space.n)
        image = obs_space.dtype == np.uint8 and len(obs_space.shape) == 3
        self.layout = "hwc" if image else "vec"
        self.obs_dtype = "uint8" if image else "float32"
        self.obs_shape = tuple(obs_space.shape) if image else (int(np.prod(obs_space.shape)),)
        self._dtype = np.dtype(self.obs_dtype)
        self.actions = np.zeros(num_envs, dtype=np.int32)

    def cast(self, obs):
        """Observations as (num_envs, *obs_shape) of obs_dtype (Rust calls it when they are not)."""
        return np.asarray(obs, dtype=self._dtype).reshape(-1, *self.obs_shape)

    def reset(self, seed):
        obs, _ = self.env.reset(seed=int(seed))
        return self.cast(obs)


def make(kind, name, num_envs, options):
    """Builds a backend: kind is "procgen", "ale" or "gym"; options a dict of keyword arguments."""
    backends = {"procgen": Procgen, "ale": Atari, "gym": Gymnasium}
    return backends[kind](name, num_envs, **options)

