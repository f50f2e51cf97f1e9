#!/usr/bin/env python3
"""hire's Python package against the Python peers, side by side, on one core. Prints ratios.

    bash scripts/setup-peer.sh                      # makes .venv-peer (torch, rllte-core, minigrid, envpool)
    (build hire-py into .venv-peer)
    .venv-peer/bin/python scripts/bench-python.py [--quick] [--part env|rewards|all] [--json]

Two parts, each run in alternating rounds (the order flips every round) with several repetitions;
figures are medians with [min, max] over the rounds, ratios are per round (paired) then the same.

env      steps/s of random actions (drawn up front with NumPy, the same for every backend), NEXT_STEP
         autoreset (Gymnasium's default; reset steps counted, as CleanRL does), n = 16, 64, 256:
         hire.make_vec(id, num_envs=n, seed=0) against Farama MiniGrid 3.2 in
         gymnasium.vector.SyncVectorEnv([lambda: ImgObsWrapper(gymnasium.make(id))] * n), and against
         envpool (one thread) where its registry has MiniGrid. Ratio: hire / Farama (and / envpool).
rewards  seconds per rollout of hire.IntrinsicReward(name, ...).compute(samples, sync=True) against
         rllte-core's reward of the same name (RLeXplore, the authors' library) on the same arrays,
         for icm, ngu, re3, e3b, the MiniGrid encoder (conv 2x2 16-32-64, Linear 512) on both sides
         (the peer gets it as in scripts/peer-minigrid-encoder.py), CPU, the peer's normalisers on
         both (observations /255, rewards by running std; --hire-norms: hire's own), each
         library's other defaults. The arrays are a random-action rollout of Farama MiniGrid.
         The peer call is what its training loop spends per rollout (peer_ppo_minigrid.py): one
         watch() per step (RE3's buffer, NGU's episodic memory) plus compute(samples, sync=True)
         (which trains ICM, E3B and NGU's RND / inverse model); hire's compute does both from the
         arrays. The peer's inputs are converted outside the timed region (float tensors,
         channels-first), as its loop does. Ratio: peer s / hire s.

Both parts pin one thread: OMP/MKL/RAYON_NUM_THREADS=1, torch.set_num_threads(1), envpool
num_threads=1. Run it alone on the machine: the load average is printed before and after.
Not run by CI. Without an importable `hire` it runs the peer half only.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "RAYON_NUM_THREADS"):
    os.environ[_v] = "1"
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

warnings.filterwarnings("ignore")

import gymnasium as gym  # noqa: E402
import minigrid  # noqa: E402,F401  (registers MiniGrid-* ids)
import numpy as np  # noqa: E402
from minigrid.wrappers import ImgObsWrapper  # noqa: E402

ENV_IDS = ("MiniGrid-DoorKey-8x8-v0", "MiniGrid-MultiRoom-N6-v0")
ENV_NS = (16, 64, 256)
REWARDS = ("icm", "ngu", "re3", "e3b")
LATENT = 512

OUT = sys.stdout


def say(*a):
    print(*a, file=OUT, flush=True)


def summary(xs):
    xs = [float(x) for x in xs]
    return dict(median=statistics.median(xs), min=min(xs), max=max(xs), n=len(xs))


def fmt(s, digits=0, unit=""):
    f = f"{{:,.{digits}f}}"
    return f"{f.format(s['median'])}{unit} [{f.format(s['min'])}, {f.format(s['max'])}]"


def fmt_s(s):
    def one(x):
        return f"{x * 1e3:.1f} ms" if x < 1 else f"{x:.2f} s"
    return f"{one(s['median'])} [{one(s['min'])}, {one(s['max'])}]"


def load():
    one, five, fifteen = os.getloadavg()
    return dict(load1=round(one, 2), load5=round(five, 2), load15=round(fifteen, 2), cpus=os.cpu_count())


def busy_processes(min_cpu_s=1.0):
    """Other processes that burn CPU right now (sampled over 0.5 s), to say who else is on the machine."""
    def ticks():
        out = {}
        for pid in os.listdir("/proc"):
            if not pid.isdigit() or int(pid) == os.getpid():
                continue
            try:
                with open(f"/proc/{pid}/stat") as f:
                    st = f.read()
                name = st[st.index("(") + 1: st.rindex(")")]
                fields = st[st.rindex(")") + 2:].split()
                out[int(pid)] = (name, int(fields[11]) + int(fields[12]))
            except (OSError, ValueError, IndexError):
                pass
        return out
    try:
        a = ticks()
        time.sleep(0.5)
        b = ticks()
        hz = os.sysconf("SC_CLK_TCK")
        busy = [(name, round((t - a[pid][1]) / hz / 0.5, 2)) for pid, (name, t) in b.items()
                if pid in a and (t - a[pid][1]) / hz / 0.5 >= 0.2]
        return sorted(busy, key=lambda x: -x[1])
    except OSError:
        return []


def try_import_hire():
    try:
        import hire  # noqa: F401
        return hire, None
    except Exception as e:  # noqa: BLE001
        return None, f"{type(e).__name__}: {e}"


# ------------------------------------------------------------------------------------------ env
class FaramaBackend:
    name = "farama"

    def __init__(self, env_id, n):
        self.env = gym.vector.SyncVectorEnv([lambda: ImgObsWrapper(gym.make(env_id)) for _ in range(n)])
        self.env.reset(seed=0)

    def prepare(self, acts):
        return acts.astype(np.int64)

    def run(self, acts):
        step = self.env.step
        for a in acts:
            step(a)

    def close(self):
        self.env.close()


class HireBackend(FaramaBackend):
    name = "hire"

    def __init__(self, env_id, n, hire):  # noqa: D107 - pylint: disable=super-init-not-called
        self.env = hire.make_vec(env_id, num_envs=n, seed=0)
        self.env.reset(seed=0)


class EnvpoolBackend(FaramaBackend):
    name = "envpool"

    def __init__(self, env_id, n, envpool):  # pylint: disable=super-init-not-called
        self.env = envpool.make_gymnasium(env_id, num_envs=n, batch_size=n, num_threads=1, seed=0)
        self.env.reset()

    def prepare(self, acts):
        return acts.astype(np.int32)


def envpool_minigrid():
    try:
        import envpool
    except Exception as e:  # noqa: BLE001
        return None, f"envpool not importable ({type(e).__name__}: {e})"
    ids = [e for e in envpool.list_all_envs() if e.startswith("MiniGrid")]
    if not ids:
        return None, f"envpool {envpool.__version__} has no MiniGrid ids in its registry"
    return (envpool, set(ids)), None


def bench_env(args, hire, results):
    ep, ep_note = envpool_minigrid()
    if ep_note:
        say(f"envpool: {ep_note}; skipped")
    else:
        say(f"envpool {ep[0].__version__}: {len(ep[1])} MiniGrid ids in its registry (num_threads=1)")
    results["env_notes"] = dict(envpool=ep_note or "ok")
    rows = []
    for env_id in args.env_ids:
        for n in args.num_envs:
            backends = [FaramaBackend(env_id, n)]
            if hire is not None:
                backends.append(HireBackend(env_id, n, hire))
            if ep is not None and env_id in ep[1]:
                backends.append(EnvpoolBackend(env_id, n, ep[0]))
            vsteps = max(1, args.env_steps // n)
            warm = max(2, args.env_warmup // n)
            rng = np.random.default_rng(0)
            acts = rng.integers(0, 7, size=(warm + args.reps * vsteps, n))
            prepared = [b.prepare(acts) for b in backends]
            for b, a in zip(backends, prepared):
                b.run(a[:warm])
            sps = {b.name: [] for b in backends}
            for r in range(args.reps):
                sl = slice(warm + r * vsteps, warm + (r + 1) * vsteps)
                order = list(range(len(backends)))
                k = r % len(order)
                order = order[k:] + order[:k]
                if (r // len(order)) % 2:
                    order.reverse()
                for i in order:
                    t0 = time.perf_counter()
                    backends[i].run(prepared[i][sl])
                    sps[backends[i].name].append(vsteps * n / (time.perf_counter() - t0))
            for b in backends:
                b.close()
            row = dict(env=env_id, num_envs=n, steps_per_round=vsteps * n,
                       sps={k: summary(v) for k, v in sps.items()})
            for other in ("farama", "envpool"):
                if "hire" in sps and other in sps:
                    row[f"hire/{other}"] = summary([h / o for h, o in zip(sps["hire"], sps[other])])
            rows.append(row)
            line = f"  {env_id:28s} n={n:<4d} " + "  ".join(
                f"{k} {fmt(v)} steps/s" for k, v in row["sps"].items())
            for other in ("farama", "envpool"):
                if f"hire/{other}" in row:
                    line += f"  hire/{other} {fmt(row[f'hire/{other}'], 2, 'x')}"
            say(line)
    results["env"] = rows


# -------------------------------------------------------------------------------------- rewards
def patch_peer_encoder(torch):
    """scripts/peer-minigrid-encoder.py's swap: an ObservationEncoder kind 'minigrid' for images."""
    import importlib.util

    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "peer-minigrid-encoder.py")
    spec = importlib.util.spec_from_file_location("peer_minigrid_encoder", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.install_minigrid_encoder()


class CHW(gym.ObservationWrapper):
    """As peer_ppo_minigrid.py: (7, 7, 3) -> channels-first (3, 7, 7) uint8."""

    def __init__(self, env):
        super().__init__(env)
        h, w, c = env.observation_space.shape
        self.observation_space = gym.spaces.Box(0, 255, (c, h, w), dtype=np.uint8)

    def observation(self, obs):
        return np.ascontiguousarray(np.transpose(obs, (2, 0, 1)))


def rollouts(env_id, T, N, batches, seed=0):
    """`batches` consecutive (T, N) random-action rollouts of Farama MiniGrid, NEXT_STEP autoreset."""
    envs = gym.vector.SyncVectorEnv([lambda: ImgObsWrapper(gym.make(env_id)) for _ in range(N)])
    obs, _ = envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(batches):
        b = dict(observations=np.empty((T, N, 7, 7, 3), np.uint8),
                 next_observations=np.empty((T, N, 7, 7, 3), np.uint8),
                 actions=rng.integers(0, 7, (T, N)).astype(np.int64),
                 rewards=np.empty((T, N), np.float32),
                 terminateds=np.empty((T, N), bool), truncateds=np.empty((T, N), bool))
        for t in range(T):
            b["observations"][t] = obs
            obs, rew, term, trunc, _ = envs.step(b["actions"][t])
            b["next_observations"][t] = obs
            b["rewards"][t], b["terminateds"][t], b["truncateds"][t] = rew, term, trunc
        out.append(b)
    envs.close()
    return out


def to_peer(b, torch):
    """The peer loop's tensors: float32, observations channels-first (T, N, 3, 7, 7)."""
    def img(x):
        return torch.from_numpy(x).permute(0, 1, 4, 2, 3).contiguous().float()
    f = lambda x: torch.from_numpy(x.astype(np.float32))  # noqa: E731
    return dict(observations=img(b["observations"]), next_observations=img(b["next_observations"]),
                actions=f(b["actions"]), rewards=f(b["rewards"]),
                terminateds=f(b["terminateds"]), truncateds=f(b["truncateds"]))


WATCH_KEYS = ("observations", "actions", "rewards", "terminateds", "truncateds", "next_observations")


class PeerReward:
    side = "peer"

    def __init__(self, name, env_id, T, N, torch):
        from rllte.xplore import reward as xr

        patch_peer_encoder(torch)
        cls = dict(icm=xr.ICM, ngu=xr.NGU, re3=xr.RE3, e3b=xr.E3B)[name]
        self.envs = gym.vector.SyncVectorEnv([lambda: CHW(ImgObsWrapper(gym.make(env_id))) for _ in range(N)])
        torch.manual_seed(0)
        self.m = cls(self.envs, device="cpu", obs_norm_type="none", encoder_model="minigrid", latent_dim=LATENT)
        if name == "ngu" and not hasattr(self.m, "mrs"):
            self.m.mrs = 5.0  # rllte-core 1.0.1 bug: NGU takes `mrs` but never stores it
        self.compute_s = []

    def call(self, s):
        T = s["observations"].shape[0]
        t0 = time.perf_counter()
        for t in range(T):
            self.m.watch(*(s[k][t] for k in WATCH_KEYS))
        t1 = time.perf_counter()
        r = self.m.compute(samples=s, sync=True)
        t2 = time.perf_counter()
        self.compute_s.append(t2 - t1)
        assert tuple(r.shape) == (T, s["observations"].shape[1])
        return t2 - t0

    def close(self):
        self.envs.close()


class HireReward:
    side = "hire"

    def __init__(self, name, T, N, hire, cfg):
        obs_space = gym.spaces.Box(0, 255, (7, 7, 3), np.uint8)
        self.m = hire.IntrinsicReward(name, obs_space, gym.spaces.Discrete(7), num_envs=N,
                                      config={name: cfg}, seed=0, num_steps=T)

    def call(self, s):
        t0 = time.perf_counter()
        r = self.m.compute(s, sync=True)
        dt = time.perf_counter() - t0
        assert r.shape == s["actions"].shape and r.dtype == np.float32
        return dt

    def close(self):
        pass


# The peer's normalisers (peer_ppo_minigrid.py: obs_norm_type="none", rllte's rwd_norm_type="rms").
PEER_NORMS = {"obs_norm": "none", "rwd_norm": "rms"}


def hire_reward_config(hire, name, own_norms=False):
    """{"encoder": "minigrid", "latent": 512}, plus the peer's normalisers where hire's default
    differs (hire's NGU, RE3, E3B normalise observations by running statistics), checked
    against this hire build's keys for `name`."""
    cfg = {"encoder": "minigrid", "latent": LATENT}
    keys = hire.default_config(name)
    missing = [k for k in cfg if k not in keys]
    if missing:
        raise SystemExit(f"hire.default_config({name!r}) has no {missing}; its keys: {sorted(keys)}")
    if not own_norms:
        cfg.update({k: v for k, v in PEER_NORMS.items() if k in keys and keys[k] != v})
    return cfg


def bench_rewards(args, hire, results):
    import torch

    torch.set_num_threads(1)
    torch.set_num_interop_threads(1)
    rows = []
    for (T, N) in args.shapes:
        batches = rollouts(args.reward_env, T, N, args.batches)
        peer_batches = [to_peer(b, torch) for b in batches]
        ends = float(np.mean([b["terminateds"].mean() + b["truncateds"].mean() for b in batches]))
        say(f"  rollout {args.reward_env}, T={T} x N={N}, {args.batches} batches cycled, "
            f"{ends * T:.2f} episode ends per env per rollout")
        for name in args.rewards:
            sides = [PeerReward(name, args.reward_env, T, N, torch)]
            cfg = None
            if hire is not None:
                cfg = hire_reward_config(hire, name, args.hire_norms)
                sides.append(HireReward(name, T, N, hire, cfg))
            data = {"peer": peer_batches, "hire": batches}
            # Warm-up: allocator, first-call costs, and RE3's 1000-step buffer filled (peer and hire).
            warm = args.reward_warmup if name != "re3" else max(args.reward_warmup, math.ceil(1000 / T))
            warm = min(warm, args.reward_warmup_cap)
            k = 0
            for _ in range(warm):
                for sd in sides:
                    sd.call(data[sd.side][k % args.batches])
                k += 1
            for sd in sides:
                if isinstance(sd, PeerReward):
                    sd.compute_s.clear()
            secs = {sd.side: [] for sd in sides}
            for r in range(args.reps):
                order = sides if r % 2 == 0 else sides[::-1]
                for sd in order:
                    secs[sd.side].append(sd.call(data[sd.side][k % args.batches]))
                k += 1
            row = dict(reward=name, T=T, N=N, warmup_calls=warm,
                       seconds={s: summary(v) for s, v in secs.items()},
                       peer_compute_only_s=summary(sides[0].compute_s))
            if cfg is not None:
                row["hire_config"] = {name: cfg}
                row["peer/hire"] = summary([p / h for p, h in zip(secs["peer"], secs["hire"])])
            for sd in sides:
                sd.close()
            rows.append(row)
            line = (f"  {name:4s} T={T:<3d} N={N:<3d} peer {fmt_s(row['seconds']['peer'])}"
                    f" (compute only {fmt_s(row['peer_compute_only_s'])})")
            if cfg is not None:
                line += f"  hire {fmt_s(row['seconds']['hire'])}  peer/hire {fmt(row['peer/hire'], 1, 'x')}"
            say(line)
    results["rewards"] = rows


def versions(hire):
    v = dict(python=platform.python_version(), numpy=np.__version__, gymnasium=gym.__version__,
             minigrid=getattr(minigrid, "__version__", "?"))
    try:
        from importlib.metadata import version

        v["rllte-core"] = version("rllte-core")
        v["torch"] = version("torch")
        v["envpool"] = version("envpool")
    except Exception:  # noqa: BLE001
        pass
    v["hire"] = getattr(hire, "__version__", None) if hire is not None else None
    return v


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def main():
    global OUT
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="few repetitions and short rounds (a smoke run)")
    p.add_argument("--part", choices=["env", "rewards", "all"], default="all")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout (the text goes to stderr)")
    p.add_argument("--reps", type=int, help="timed rounds per row (default 7; --quick 2)")
    p.add_argument("--env-ids", nargs="+", default=list(ENV_IDS))
    p.add_argument("--num-envs", type=int, nargs="+", default=list(ENV_NS))
    p.add_argument("--env-steps", type=int, help="env steps per backend per round (default 30000; --quick 5000)")
    p.add_argument("--env-warmup", type=int, default=2000, help="env steps before the rounds")
    p.add_argument("--rewards", nargs="+", default=list(REWARDS), choices=list(REWARDS))
    p.add_argument("--shapes", nargs="+", help="TxN rollout shapes (default 128x16 32x32; --quick 128x16)")
    p.add_argument("--reward-env", default="MiniGrid-MultiRoom-N6-v0", help="env the rollouts come from")
    p.add_argument("--batches", type=int, default=4, help="distinct rollouts, cycled")
    p.add_argument("--reward-warmup", type=int, help="untimed calls per side first (default 2; --quick 1)")
    p.add_argument("--reward-warmup-cap", type=int, default=32,
                   help="at most this many warm-up calls (RE3 asks for its 1000-step buffer full)")
    p.add_argument("--hire-norms", action="store_true",
                   help="hire's own default normalisers (else the peer's: obs none, rewards rms)")
    p.add_argument("--peer-only", action="store_true", help="do not import hire")
    args = p.parse_args()
    args.reps = args.reps or (2 if args.quick else 7)
    args.env_steps = args.env_steps or (5000 if args.quick else 30000)
    args.reward_warmup = args.reward_warmup if args.reward_warmup is not None else (1 if args.quick else 2)
    if args.quick:
        args.reward_warmup_cap = min(args.reward_warmup_cap, 2)
    shapes = args.shapes or (["128x16"] if args.quick else ["128x16", "32x32"])
    args.shapes = [tuple(int(x) for x in s.lower().split("x")) for s in shapes]
    if args.json:
        OUT = sys.stderr

    hire, hire_err = (None, "--peer-only") if args.peer_only else try_import_hire()
    results = dict(machine=dict(cpu=cpu_model(), cpus=os.cpu_count(), platform=platform.platform()),
                   threads=1, reps=args.reps, versions=versions(hire), load_before=load(),
                   busy_before=busy_processes())
    say(f"bench-python: {results['machine']['cpu']}, {os.cpu_count()} CPUs, one thread; "
        f"{args.reps} rounds per row, alternating")
    say(f"versions: {json.dumps(results['versions'])}")
    if hire is None:
        say(f"hire: not importable ({hire_err}); peer side only")
        results["hire_error"] = hire_err
    la = results["load_before"]
    say(f"load before: {la['load1']} {la['load5']} {la['load15']}; busy: {results['busy_before'] or 'none'}")

    t0 = time.perf_counter()
    if args.part in ("env", "all"):
        say("env steps/s, random actions, NEXT_STEP autoreset, median [min, max]:")
        bench_env(args, hire, results)
    if args.part in ("rewards", "all"):
        say("intrinsic rewards, seconds per rollout (compute + update), MiniGrid encoder latent 512, "
            "median [min, max]:")
        bench_rewards(args, hire, results)
    results["wall_s"] = round(time.perf_counter() - t0, 1)
    results["load_after"] = load()
    results["busy_after"] = busy_processes()
    la = results["load_after"]
    say(f"load after: {la['load1']} {la['load5']} {la['load15']}; busy: {results['busy_after'] or 'none'}; "
        f"{results['wall_s']} s")
    if args.json:
        print(json.dumps(results), flush=True)


if __name__ == "__main__":
    main()
