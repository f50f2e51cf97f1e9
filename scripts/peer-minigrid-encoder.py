"""Run the peer benchmark script with the MiniGrid encoder (latent 512) everywhere.

The peer (the authors' PyTorch library, RLeXplore / rllte, in a CleanRL-style loop; the script
`peer_ppo_minigrid.py` is kept outside this repository) uses the library's 'espeholt' encoder for
the policy and every module. The networks the authors ran on MiniGrid, and hire's default there,
are the MiniGrid encoder: conv 2x2 16 -> 32 -> 64 (ReLU), flatten, Linear 512, ReLU (docs/speed.md,
"Against the peer, on the authors' MiniGrid networks"). This wrapper swaps that encoder in, for the policy and for every module (latent 512),
and then runs the peer script unchanged:

    python scripts/peer-minigrid-encoder.py PEER_SCRIPT [peer args...]

Used by `scripts/bench-vs-peer.sh ... minigrid`.
"""

import importlib.util
import sys

import torch as th
import torch.nn as nn
from rllte.xplore import reward as xr
from rllte.xplore.reward import model as xm

LATENT = 512


def minigrid_trunk(channels: int, latent: int, sample_shape) -> nn.Sequential:
    trunk = nn.Sequential(
        nn.Conv2d(channels, 16, 2), nn.ReLU(),
        nn.Conv2d(16, 32, 2), nn.ReLU(),
        nn.Conv2d(32, 64, 2), nn.ReLU(),
        nn.Flatten(),
    )
    with th.no_grad():
        n_flat = trunk(th.zeros(1, *sample_shape)).shape[1]
    trunk.append(nn.Linear(n_flat, latent))
    trunk.append(nn.ReLU())
    return trunk


# Every module encoder of the library is an ObservationEncoder: give it a "minigrid" kind for
# image observations; vector inputs (the dynamics heads) keep the library's MLP.
def install_minigrid_encoder() -> None:
    """Teach the library's ObservationEncoder the kind "minigrid" (idempotent; also used by
    scripts/bench-python.py)."""
    if getattr(xm.ObservationEncoder, "_hire_minigrid", False):
        return
    orig = xm.ObservationEncoder.__init__

    def init(self, obs_shape, latent_dim, encoder_model="mnih", weight_init="default"):
        if encoder_model == "minigrid" and len(obs_shape) > 2:
            nn.Module.__init__(self)
            self.trunk = minigrid_trunk(obs_shape[0], latent_dim, tuple(obs_shape))
        else:
            orig(self, obs_shape, latent_dim, encoder_model, weight_init)

    xm.ObservationEncoder.__init__ = init
    xm.ObservationEncoder._hire_minigrid = True


def _minigrid_module(cls):
    class Minigrid(cls):
        def __init__(self, envs, **kw):
            kw.update(encoder_model="minigrid", latent_dim=LATENT)
            super().__init__(envs, **kw)

    Minigrid.__name__ = cls.__name__
    return Minigrid


def main() -> None:
    install_minigrid_encoder()
    # The peer script imports these names when it builds its modules.
    for name in ("E3B", "ICM", "NGU", "RE3"):
        setattr(xr, name, _minigrid_module(getattr(xr, name)))

    path = sys.argv[1]
    spec = importlib.util.spec_from_file_location("peer", path)
    peer = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(peer)

    class Agent(peer.Agent):
        """The peer's agent with the MiniGrid encoder as its trunk (same heads)."""

        def __init__(self, obs_shape, n_actions, feature_dim=LATENT):
            super().__init__(obs_shape, n_actions, feature_dim)
            self.trunk = minigrid_trunk(obs_shape[0], feature_dim, tuple(obs_shape))

    peer.Agent = Agent
    sys.argv = [path] + sys.argv[2:]
    peer.main()


if __name__ == "__main__":
    main()
