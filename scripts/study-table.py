#!/usr/bin/env python3
"""The result tables of docs/study-minigrid.md, from a study's runs directory.

    python3 scripts/study-table.py docs/study-minigrid/runs [ENV ...]

One markdown row per (env, candidate): seeds, final success per seed (summary.json), IQM success
with a 95% percentile bootstrap CI over seeds (rliable's conventions for one task: IQM = mean of
the middle 50%, trimming int(n/4) runs at each end; 2,000 resamples, fixed seed), IQM return, and
the exploration diagnostic of the last update (metrics.jsonl: distinct cells / states per
episode), averaged over seeds. Standard library only.
"""

import json
import random
import sys
from pathlib import Path


def iqm(xs):
    xs = sorted(xs)
    cut = len(xs) // 4
    mid = xs[cut:len(xs) - cut]
    return sum(mid) / len(mid)


def ci(xs, reps=2000, seed=0):
    rng = random.Random(seed)
    stats = sorted(iqm([rng.choice(xs) for _ in xs]) for _ in range(reps))
    return stats[int(0.025 * reps)], stats[int(0.975 * reps) - 1]


def last_record(path):
    last = None
    with open(path) as f:
        for line in f:
            if line.strip():
                last = line
    return json.loads(last) if last else {}


def main():
    runs = Path(sys.argv[1])
    envs = sys.argv[2:] or sorted(p.name for p in runs.iterdir() if p.is_dir() and p.name != "logs")
    print("| env | candidate | seeds | success per seed | IQM success [95% CI] | IQM return "
          "| cells / states per episode (mean over seeds) |")
    print("|---|---|---|---|---|---|---|")
    for env in envs:
        for cand in sorted(p for p in (runs / env).iterdir() if p.is_dir()):
            seeds = sorted(cand.glob("seed*/summary.json"), key=lambda p: int(p.parent.name[4:]))
            if not seeds:
                continue
            sums = [json.load(open(s)) for s in seeds]
            success = [s["success_rate"] for s in sums]
            returns = [s["return_mean"] for s in sums]
            last = [last_record(s.parent / "metrics.jsonl") for s in seeds]
            cells = sum(r.get("explore_cells", 0.0) for r in last) / len(last)
            states = sum(r.get("explore_states", 0.0) for r in last) / len(last)
            lo, hi = ci(success)
            print(f"| {env} | `{sums[0]['spec']}` | {len(sums)} | "
                  f"{' / '.join(f'{x:.2f}' for x in success)} | {iqm(success):.2f} [{lo:.2f}, {hi:.2f}] | "
                  f"{iqm(returns):.3f} | {cells:.1f} / {states:.1f} |")


if __name__ == "__main__":
    main()
