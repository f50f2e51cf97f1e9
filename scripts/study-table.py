#!/usr/bin/env python3
"""The result tables of docs/study-minigrid.md, from a study's runs directory.

    HIRE=target/release/hire python3 scripts/study-table.py docs/study-minigrid/runs [ENV ...]

One markdown row per (env, candidate): seeds, final success per seed (summary.json), IQM success
and IQM return with the 95% bootstrap CI of the success over seeds, and the exploration
diagnostic of the last update (metrics.jsonl: distinct cells / states per episode), averaged
over seeds. The statistics are hire's own rliable implementation (`hire report --scores`, one
case per env, one task, 2,000 resamples, seed 0); this script only gathers and prints.
"""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def last_record(path):
    last = None
    with open(path) as f:
        for line in f:
            if line.strip():
                last = line
    return json.loads(last) if last else {}


def aggregate(cases):
    """`hire report --scores` on {case: {name: [score per seed]}}: {case: {name: (iqm, lo, hi)}}."""
    doc = {"cases": {c: {"algorithms": {n: {"tasks": ["t"], "scores": [[x] for x in xs]}
                                        for n, xs in algos.items()}} for c, algos in cases.items()}}
    hire = os.environ.get("HIRE", "target/release/hire")
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp, "scores.json"), Path(tmp, "result.json")
        src.write_text(json.dumps(doc))
        subprocess.run([hire, "report", "--scores", str(src), "--out", str(out), "--reps", "2000"],
                       check=True, stdout=subprocess.DEVNULL)
        result = json.loads(out.read_text())["cases"]
    return {c: {n: (r["point"]["iqm"], *r["ci"]["2000"]["iqm"]) for n, r in algos.items()}
            for c, algos in result.items()}


def main():
    runs = Path(sys.argv[1])
    envs = sys.argv[2:] or sorted(p.name for p in runs.iterdir() if p.is_dir() and p.name != "logs")
    rows, success, returns = [], {}, {}
    for env in envs:
        for cand in sorted(p for p in (runs / env).iterdir() if p.is_dir()):
            seeds = sorted(cand.glob("seed*/summary.json"), key=lambda p: int(p.parent.name[4:]))
            if not seeds:
                continue
            sums = [json.load(open(s)) for s in seeds]
            last = [last_record(s.parent / "metrics.jsonl") for s in seeds]
            key = (env, sums[0]["spec"])
            success.setdefault(env, {})[key[1]] = [s["success_rate"] for s in sums]
            returns.setdefault(env, {})[key[1]] = [s["return_mean"] for s in sums]
            cells = sum(r.get("explore_cells", 0.0) for r in last) / len(last)
            states = sum(r.get("explore_states", 0.0) for r in last) / len(last)
            rows.append((key, len(sums), cells, states))
    s_agg, r_agg = aggregate(success), aggregate(returns)
    print("| env | candidate | seeds | success per seed | IQM success [95% CI] | IQM return "
          "| cells / states per episode (mean over seeds) |")
    print("|---|---|---|---|---|---|---|")
    for (env, spec), n, cells, states in rows:
        iqm, lo, hi = s_agg[env][spec]
        per_seed = " / ".join(f"{x:.2f}" for x in success[env][spec])
        print(f"| {env} | `{spec}` | {n} | {per_seed} | {iqm:.2f} [{lo:.2f}, {hi:.2f}] | "
              f"{r_agg[env][spec][0]:.3f} | {cells:.1f} / {states:.1f} |")


if __name__ == "__main__":
    main()
